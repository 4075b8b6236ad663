//! Fitting the model to the observation: correspondences in both directions, a robust
//! Gauss-Newton step on the pose, and the cost that ranks hypotheses.
//!
//! - Observed -> model: each observed point is matched to the nearest model sample that faces
//!   the camera, whose normal agrees with the observed one and that is drawn in the colour the
//!   point shows (label or body); residual point-to-plane along the model normal (the quick
//!   fits add a small point-to-point share that drags a face seen head-on along).
//! - Model -> observed, projective: each front-facing model sample is projected into the image.
//!   On a target pixel it is matched to the observed point there (point-to-plane: depth). Off
//!   the target, where the observation lies behind it, the model sticks out of the silhouette
//!   and is pulled across the line of sight by its sub-pixel distance to the mask's outline;
//!   where the observation lies in front it is occluded and ignored, and beyond the image
//!   border nothing is known.
//! - Support: model samples below the table are pushed up onto it.
//!
//! The step linearises a rotation `omega` about the observed centroid `c` and a translation
//! `tau`: `M' = M + omega x (M - c) + tau`.

use math::{Pose, Rotation, Vector};
use nalgebra::{Matrix6, Vector6};

use crate::colour::ColourClass;
use crate::observation::Observation;
use crate::template::{ModelTemplate, Surfel, SurfelGrid};

/// Observed and model normals must agree this well (cosine) to correspond.
const NORMAL_COS: f32 = 0.5;
/// A model point this far behind the observation at its pixel is hidden, m.
const OCCLUSION: f32 = 0.012;
/// Largest rotation (rad) and translation (m) one step may take.
const MAX_ROTATION_STEP: f32 = 0.3;
const MAX_TRANSLATION_STEP: f32 = 0.03;
/// Weight of one model sample below the support, against a total of 1 for each direction of
/// correspondences: a few millimetres of penetration outweigh a good fit.
const SUPPORT_WEIGHT: f32 = 0.05;
/// Cost of a model point hidden by something else (less than an unexplained one: occlusion is
/// normal in a pile, but a pose should not hide in it).
const OCCLUDED_COST: f32 = 0.1;

/// How a front-facing model point relates to the image.
enum ModelPair {
    /// On a target pixel: the observed point there.
    Surface(Vector),
    /// Sticking out of the silhouette: where it should be, at the same depth, just inside the
    /// mask's outline (a pull across the line of sight only; depth comes from the surface
    /// pairs). The point itself when it is inside the outline already.
    Silhouette(Vector),
    /// Behind something that is not the target, or behind another part of the target.
    Occluded,
    /// Far from the target.
    Outside,
}

/// A refinement schedule: iterations and the correspondence radius from its first to its last
/// value (geometric), robust scale `sigma`, and the share of point-to-point residual in
/// observed -> model pairs (it drags a far-off face along, but the samples' discreteness
/// biases it by millimetres near face edges, so refinement leaves it out).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Schedule {
    pub(crate) iterations: usize,
    pub(crate) radius: (f32, f32),
    pub(crate) sigma: f32,
    pub(crate) point_share: f32,
}

/// The model, the observation, and which samples of each take part.
#[derive(Clone, Copy)]
pub(crate) struct Fit<'a> {
    pub(crate) template: &'a ModelTemplate,
    pub(crate) obs: &'a Observation<'a>,
    /// Observed point indices.
    pub(crate) data: &'a [u32],
    /// The colour class of every observed point, or `None` to match on geometry alone.
    pub(crate) colours: Option<&'a [ColourClass]>,
    /// Model samples projected into the image: a prefix of the template's (uniformly random)
    /// samples.
    pub(crate) model_samples: usize,
    /// The samples observed points are matched to.
    pub(crate) surface: &'a SurfelGrid,
    /// Height of the surface the object rests on: samples below it are pushed up.
    pub(crate) support_z: Option<f32>,
}

/// The normal equations of one Gauss-Newton step: the upper triangle of `sum w j j^T` and
/// `sum w r j`, accumulated in f64.
#[derive(Clone, Copy)]
struct Normal {
    h: [f64; 21],
    g: [f64; 6],
}

impl Normal {
    fn new() -> Self {
        Self { h: [0.0; 21], g: [0.0; 6] }
    }

    #[inline]
    fn add_row(&mut self, j: [f32; 6], r: f32, w: f32) {
        let j = j.map(|x| x as f64);
        let (w, wr) = (w as f64, (w * r) as f64);
        let mut k = 0;
        for a in 0..6 {
            let wa = w * j[a];
            for &jb in &j[a..] {
                self.h[k] += wa * jb;
                k += 1;
            }
            self.g[a] += wr * j[a];
        }
    }

    /// `self + other * scale`.
    fn add_scaled(&mut self, other: &Normal, scale: f64) {
        for (a, b) in self.h.iter_mut().zip(&other.h) {
            *a += b * scale;
        }
        for (a, b) in self.g.iter_mut().zip(&other.g) {
            *a += b * scale;
        }
    }

    /// Residual `e . n` of a model point `m` (relative to the centroid) with normal `n`.
    #[inline]
    fn add_plane(&mut self, m: Vector, n: Vector, r: f32, w: f32) {
        let a = n.cross(m);
        self.add_row([a.x, a.y, a.z, -n.x, -n.y, -n.z], r, w);
    }

    /// Residual vector `e = p - M` of a model point `m` (relative to the centroid): the three
    /// rows `J = [[m]x, -I]` summed in closed form, `J^T J = [[|m|^2 I - m m^T, [m]x],
    /// [-[m]x, I]]` and `J^T e = (e x m, -e)`.
    #[inline]
    fn add_point(&mut self, m: Vector, e: Vector, w: f32) {
        let (m, e, w) = (m.as_dvec3(), e.as_dvec3(), w as f64);
        let m2 = m.length_squared();
        let g = e.cross(m);
        // Upper triangle, row by row: (0,0..6), (1,1..6), (2,2..6), (3,3..6), (4,4..6), (5,5).
        let add = [
            m2 - m.x * m.x,
            -m.x * m.y,
            -m.x * m.z,
            0.0,
            -m.z,
            m.y,
            m2 - m.y * m.y,
            -m.y * m.z,
            m.z,
            0.0,
            -m.x,
            m2 - m.z * m.z,
            -m.y,
            m.x,
            0.0,
            1.0,
            0.0,
            0.0,
            1.0,
            0.0,
            1.0,
        ];
        for (h, a) in self.h.iter_mut().zip(add) {
            *h += w * a;
        }
        for (k, v) in [g.x, g.y, g.z, -e.x, -e.y, -e.z].into_iter().enumerate() {
            self.g[k] += w * v;
        }
    }

    /// The damped step `(omega, tau)`, or `None` when the system is singular.
    fn solve(&self, weight: f64) -> Option<(Vector, Vector)> {
        let mut h = Matrix6::<f64>::zeros();
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                h[(a, b)] = self.h[k];
                h[(b, a)] = self.h[k];
                k += 1;
            }
            // Relative (Marquardt) plus absolute damping keeps unobserved directions still;
            // rotations are scaled by an object-sized lever arm of 5 cm.
            let scale = if a < 3 { 0.0025 } else { 1.0 };
            h[(a, a)] = h[(a, a)] * 1.001 + 1e-6 * weight * scale;
        }
        let x = h.cholesky()?.solve(&-Vector6::from_column_slice(&self.g));
        let (omega, tau) = (
            Vector::new(x[0] as f32, x[1] as f32, x[2] as f32),
            Vector::new(x[3] as f32, x[4] as f32, x[5] as f32),
        );
        let clamp = |v: Vector, max: f32| if v.length() > max { v * (max / v.length()) } else { v };
        Some((clamp(omega, MAX_ROTATION_STEP), clamp(tau, MAX_TRANSLATION_STEP)))
    }
}

/// The world point at z-depth `z` on the ray through the continuous image point `(u, v)`.
#[inline]
fn unproject(camera: &vision::CameraModel, u: f32, v: f32, z: f32) -> Vector {
    let k = &camera.intrinsics;
    camera.camera_to_world.transform_point(Vector::new((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z))
}

#[inline]
fn cauchy(r: f32, sigma: f32) -> f32 {
    1.0 / (1.0 + (r / sigma) * (r / sigma))
}

impl Fit<'_> {
    /// The model sample nearest to observed point `k` within `radius` that faces the camera and
    /// agrees with the observed normal: its world position and normal.
    #[inline]
    fn data_pair(&self, pose: &Pose, inverse: Rotation, k: usize, radius: f32) -> Option<(Vector, Vector)> {
        let p = self.obs.points[k];
        let q = inverse * (p - pose.translation);
        let view = inverse * (p - self.obs.eye);
        let n_obs = inverse * self.obs.normals[k];
        // Without an observed normal any camera-facing sample will do.
        let (n_obs, min_cos) = if n_obs == Vector::ZERO { (-view, 0.0) } else { (n_obs, NORMAL_COS) };
        // A point in the label colour lies on the label, one in a body colour off it.
        let label = match self.colours.map(|c| c[k]) {
            Some(ColourClass::Label) => Some(true),
            Some(ColourClass::Body) => Some(false),
            Some(ColourClass::Unknown) | None => None,
        };
        let (mut best, mut best_d2): (Option<Surfel>, f32) = (None, radius * radius);
        let surfels = &self.surface.surfels;
        self.surface.grid.for_each_near(q, |range| {
            for s in &surfels[range] {
                let d2 = (q - s.p).length_squared();
                if d2 < best_d2
                    && s.n.dot(view) < 0.0
                    && s.n.dot(n_obs) >= min_cos
                    && label.is_none_or(|l| l == s.label)
                {
                    best_d2 = d2;
                    best = Some(*s);
                }
            }
        });
        best.map(|s| (pose.transform_point(s.p), pose.rotation * s.n))
    }

    /// Where model point `m` (world) with normal `n` (world) falls in the image; `None` when it
    /// faces away from the camera or falls outside the image.
    #[inline]
    fn model_pair(&self, m: Vector, n: Vector) -> Option<ModelPair> {
        let obs = self.obs;
        if n.dot(m - obs.eye) >= 0.0 {
            return None;
        }
        // Beyond the image border nothing is known either way.
        let (u, v, z) = obs.camera.project_world(m)?;
        if u < 0.0 || v < 0.0 || u >= obs.width as f32 || v >= obs.height as f32 {
            return None;
        }
        let (pu, pv) = (u as usize, v as usize);
        let i = pv * obs.width + pu;
        let observed = obs.depth[i];
        let in_front = observed.is_finite() && observed > 0.0 && observed < z - OCCLUSION;
        if obs.mask[i] {
            return Some(match obs.point_at(pu, pv) {
                // Another part of the target hides this one.
                Some(_) if in_front => ModelPair::Occluded,
                Some(k) => ModelPair::Surface(obs.points[k as usize]),
                None => ModelPair::Outside,
            });
        }
        if in_front {
            return Some(ModelPair::Occluded);
        }
        // Sticking out: pulled across the line of sight by its sub-pixel distance to the
        // outline, toward the nearest target pixel (a sample just inside the outline, on a
        // pixel decided outside, is held where it is).
        let (Some(k), Some(d)) = (obs.nearest_point(pu, pv), obs.outline_distance(u, v)) else {
            return Some(ModelPair::Outside);
        };
        let pix = obs.pixels[k as usize] as usize;
        let toward = ((pix % obs.width) as f32 + 0.5 - u, (pix / obs.width) as f32 + 0.5 - v);
        let len = (toward.0 * toward.0 + toward.1 * toward.1).sqrt();
        if d <= 0.0 || len < 1e-6 {
            return Some(ModelPair::Silhouette(m));
        }
        let step = d / len;
        Some(ModelPair::Silhouette(unproject(obs.camera, u + toward.0 * step, v + toward.1 * step, z)))
    }

    /// Runs `schedule` from `pose`; returns the refined pose.
    pub(crate) fn refine(&self, mut pose: Pose, schedule: Schedule) -> Pose {
        let t = self.template;
        let c = self.obs.centroid;
        let n_model = self.model_samples.min(t.points.len());
        for it in 0..schedule.iterations {
            let f = if schedule.iterations > 1 { it as f32 / (schedule.iterations - 1) as f32 } else { 1.0 };
            let radius = schedule.radius.0 * (schedule.radius.1 / schedule.radius.0).powf(f);
            let sigma = schedule.sigma.min(radius);
            let inverse = pose.rotation.inverse();
            let (mut data, mut model) = (Normal::new(), Normal::new());
            let (mut w_data, mut w_model) = (0.0f64, 0.0f64);
            for &k in self.data {
                let Some((m, n)) = self.data_pair(&pose, inverse, k as usize, radius) else { continue };
                let e = self.obs.points[k as usize] - m;
                let r = e.dot(n);
                let w = cauchy(r, sigma);
                data.add_plane(m - c, n, r, w);
                if schedule.point_share > 0.0 {
                    data.add_point(m - c, e, schedule.point_share * cauchy(e.length(), radius));
                }
                w_data += w as f64;
            }
            let mut support = Normal::new();
            for j in 0..n_model {
                let (m, n) = (pose.transform_point(t.points[j]), pose.rotation * t.normals[j]);
                // Nothing sinks into its support: whatever hides below the visible surface must
                // still rest on it, which fixes a roll that the visible surface leaves open.
                if let Some(z) = self.support_z.filter(|&z| m.z < z) {
                    support.add_plane(m - c, Vector::Z, z - m.z, SUPPORT_WEIGHT);
                }
                match self.model_pair(m, n) {
                    Some(ModelPair::Surface(p)) => {
                        let r = (p - m).dot(n);
                        if r.abs() < radius {
                            let w = cauchy(r, sigma);
                            model.add_plane(m - c, n, r, w);
                            w_model += w as f64;
                        }
                    }
                    Some(ModelPair::Silhouette(p)) => {
                        let e = p - m;
                        if e.length() < 3.0 * radius {
                            let w = cauchy(e.length(), radius);
                            model.add_point(m - c, e, w);
                            w_model += w as f64;
                        }
                    }
                    _ => {}
                }
            }
            if w_data + w_model <= 0.0 {
                break;
            }
            // Each direction weighs the same however many pairs it has.
            let mut total = Normal::new();
            for (part, w) in [(data, w_data), (model, w_model), (support, 1.0)] {
                if w > 0.0 {
                    total.add_scaled(&part, 1.0 / w);
                }
            }
            let Some((omega, tau)) = total.solve(2.0) else { break };
            let step = Rotation::from_scaled_axis(omega);
            pose =
                Pose::from_parts(step * (pose.translation - c) + c + tau, (step * pose.rotation).normalize());
            if omega.length() < 2e-4 && tau.length() < 5e-5 {
                break;
            }
        }
        pose
    }

    /// Truncated quadratic misfit of `pose`, 0 (perfect) to 2: the mean over observed points of
    /// `min(d / tau, 1)^2` (d to the surface near the nearest compatible model sample) plus the
    /// same mean over front-facing model samples (d along the normal to the observed point at
    /// their pixel or, outside the silhouette, across the line of sight to the outline; 1 far
    /// from the target, 0.1 where something else hides them).
    pub(crate) fn cost(&self, pose: &Pose, tau: f32) -> f32 {
        let t = self.template;
        let rho = |d: f32| (d / tau).min(1.0).powi(2);
        let inverse = pose.rotation.inverse();
        let mut data = 0.0;
        for &k in self.data {
            data += match self.data_pair(pose, inverse, k as usize, 2.0 * tau) {
                Some((m, n)) => rho(self.surface_distance(self.obs.points[k as usize] - m, n)),
                None => 1.0,
            };
        }
        let (mut model, mut seen) = (0.0, 0usize);
        for j in 0..self.model_samples.min(t.points.len()) {
            let (m, n) = (pose.transform_point(t.points[j]), pose.rotation * t.normals[j]);
            let Some(pair) = self.model_pair(m, n) else { continue };
            seen += 1;
            model += match pair {
                ModelPair::Surface(p) => rho((p - m).dot(n).abs()),
                ModelPair::Silhouette(p) => rho((p - m).length()),
                ModelPair::Occluded => OCCLUDED_COST,
                ModelPair::Outside => 1.0,
            };
        }
        data / self.data.len().max(1) as f32 + if seen > 0 { model / seen as f32 } else { 1.0 }
    }

    /// Distance from a point at offset `e` from a model sample with normal `n` to the sampled
    /// surface: the normal offset, and the tangential offset beyond the sample spacing (within
    /// it the point may well lie on the surface between samples).
    #[inline]
    fn surface_distance(&self, e: Vector, n: Vector) -> f32 {
        let normal = e.dot(n);
        let tangential = ((e - n * normal).length() - self.surface.spacing).max(0.0);
        (normal * normal + tangential * tangential).sqrt()
    }

    /// Share of the observed points within `tol` of a compatible model sample at `pose`.
    pub(crate) fn inlier_fraction(&self, pose: &Pose, tol: f32) -> f32 {
        let inverse = pose.rotation.inverse();
        let inliers = self
            .data
            .iter()
            .filter(|&&k| {
                self.data_pair(pose, inverse, k as usize, 2.0 * tol)
                    .is_some_and(|(m, n)| self.surface_distance(self.obs.points[k as usize] - m, n) < tol)
            })
            .count();
        inliers as f32 / self.data.len().max(1) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_point_rows_match_three_plane_rows() {
        // Invariant: a point residual is the sum of its three axis residuals.
        let (m, e, w) = (Vector::new(0.03, -0.02, 0.05), Vector::new(0.001, 0.004, -0.002), 0.7);
        let mut closed = Normal::new();
        closed.add_point(m, e, w);
        let mut rows = Normal::new();
        rows.add_row([0.0, -m.z, m.y, -1.0, 0.0, 0.0], e.x, w);
        rows.add_row([m.z, 0.0, -m.x, 0.0, -1.0, 0.0], e.y, w);
        rows.add_row([-m.y, m.x, 0.0, 0.0, 0.0, -1.0], e.z, w);
        for (a, b) in closed.h.iter().zip(&rows.h).chain(closed.g.iter().zip(&rows.g)) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }
}
