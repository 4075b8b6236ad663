//! The RGB-D camera: ray casting against the world's parry shapes.
//!
//! For every primitive (a convex part of an object or a fixed plate) the renderer projects its
//! bounding box into the image and casts only the rays of the pixels inside that rectangle, each
//! against that one shape in the shape's local frame ([`crate::raycast`], exact for cuboids,
//! cylinders and hulls), bounded by the nearest hit so far: a
//! z-buffer filled by ray casting; distances along the rays are converted to z-depth.
//!
//! Output per pixel: z-depth in metres (0 where nothing was hit), RGB with Lambertian shading of
//! the part colour (label colour on the front face of labelled parts), and the segment id
//! ([`SEGMENT_BACKGROUND`] for the environment, `i + 1` for pile object `i`).

use math::{Pose, Rotation, Vector};
use parry3d::query::Ray;
use parry3d::shape::SharedShape;
use vision::CameraModel;

use crate::WorldError;
use crate::catalogue::{Colour, FRONT, ObjectModel};
use crate::layout::StaticPart;
use crate::raycast::RayCaster;

/// Segment id of everything that is not an object of the pile (floor, table, shelf).
pub const SEGMENT_BACKGROUND: u16 = 0;
/// Segment id of objects already standing on the shelf.
pub const SEGMENT_SHELF_OBJECT: u16 = u16::MAX - 1;
/// Segment id of a placement-target preview.
pub const SEGMENT_PREVIEW: u16 = u16::MAX;

/// Segment id of pile object `index`.
pub fn segment_of_pile_object(index: usize) -> u16 {
    index as u16 + 1
}

/// Direction toward the light (world frame), above and slightly in front of the pile.
const LIGHT: Vector = Vector::new(0.3, -0.35, 1.0);
/// The shade of a surface facing away from the light: a colour is drawn at
/// `AMBIENT + DIFFUSE * cos` of itself, `cos` the angle to the light's, clamped at 0.
pub const AMBIENT: f32 = 0.35;
/// What facing the light adds to [`AMBIENT`].
pub const DIFFUSE: f32 = 0.65;
/// A hit counts as the label face when its normal is within ~25 deg of the front direction.
const LABEL_COS: f32 = 0.9;

/// Caller-owned image buffers, row-major, `width * height` pixels each (RGB: 3 bytes a pixel).
/// The camera process renders straight into shared memory through this.
pub struct RgbdFrameMut<'a> {
    /// 8-bit RGB, `3 * width * height` bytes.
    pub rgb: &'a mut [u8],
    /// z-depth, metres; 0 where nothing was hit.
    pub depth: &'a mut [f32],
    /// Segment id per pixel (ground truth, for training and evaluation only).
    pub segmentation: &'a mut [u16],
}

/// An owned RGB-D frame with its camera.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbdFrame {
    /// The camera that took it.
    pub camera: CameraModel,
    /// 8-bit RGB, row-major.
    pub rgb: Vec<u8>,
    /// z-depth, metres; 0 where nothing was hit.
    pub depth: Vec<f32>,
    /// Segment id per pixel.
    pub segmentation: Vec<u16>,
}

impl RgbdFrame {
    /// The frame as a robot gets it: the segmentation is the world's truth and stays behind.
    pub fn without_segmentation(mut self) -> Self {
        self.segmentation.fill(0);
        self
    }

    /// Zeroed buffers for `camera`.
    pub fn new(camera: CameraModel) -> Self {
        let n = camera.intrinsics.pixel_count();
        Self { camera, rgb: vec![0; 3 * n], depth: vec![0.0; n], segmentation: vec![0; n] }
    }

    /// Borrows the buffers for rendering into.
    pub fn as_mut(&mut self) -> RgbdFrameMut<'_> {
        RgbdFrameMut { rgb: &mut self.rgb, depth: &mut self.depth, segmentation: &mut self.segmentation }
    }
}

#[derive(Clone)]
struct Primitive {
    shape: SharedShape,
    caster: RayCaster,
    pose: Pose,
    colour: Colour,
    label_colour: Option<Colour>,
    /// The object's front direction in the primitive's local frame.
    front_local: Vector,
    segment: u16,
}

/// A set of shapes to draw, built once per scene and rendered from any camera.
#[derive(Clone, Default)]
pub struct SceneRenderer {
    primitives: Vec<Primitive>,
}

impl SceneRenderer {
    /// Nothing to draw yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds fixed environment parts (segment [`SEGMENT_BACKGROUND`]).
    pub fn add_static(&mut self, parts: &[StaticPart]) {
        for p in parts {
            self.primitives.push(Primitive {
                shape: p.shape.clone(),
                caster: RayCaster::new(&p.shape),
                pose: p.pose,
                colour: p.colour,
                label_colour: None,
                front_local: Vector::ZERO,
                segment: SEGMENT_BACKGROUND,
            });
        }
    }

    /// Adds an object at `pose` with segment id `segment`; `tint` replaces its colours.
    pub fn add_object(&mut self, model: &ObjectModel, pose: Pose, segment: u16, tint: Option<Colour>) {
        for part in &model.parts {
            self.primitives.push(Primitive {
                shape: part.shape.clone(),
                caster: RayCaster::new(&part.shape),
                pose: pose * part.pose,
                colour: tint.unwrap_or(part.colour),
                label_colour: if part.labelled { Some(tint.unwrap_or(model.label_colour)) } else { None },
                front_local: part.pose.rotation.inverse() * FRONT,
                segment,
            });
        }
    }

    /// Renders into caller-provided buffers (see [`RgbdFrameMut`]), every pixel written.
    pub fn render_into(&self, camera: &CameraModel, out: RgbdFrameMut<'_>) -> Result<(), WorldError> {
        let n = camera.intrinsics.pixel_count();
        check_len("rgb", out.rgb.len(), 3 * n)?;
        check_len("depth", out.depth.len(), n)?;
        check_len("segmentation", out.segmentation.len(), n)?;
        out.depth.fill(f32::INFINITY);
        out.rgb.fill(0);
        out.segmentation.fill(SEGMENT_BACKGROUND);
        for prim in &self.primitives {
            self.cast_primitive(
                camera,
                prim,
                |idx, colour| {
                    out.rgb[3 * idx..3 * idx + 3].copy_from_slice(&colour);
                    out.segmentation[idx] = prim.segment;
                },
                out.depth,
            );
        }
        for d in out.depth.iter_mut() {
            if !d.is_finite() {
                *d = 0.0;
            }
        }
        Ok(())
    }

    /// Renders into new buffers.
    pub fn render(&self, camera: &CameraModel) -> RgbdFrame {
        let mut frame = RgbdFrame::new(*camera);
        // The buffers are sized for the camera, so the length checks cannot fail.
        let _ = self.render_into(camera, frame.as_mut());
        frame
    }

    /// Pixels segment `segment` would cover if nothing else were in the scene.
    pub fn unoccluded_pixels(&self, camera: &CameraModel, segment: u16) -> usize {
        let mut depth = vec![f32::INFINITY; camera.intrinsics.pixel_count()];
        for prim in self.primitives.iter().filter(|p| p.segment == segment) {
            // Only the coverage matters; the depth bound keeps each pixel counted once.
            self.cast_primitive(camera, prim, |_, _| {}, &mut depth);
        }
        depth.iter().filter(|d| d.is_finite()).count()
    }

    /// Casts the rays of `prim`'s screen rectangle; for every hit nearer than `depth[pixel]` it
    /// lowers `depth[pixel]` and calls `hit(pixel, colour)`.
    fn cast_primitive(
        &self,
        camera: &CameraModel,
        prim: &Primitive,
        mut hit: impl FnMut(usize, Colour),
        depth: &mut [f32],
    ) {
        let k = &camera.intrinsics;
        let Some((u0, u1, v0, v1)) = screen_rect(camera, prim) else { return };
        let to_local: Rotation = prim.pose.rotation.inverse() * camera.camera_to_world.rotation;
        let origin = prim.pose.inverse_transform_point(camera.camera_to_world.translation);
        // dir_local(u, v) = base + u * du + v * dv: the pixel ray, linear in the pixel indices.
        let du = to_local * Vector::new(1.0 / k.fx, 0.0, 0.0);
        let dv = to_local * Vector::new(0.0, 1.0 / k.fy, 0.0);
        let base = to_local * k.pixel_ray(0, 0);
        let light = prim.pose.rotation.inverse() * LIGHT.normalize();
        let width = k.width as usize;
        for v in v0..v1 {
            let row = base + dv * v as f32;
            for u in u0..u1 {
                let idx = v * width + u;
                // Unit directions (the fallback parry casts want them); `scale` turns distance
                // along the ray into z-depth.
                let dir = row + du * u as f32;
                let scale = dir.length_recip();
                let ray = Ray::new(origin, dir * scale);
                let bound = depth[idx];
                let max_toi = if bound.is_finite() { bound / scale } else { f32::MAX };
                let Some((toi, n)) = prim.caster.cast(&ray, max_toi) else { continue };
                let z = toi * scale;
                if z >= bound {
                    continue;
                }
                depth[idx] = z;
                let base_colour = match prim.label_colour {
                    Some(c) if n.dot(prim.front_local) > LABEL_COS => c,
                    _ => prim.colour,
                };
                let shade = AMBIENT + DIFFUSE * n.dot(light).max(0.0);
                let colour = base_colour.map(|c| (c as f32 * shade).round().min(255.0) as u8);
                hit(idx, colour);
            }
        }
    }
}

fn check_len(buffer: &'static str, got: usize, expected: usize) -> Result<(), WorldError> {
    if got == expected { Ok(()) } else { Err(WorldError::BufferSize { buffer, got, expected }) }
}

/// The pixel rectangle `[u0, u1) x [v0, v1)` that holds the projection of `prim`'s bounding box;
/// `None` when the box lies wholly outside the view frustum (one side plane has every corner
/// outside), the whole image when part of the box is behind the camera.
fn screen_rect(camera: &CameraModel, prim: &Primitive) -> Option<(usize, usize, usize, usize)> {
    let k = &camera.intrinsics;
    let (w, h) = (k.width as f32, k.height as f32);
    let corners = prim
        .shape
        .compute_aabb(&prim.pose)
        .vertices()
        .map(|c| camera.camera_to_world.inverse_transform_point(c));
    // Side planes of the frustum through the camera centre: x >= z (0 - cx) / fx, etc.
    let (left, right) = (-k.cx / k.fx, (w - k.cx) / k.fx);
    let (top, bottom) = (-k.cy / k.fy, (h - k.cy) / k.fy);
    let outside = [
        corners.iter().all(|p| p.x < p.z * left),
        corners.iter().all(|p| p.x > p.z * right),
        corners.iter().all(|p| p.y < p.z * top),
        corners.iter().all(|p| p.y > p.z * bottom),
    ];
    if outside.iter().any(|&o| o) {
        return None;
    }
    let (mut umin, mut umax, mut vmin, mut vmax) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    for p in corners {
        match k.project(p) {
            Some((u, v)) if p.z > 1e-3 => {
                umin = umin.min(u);
                umax = umax.max(u);
                vmin = vmin.min(v);
                vmax = vmax.max(v);
            }
            _ => return Some((0, k.width as usize, 0, k.height as usize)),
        }
    }
    let clamp = |x: f32, hi: f32| x.clamp(0.0, hi) as usize;
    let (u0, u1) = (clamp(umin.floor(), w), clamp(umax.ceil() + 1.0, w));
    let (v0, v1) = (clamp(vmin.floor(), h), clamp(vmax.ceil() + 1.0, h));
    (u0 < u1 && v0 < v1).then_some((u0, u1, v0, v1))
}
