//! Render and compare: the model drawn at a candidate pose by the world's camera renderer,
//! compared pixel by pixel with the observed depth, the target mask and the colours.
//!
//! Pixel costs, averaged over the occlusion-aware union of the rendered and observed target:
//! - rendered and observed target: `min(|depth difference| / 1 cm, 1)`, plus 1 when the colours
//!   differ (chromaticity, so shading does not count: this is what tells a box's label side
//!   from its plain side when depth cannot);
//! - rendered where the observation is not the target: 2, unless something observed lies in
//!   front of the model there (occluded: not counted);
//! - observed target the model does not cover: 2.

use math::{Pose, Vector};
use world::render::RgbdFrameMut;
use world::{ObjectModel, SceneRenderer};

use crate::colour::colours_differ;
use crate::observation::{Observation, Rect};

/// Depth differences are measured against this, m (and truncated at it).
const DEPTH_SCALE: f32 = 0.01;
/// Observation this far in front of the rendered model hides it, m.
const OCCLUSION: f32 = 0.01;
/// Cost of a pixel in the union that only one side covers.
const MISS: f32 = 2.0;
/// Segment id the candidate is rendered with.
const SEGMENT: u16 = 1;

/// Reusable render buffers, sized for the camera.
pub(crate) struct Scratch {
    rgb: Vec<u8>,
    depth: Vec<f32>,
    segmentation: Vec<u16>,
}

impl Scratch {
    pub(crate) fn new(pixels: usize) -> Self {
        Self { rgb: vec![0; 3 * pixels], depth: vec![0.0; pixels], segmentation: vec![0; pixels] }
    }
}

/// How a candidate's rendering compares with the observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RenderScore {
    /// Mean pixel cost over the union (lower is better; 2 when nothing overlaps).
    pub(crate) cost: f32,
    /// Intersection over the occlusion-aware union.
    pub(crate) iou: f32,
    /// Root mean square depth difference where both see the target, m.
    pub(crate) depth_rmse: f32,
    /// Share of the pixels both the rendering and the mask cover whose observed colour is the
    /// rendered one (0 when none overlap).
    pub(crate) colour_agreement: f32,
    /// Share of the rendered pixels where the camera sees more than [`OCCLUSION`] beyond the
    /// model's surface, through where the model would be (0 when nothing is rendered).
    pub(crate) see_through: f32,
    /// Centroid of the mask less that of the visible rendering, pixels: how far the rendering
    /// should move across the image (zero when either is empty).
    pub(crate) shift: (f32, f32),
    /// Mean rendered depth of the visible rendering, m (converts the shift to metres).
    pub(crate) depth_mean: f32,
}

/// The pixels the model's world bounding box can cover at `pose` (the whole image when part of
/// it is behind the camera).
fn projected_rect(obs: &Observation<'_>, model: &ObjectModel, pose: &Pose) -> Rect {
    let full = Rect { u0: 0, v0: 0, u1: obs.width, v1: obs.height };
    let aabb = model.world_aabb(*pose);
    let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
    for corner in aabb.vertices() {
        let Some((u, v, z)) = obs.camera.project_world(corner) else { return full };
        if z <= 1e-3 {
            return full;
        }
        lo = lo.min(Vector::new(u, v, 0.0));
        hi = hi.max(Vector::new(u, v, 0.0));
    }
    let clamp = |x: f32, max: usize| (x.max(0.0) as usize).min(max);
    Rect {
        u0: clamp(lo.x.floor(), obs.width),
        v0: clamp(lo.y.floor(), obs.height),
        u1: clamp(hi.x.ceil() + 1.0, obs.width),
        v1: clamp(hi.y.ceil() + 1.0, obs.height),
    }
}

/// Renders `model` alone at `pose` and compares it with the observation.
pub(crate) fn render_score(
    model: &ObjectModel,
    pose: &Pose,
    obs: &Observation<'_>,
    scratch: &mut Scratch,
) -> RenderScore {
    let worst = RenderScore {
        cost: MISS,
        iou: 0.0,
        depth_rmse: f32::INFINITY,
        colour_agreement: 0.0,
        see_through: 1.0,
        shift: (0.0, 0.0),
        depth_mean: 0.0,
    };
    let mut renderer = SceneRenderer::new();
    renderer.add_object(model, *pose, SEGMENT, None);
    let frame = RgbdFrameMut {
        rgb: &mut scratch.rgb,
        depth: &mut scratch.depth,
        segmentation: &mut scratch.segmentation,
    };
    if renderer.render_into(obs.camera, frame).is_err() {
        return worst;
    }
    let rect = projected_rect(obs, model, pose).union(&obs.mask_rect);
    let (mut cost, mut union, mut overlap, mut differ) = (0.0f32, 0usize, 0usize, 0usize);
    let (mut rendered_n, mut beyond) = (0usize, 0usize);
    let (mut depth_sq, mut depth_n) = (0.0f32, 0usize);
    // Pixel sums of the mask and of the visible rendering (with its depth), for the shift.
    let (mut mask_sum, mut mask_n) = ((0.0f64, 0.0f64), 0usize);
    let (mut seen_sum, mut seen_depth, mut seen_n) = ((0.0f64, 0.0f64), 0.0f64, 0usize);
    for v in rect.v0..rect.v1 {
        for u in rect.u0..rect.u1 {
            let i = v * obs.width + u;
            let rendered = scratch.segmentation[i] == SEGMENT;
            let target = obs.mask[i];
            let observed = obs.depth[i];
            let has_depth = observed.is_finite() && observed > 0.0;
            let occluded = rendered && !target && has_depth && observed < scratch.depth[i] - OCCLUSION;
            if target {
                mask_sum = (mask_sum.0 + u as f64, mask_sum.1 + v as f64);
                mask_n += 1;
            }
            if rendered {
                rendered_n += 1;
                beyond += usize::from(has_depth && observed > scratch.depth[i] + OCCLUSION);
            }
            if rendered && !occluded {
                seen_sum = (seen_sum.0 + u as f64, seen_sum.1 + v as f64);
                seen_depth += scratch.depth[i] as f64;
                seen_n += 1;
            }
            match (rendered, target) {
                (true, true) => {
                    union += 1;
                    overlap += 1;
                    if has_depth {
                        let d = observed - scratch.depth[i];
                        cost += (d.abs() / DEPTH_SCALE).min(1.0);
                        depth_sq += d * d;
                        depth_n += 1;
                    }
                    if colours_differ(&obs.rgb[3 * i..3 * i + 3], &scratch.rgb[3 * i..3 * i + 3]) {
                        cost += 1.0;
                        differ += 1;
                    }
                }
                (true, false) => {
                    if !occluded {
                        union += 1;
                        cost += MISS;
                    }
                }
                (false, true) => {
                    union += 1;
                    cost += MISS;
                }
                (false, false) => {}
            }
        }
    }
    if union == 0 {
        return worst;
    }
    let (shift, depth_mean) = if mask_n > 0 && seen_n > 0 {
        let (m, r) = (mask_n as f64, seen_n as f64);
        (
            ((mask_sum.0 / m - seen_sum.0 / r) as f32, (mask_sum.1 / m - seen_sum.1 / r) as f32),
            (seen_depth / r) as f32,
        )
    } else {
        ((0.0, 0.0), 0.0)
    };
    RenderScore {
        cost: cost / union as f32,
        iou: overlap as f32 / union as f32,
        depth_rmse: if depth_n > 0 { (depth_sq / depth_n as f32).sqrt() } else { f32::INFINITY },
        colour_agreement: if overlap > 0 { 1.0 - differ as f32 / overlap as f32 } else { 0.0 },
        see_through: if rendered_n > 0 { beyond as f32 / rendered_n as f32 } else { 1.0 },
        shift,
        depth_mean,
    }
}
