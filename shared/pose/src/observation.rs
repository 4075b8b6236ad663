//! The image side of the fit: the target's pixels back-projected to world points with normals,
//! and, around the target, which observed point is nearest to each pixel (for silhouette
//! correspondences).

use math::Vector;
use vision::CameraModel;

use crate::PoseError;

/// No point at this pixel.
pub(crate) const NONE: u32 = u32::MAX;
/// Pixels around the mask's bounding box kept for silhouette look-ups: about 10 cm at the pile.
const ROI_MARGIN: usize = 40;
/// Neighbouring pixels further apart in depth than this are not on one surface, m.
const DEPTH_STEP: f32 = 0.015;

/// A half-open pixel rectangle `[u0, u1) x [v0, v1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Rect {
    pub(crate) u0: usize,
    pub(crate) v0: usize,
    pub(crate) u1: usize,
    pub(crate) v1: usize,
}

impl Rect {
    pub(crate) fn width(&self) -> usize {
        self.u1 - self.u0
    }

    pub(crate) fn contains(&self, u: usize, v: usize) -> bool {
        u >= self.u0 && u < self.u1 && v >= self.v0 && v < self.v1
    }

    pub(crate) fn union(&self, o: &Rect) -> Rect {
        Rect { u0: self.u0.min(o.u0), v0: self.v0.min(o.v0), u1: self.u1.max(o.u1), v1: self.v1.max(o.v1) }
    }
}

/// One frame's view of the target.
pub(crate) struct Observation<'a> {
    pub(crate) camera: &'a CameraModel,
    /// Camera centre, world frame.
    pub(crate) eye: Vector,
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) rgb: &'a [u8],
    pub(crate) depth: &'a [f32],
    pub(crate) mask: &'a [bool],
    /// World points of the masked pixels with a depth reading.
    pub(crate) points: Vec<Vector>,
    /// Their unit normals toward the camera, zero where the neighbours do not give one.
    pub(crate) normals: Vec<Vector>,
    /// Their pixel indices (`v * width + u`).
    pub(crate) pixels: Vec<u32>,
    pub(crate) centroid: Vector,
    /// Bounding box of the mask.
    pub(crate) mask_rect: Rect,
    /// The mask's box grown by [`ROI_MARGIN`]: where `point_at` and `nearest` are known.
    roi: Rect,
    point_at: Vec<u32>,
    nearest: Vec<u32>,
    /// Signed distance from each ROI pixel centre to the mask's outline, pixels (positive
    /// outside; the outline runs half a pixel beyond the outer mask pixels' centres).
    outline: Vec<f32>,
}

impl<'a> Observation<'a> {
    /// Checks the buffers against the camera and back-projects the mask.
    pub(crate) fn new(
        camera: &'a CameraModel,
        rgb: &'a [u8],
        depth: &'a [f32],
        mask: &'a [bool],
        min_points: usize,
    ) -> Result<Self, PoseError> {
        let k = &camera.intrinsics;
        let n = k.pixel_count();
        for (buffer, got, expected) in
            [("rgb", rgb.len(), 3 * n), ("depth", depth.len(), n), ("mask", mask.len(), n)]
        {
            if got != expected {
                return Err(PoseError::BufferSize {
                    buffer,
                    got,
                    expected,
                    width: k.width,
                    height: k.height,
                });
            }
        }
        let (width, height) = (k.width as usize, k.height as usize);
        let mut mask_rect = Rect { u0: usize::MAX, v0: usize::MAX, u1: 0, v1: 0 };
        let mut masked = 0;
        for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
            let (u, v) = (i % width, i / width);
            mask_rect = mask_rect.union(&Rect { u0: u, v0: v, u1: u + 1, v1: v + 1 });
            masked += 1;
        }
        if masked == 0 {
            return Err(PoseError::EmptyMask { pixels: n });
        }
        let roi = Rect {
            u0: mask_rect.u0.saturating_sub(ROI_MARGIN),
            v0: mask_rect.v0.saturating_sub(ROI_MARGIN),
            u1: (mask_rect.u1 + ROI_MARGIN).min(width),
            v1: (mask_rect.v1 + ROI_MARGIN).min(height),
        };
        let mut obs = Self {
            camera,
            eye: camera.camera_to_world.translation,
            width,
            height,
            rgb,
            depth,
            mask,
            points: Vec::new(),
            normals: Vec::new(),
            pixels: Vec::new(),
            centroid: Vector::ZERO,
            mask_rect,
            roi,
            point_at: vec![NONE; roi.width() * (roi.v1 - roi.v0)],
            nearest: Vec::new(),
            outline: Vec::new(),
        };
        for v in mask_rect.v0..mask_rect.v1 {
            for u in mask_rect.u0..mask_rect.u1 {
                let i = v * width + u;
                let d = depth[i];
                if mask[i] && d.is_finite() && d > 0.0 {
                    let local = obs.local(u, v);
                    obs.point_at[local] = obs.points.len() as u32;
                    obs.points.push(camera.unproject(u as u32, v as u32, d));
                    obs.pixels.push(i as u32);
                }
            }
        }
        if obs.points.len() < min_points {
            return Err(PoseError::TooFewPoints { valid: obs.points.len(), masked, required: min_points });
        }
        obs.centroid = obs.points.iter().copied().sum::<Vector>() / obs.points.len() as f32;
        obs.normals = (0..obs.points.len()).map(|k| obs.normal_at(k)).collect();
        obs.nearest = obs.nearest_map();
        obs.outline = obs.outline_map();
        Ok(obs)
    }

    #[inline]
    fn local(&self, u: usize, v: usize) -> usize {
        (v - self.roi.v0) * self.roi.width() + (u - self.roi.u0)
    }

    /// The point at pixel `(u, v)`, if the pixel is masked and has depth.
    #[inline]
    pub(crate) fn point_at(&self, u: usize, v: usize) -> Option<u32> {
        if !self.roi.contains(u, v) {
            return None;
        }
        let k = self.point_at[self.local(u, v)];
        (k != NONE).then_some(k)
    }

    /// Signed distance (pixels, positive outside) from the continuous image point `(u, v)` to
    /// the mask's outline, interpolated bilinearly between pixel centres: sub-pixel where the
    /// pixels themselves are decided at their centres. `None` off the ROI.
    pub(crate) fn outline_distance(&self, u: f32, v: f32) -> Option<f32> {
        let (x, y) = (u - 0.5 - self.roi.u0 as f32, v - 0.5 - self.roi.v0 as f32);
        let (w, h) = (self.roi.width(), self.roi.v1 - self.roi.v0);
        if x < 0.0 || y < 0.0 || x >= (w - 1) as f32 || y >= (h - 1) as f32 {
            return None;
        }
        let (x0, y0) = (x as usize, y as usize);
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let at = |dx: usize, dy: usize| self.outline[(y0 + dy) * w + x0 + dx];
        let top = at(0, 0) * (1.0 - fx) + at(1, 0) * fx;
        let bottom = at(0, 1) * (1.0 - fx) + at(1, 1) * fx;
        Some(top * (1.0 - fy) + bottom * fy)
    }

    /// The outline distance at every ROI pixel centre: outside, the distance to the nearest
    /// target pixel less half a pixel; on a target pixel next to a non-target one, -0.5; deeper
    /// inside, -1.5 (only the outline's neighbourhood matters).
    fn outline_map(&self) -> Vec<f32> {
        let (w, h) = (self.roi.width(), self.roi.v1 - self.roi.v0);
        let mut out = vec![0.0; w * h];
        for y in 0..h {
            for x in 0..w {
                let (u, v) = (x + self.roi.u0, y + self.roi.v0);
                let i = y * w + x;
                out[i] = if self.mask[v * self.width + u] {
                    let edge = [(0, 1), (2, 1), (1, 0), (1, 2)].iter().any(|&(du, dv)| {
                        let (nu, nv) = ((u + du).wrapping_sub(1), (v + dv).wrapping_sub(1));
                        nu >= self.width || nv >= self.height || !self.mask[nv * self.width + nu]
                    });
                    if edge { -0.5 } else { -1.5 }
                } else {
                    match self.nearest[i] {
                        NONE => f32::INFINITY,
                        k => {
                            let pix = self.pixels[k as usize] as usize;
                            let (du, dv) =
                                ((pix % self.width) as f32 - u as f32, (pix / self.width) as f32 - v as f32);
                            (du * du + dv * dv).sqrt() - 0.5
                        }
                    }
                };
            }
        }
        out
    }

    /// The observed point nearest (in the image) to pixel `(u, v)`; `None` far from the mask.
    #[inline]
    pub(crate) fn nearest_point(&self, u: usize, v: usize) -> Option<u32> {
        if !self.roi.contains(u, v) {
            return None;
        }
        let k = self.nearest[self.local(u, v)];
        (k != NONE).then_some(k)
    }

    /// Normal from the neighbouring points: central differences where both neighbours lie on
    /// the same surface, one-sided at the mask's border.
    fn normal_at(&self, k: usize) -> Vector {
        let pix = self.pixels[k] as usize;
        let (u, v) = (pix % self.width, pix / self.width);
        let p = self.points[k];
        let neighbour = |du: isize, dv: isize| -> Option<Vector> {
            let (nu, nv) = (u.checked_add_signed(du)?, v.checked_add_signed(dv)?);
            let q = self.points[self.point_at(nu, nv)? as usize];
            (self.depth[nv * self.width + nu] - self.depth[pix]).abs().lt(&DEPTH_STEP).then_some(q)
        };
        let tangent = |a: Option<Vector>, b: Option<Vector>| match (a, b) {
            (Some(a), Some(b)) => Some(a - b),
            (Some(a), None) => Some(a - p),
            (None, Some(b)) => Some(p - b),
            (None, None) => None,
        };
        let (Some(tu), Some(tv)) =
            (tangent(neighbour(1, 0), neighbour(-1, 0)), tangent(neighbour(0, 1), neighbour(0, -1)))
        else {
            return Vector::ZERO;
        };
        let n = tu.cross(tv).normalize_or_zero();
        if n.dot(self.eye - p) < 0.0 { -n } else { n }
    }

    /// For each ROI pixel, the observed point nearest to it in the image: two raster passes
    /// that pass nearest seeds on (an approximate Euclidean distance transform).
    fn nearest_map(&self) -> Vec<u32> {
        let (w, h) = (self.roi.width(), self.roi.v1 - self.roi.v0);
        let mut near = self.point_at.clone();
        let mut d2 = near.iter().map(|&k| if k == NONE { u64::MAX } else { 0 }).collect::<Vec<u64>>();
        let seed_xy = |k: u32| {
            let pix = self.pixels[k as usize] as usize;
            ((pix % self.width - self.roi.u0) as i64, (pix / self.width - self.roi.v0) as i64)
        };
        let mut relax = |x: usize, y: usize, offsets: &[(isize, isize)]| {
            let i = y * w + x;
            for &(dx, dy) in offsets {
                let (Some(nx), Some(ny)) = (x.checked_add_signed(dx), y.checked_add_signed(dy)) else {
                    continue;
                };
                if nx >= w || ny >= h {
                    continue;
                }
                let s = near[ny * w + nx];
                if s == NONE {
                    continue;
                }
                let (sx, sy) = seed_xy(s);
                let d = ((sx - x as i64).pow(2) + (sy - y as i64).pow(2)) as u64;
                if d < d2[i] {
                    d2[i] = d;
                    near[i] = s;
                }
            }
        };
        for y in 0..h {
            for x in 0..w {
                relax(x, y, &[(-1, 0), (-1, -1), (0, -1), (1, -1)]);
            }
        }
        for y in (0..h).rev() {
            for x in (0..w).rev() {
                relax(x, y, &[(1, 0), (1, 1), (0, 1), (-1, 1)]);
            }
        }
        near
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vision::Intrinsics;

    fn camera() -> CameraModel {
        CameraModel::looking_down(
            Intrinsics::from_fovy(64, 48, 54f32.to_radians()),
            Vector::new(0.5, 0.0, 0.7),
        )
    }

    #[test]
    fn flat_square_has_upward_normals_and_a_nearest_map() {
        let cam = camera();
        let n = 64 * 48;
        let depth = vec![0.6f32; n];
        let mask: Vec<bool> =
            (0..n).map(|i| (20..30).contains(&(i % 64)) && (10..20).contains(&(i / 64))).collect();
        let rgb = vec![0u8; 3 * n];
        let obs = Observation::new(&cam, &rgb, &depth, &mask, 10).unwrap();
        assert_eq!(obs.points.len(), 100);
        for nrm in &obs.normals {
            assert!((*nrm - Vector::Z).length() < 1e-4, "{nrm:?}");
        }
        // Pixel (10, 15) is left of the square: its nearest point is on the square's left column.
        let k = obs.nearest_point(10, 15).unwrap() as usize;
        assert_eq!((obs.pixels[k] as usize % 64, obs.pixels[k] as usize / 64), (20, 15));
        assert!(obs.point_at(10, 15).is_none() && obs.point_at(25, 15).is_some());
        // The outline runs along the square's edge: u = 20 exactly (pixel 20 spans [20, 21)).
        for (u, d) in [(20.0, 0.0), (19.5, 0.5), (18.5, 1.5), (20.5, -0.5)] {
            assert!((obs.outline_distance(u, 15.5).unwrap() - d).abs() < 1e-5, "{u}: {d}");
        }
    }
}
