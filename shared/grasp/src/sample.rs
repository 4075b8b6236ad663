//! Pick and place grasps: the candidate pipeline and the draw.

use std::f32::consts::FRAC_1_SQRT_2;

use math::{Pose, Vector};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use vision::{CameraModel, Intrinsics, smooth_depth};
use world::render::segment_of_pile_object;
use world::{ObjectModel, SceneRenderer};

use crate::cloud::check_len;
use crate::{Grasp, GraspError, crease_mask, dilate, edge_mask, mask_of_segment, normals, point_cloud};

/// Returns further than this from a pixel's own are left out of its mean, m.
pub const SMOOTHING_STEP_M: f32 = 0.01;
/// Pixels to either side whose normals [`crease_mask`] compares.
pub const CREASE_STRIDE: usize = 2;

/// Distance of the pre-place viewpoint in front of (toward -y from) the placement, m.
pub const PLACE_VIEW_DISTANCE: f32 = 0.5;
/// Width of the pre-place view, pixels.
pub const PLACE_VIEW_WIDTH: u32 = 160;
/// Height of the pre-place view, pixels.
pub const PLACE_VIEW_HEIGHT: u32 = 120;
/// Vertical field of view of the pre-place view, degrees.
pub const PLACE_VIEW_FOVY_DEG: f32 = 45.0;
/// Smallest +y component of a place grasp's approach (world frame): cos 45 deg, so that the tool
/// comes in through the shelf's open front.
pub const PLACE_APPROACH_MIN_Y: f32 = FRAC_1_SQRT_2;

/// How grasps are sampled.
#[derive(Clone, Copy, Debug)]
#[must_use]
pub struct GraspParams {
    /// Grasps drawn (without replacement; all candidates when there are fewer); default
    /// [`DEFAULT_GRASPS`].
    pub count: usize,
    /// Laplacian magnitude of the normal image above which a pixel is an edge, on exact depth
    /// (an exact render: [`GraspParams::exact`], and every place grasp's); default 0.5.
    pub edge_threshold: f32,
    /// The same on smoothed depth (a camera's, [`GraspParams::smoothing`] > 0); default 0.8.
    /// The camera's noise left in the smoothed normals reaches 0.5 on flat faces: with 0.5 (and
    /// creases at 20 deg), the target of 5 of 60 validation scenes of the realistic world had no
    /// candidate at all, with 0.8 and 30 deg 3 (simworld's `grasp_candidates` example).
    pub smoothed_edge_threshold: f32,
    /// On smoothed depth, a turn of the normal larger than this across [`CREASE_STRIDE`]
    /// pixels either side is a crease ([`crease_mask`]), degrees; default 30. A box's fold is
    /// 90; the camera's noise on a face tilted from it reaches 20. Beyond 30 the smoothing's
    /// blur of a fold between parts passes for a face (normals 20 deg off the surface's).
    pub crease_turn_deg: f32,
    /// Radius of the square dilation of the edge mask, pixels; default 2 (a 5 x 5 square).
    pub dilation: usize,
    /// Radius of the depth smoothing before pick grasps' normals ([`smooth_depth`], with
    /// creases found by [`crease_mask`]), pixels; default 2 (a 5 x 5 window) for a camera's
    /// noisy depth, 0 (none) for an exact render ([`GraspParams::exact`]).
    pub smoothing: usize,
}

/// Grasps drawn by default: 32, as ReorientBot at inference (it uses 100 for data generation).
pub const DEFAULT_GRASPS: usize = 32;

impl Default for GraspParams {
    fn default() -> Self {
        Self {
            count: DEFAULT_GRASPS,
            edge_threshold: 0.5,
            smoothed_edge_threshold: 0.8,
            crease_turn_deg: 30.0,
            dilation: 2,
            smoothing: 2,
        }
    }
}

impl GraspParams {
    /// For exact depth (the truth's render, as the oracle and the labeller see it): no
    /// smoothing.
    pub fn exact() -> Self {
        Self { smoothing: 0, ..Self::default() }
    }

    /// Sets [`GraspParams::count`].
    pub fn count(mut self, count: usize) -> Self {
        self.count = count;
        self
    }

    /// Sets [`GraspParams::edge_threshold`].
    pub fn edge_threshold(mut self, edge_threshold: f32) -> Self {
        self.edge_threshold = edge_threshold;
        self
    }

    /// Sets [`GraspParams::dilation`].
    pub fn dilation(mut self, dilation: usize) -> Self {
        self.dilation = dilation;
        self
    }
}

/// Pick grasps `eta_1` (world frame) on the pixels of `mask` (the target's segmentation,
/// predicted or true): depth smoothed ([`smooth_depth`]) -> cloud -> normals -> edge mask -> dilate -> the remaining masked pixels
/// with valid normals are the candidates; `params.count` of them are drawn without replacement
/// with `rng` (all, in random order, when there are fewer).
///
/// Works on any depth image (z-depth in metres, 0 for no return) with its camera.
pub fn pick_grasps(
    depth: &[f32],
    camera: &CameraModel,
    mask: &[bool],
    params: &GraspParams,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<Grasp>, GraspError> {
    check_len("depth image", depth.len(), camera)?;
    let candidates = if params.smoothing > 0 {
        // A camera's depth is noisy: normals come from its edge-keeping mean.
        let (width, height) = (camera.intrinsics.width as usize, camera.intrinsics.height as usize);
        let smooth = smooth_depth(depth, width, height, params.smoothing, SMOOTHING_STEP_M);
        candidates(&smooth, camera, mask, params)?
    } else {
        candidates(depth, camera, mask, params)?
    };
    Ok(draw(candidates, params.count, rng))
}

/// The pre-place viewpoint of a placement: [`PLACE_VIEW_DISTANCE`] toward -y from the placement's
/// origin, looking along +y at it, world +z up in the image.
pub fn place_camera(placement: &Pose) -> CameraModel {
    let target = placement.translation;
    CameraModel::looking_at(
        Intrinsics::from_fovy(PLACE_VIEW_WIDTH, PLACE_VIEW_HEIGHT, PLACE_VIEW_FOVY_DEG.to_radians()),
        target - PLACE_VIEW_DISTANCE * Vector::Y,
        target,
        Vector::Z,
    )
}

/// A rendered depth within this of the camera's is the model seen, not hidden or misplaced: a
/// few times a depth camera's axial noise at the pile's 0.6 m, well under an object's thickness.
pub const SEEN_DEPTH_TOLERANCE_M: f32 = 0.015;

/// Pick grasps `eta_1` (world frame) on the object model at `pose` (its estimated pile pose)
/// where the camera saw it: the model rendered alone in `camera`'s image, its pixels where the
/// observed `depth` has a return within [`SEEN_DEPTH_TOLERANCE_M`] of the render's, then the
/// pipeline of [`pick_grasps`] on the render (exact: nothing smoothed, whatever `params` says).
///
/// A grasp sampled on a camera's depth lies off the model by the sensor's noise and the pose
/// estimate's error, with normals smoothed across its edges; one sampled here has the model's
/// own contact and normal, on the faces the camera confirmed: not those a neighbour covers, nor
/// those a misfit put where nothing is.
pub fn pick_grasps_on_model(
    depth: &[f32],
    camera: &CameraModel,
    model: &ObjectModel,
    pose: &Pose,
    params: &GraspParams,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<Grasp>, GraspError> {
    check_len("depth image", depth.len(), camera)?;
    let segment = segment_of_pile_object(0);
    let mut renderer = SceneRenderer::new();
    renderer.add_object(model, *pose, segment, None);
    let rendered = renderer.render(camera);
    let seen: Vec<bool> = (rendered.segmentation.iter().zip(&rendered.depth).zip(depth))
        .map(|((&s, &model_depth), &observed)| {
            s == segment && observed > 0.0 && (observed - model_depth).abs() < SEEN_DEPTH_TOLERANCE_M
        })
        .collect();
    if !seen.contains(&true) {
        let covered = rendered.segmentation.iter().filter(|&&s| s == segment).count();
        return Err(GraspError::ModelNotSeen { class: model.class, covered });
    }
    let candidates = candidates(&rendered.depth, camera, &seen, &GraspParams { smoothing: 0, ..*params })?;
    Ok(draw(candidates, params.count, rng))
}

/// Place grasps `eta_2` in the OBJECT frame: the object model rendered alone at `placement` (its
/// world pose on the shelf) from the pre-place viewpoint ([`place_camera`]), the same pipeline
/// as [`pick_grasps`], then only the grasps whose world approach has a +y component of at least
/// [`PLACE_APPROACH_MIN_Y`] (approachable through the open front of the shelf); `params.count`
/// of those are drawn and expressed in the object frame.
pub fn place_grasps(
    model: &ObjectModel,
    placement: &Pose,
    params: &GraspParams,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<Grasp>, GraspError> {
    let camera = place_camera(placement);
    let segment = segment_of_pile_object(0);
    let mut renderer = SceneRenderer::new();
    renderer.add_object(model, *placement, segment, None);
    let frame = renderer.render(&camera);
    let mask = mask_of_segment(&frame.segmentation, segment);
    if !mask.contains(&true) {
        let p = placement.translation;
        return Err(GraspError::NotVisible { class: model.class, x: p.x, y: p.y, z: p.z });
    }
    // The model's own render is exact: nothing to smooth.
    let candidates = candidates(&frame.depth, &camera, &mask, &GraspParams { smoothing: 0, ..*params })?;
    let total = candidates.len();
    let to_object = placement.inverse();
    let kept: Vec<Grasp> = candidates
        .into_iter()
        .filter(|g| g.approach().y >= PLACE_APPROACH_MIN_Y)
        .map(|g| g.transformed(&to_object))
        .collect();
    if kept.is_empty() {
        return Err(GraspError::NotApproachable { class: model.class, candidates: total });
    }
    Ok(draw(kept, params.count, rng))
}

/// Every grasp candidate under `mask`, in pixel order.
fn candidates(
    depth: &[f32],
    camera: &CameraModel,
    mask: &[bool],
    params: &GraspParams,
) -> Result<Vec<Grasp>, GraspError> {
    check_len("depth image", depth.len(), camera)?;
    check_len("mask", mask.len(), camera)?;
    let mask_pixels = mask.iter().filter(|&&m| m).count();
    if mask_pixels == 0 {
        return Err(GraspError::EmptyMask { pixels: mask.len() });
    }
    let (width, height) = (camera.intrinsics.width as usize, camera.intrinsics.height as usize);
    let cloud = point_cloud(depth, camera)?;
    let normals = normals(&cloud, width, height, camera.camera_to_world.translation);
    let smoothed = params.smoothing > 0;
    let threshold = if smoothed { params.smoothed_edge_threshold } else { params.edge_threshold };
    let mut edges = edge_mask(&normals, mask, width, height, threshold);
    if smoothed {
        let creases = crease_mask(&normals, mask, (width, height), CREASE_STRIDE, params.crease_turn_deg);
        edges.iter_mut().zip(creases).for_each(|(e, c)| *e |= c);
    }
    let removed = dilate(&edges, width, height, params.dilation);
    let grasps: Vec<Grasp> = (0..mask.len())
        .filter(|&i| mask[i] && !removed[i] && normals[i] != Vector::ZERO)
        .map(|i| Grasp { point: cloud[i], normal: normals[i] })
        .collect();
    if grasps.is_empty() {
        return Err(GraspError::NoCandidates {
            mask_pixels,
            edge_pixels: edges.iter().filter(|&&e| e).count(),
            dilation: params.dilation,
            threshold,
        });
    }
    Ok(grasps)
}

/// `count` of `items` drawn without replacement (a partial Fisher-Yates shuffle), in draw order.
fn draw<T>(mut items: Vec<T>, count: usize, rng: &mut ChaCha8Rng) -> Vec<T> {
    let k = count.min(items.len());
    for i in 0..k {
        let j = rng.random_range(i..items.len());
        items.swap(i, j);
    }
    items.truncate(k);
    items
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::SeedableRng;

    #[test]
    fn draw_is_without_replacement() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut got = draw((0..50).collect::<Vec<_>>(), 20, &mut rng);
        assert_eq!(got.len(), 20);
        got.sort_unstable();
        got.dedup();
        assert_eq!(got.len(), 20);
        let mut all = draw((0..10).collect::<Vec<_>>(), 32, &mut rng);
        all.sort_unstable();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert!(draw((0..10).collect::<Vec<_>>(), 0, &mut rng).is_empty());
    }

    #[test]
    fn setters_set() {
        let p = GraspParams::default().count(100).edge_threshold(0.3).dilation(4);
        assert_eq!((p.count, p.edge_threshold, p.dilation), (100, 0.3, 4));
        let d = GraspParams::default();
        assert_eq!((d.count, d.edge_threshold, d.dilation), (32, 0.5, 2));
    }

    #[test]
    fn place_camera_looks_along_plus_y_from_the_front() {
        let placement = Pose::from_translation(Vector::new(0.1, 0.7, 0.45));
        let cam = place_camera(&placement);
        assert!((cam.camera_to_world.translation - Vector::new(0.1, 0.2, 0.45)).length() < 1e-6);
        assert!((cam.camera_to_world.rotation * Vector::Z - Vector::Y).length() < 1e-6);
        // Image up is world +z: the camera's y (down) axis is world -z.
        assert!((cam.camera_to_world.rotation * Vector::Y + Vector::Z).length() < 1e-6);
        let (u, v, d) = cam.project_world(placement.translation).unwrap();
        assert!((u - 80.0).abs() < 1e-3 && (v - 60.0).abs() < 1e-3 && (d - 0.5).abs() < 1e-6);
    }
}
