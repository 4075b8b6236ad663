//! The estimator: configuration and the pipeline from a frame to a pose.

use std::f32::consts::PI;

use math::{Pose, Rotation, Vector, rotation_angle_between};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rayon::prelude::*;
use vision::CameraModel;
use world::ObjectModel;
use world::layout::TABLE_TOP_Z;

use crate::colour::{ColourClass, Palette};
use crate::hypotheses::{dominant_normal, orientations, principal_axis};
use crate::icp::{Fit, Schedule};
use crate::observation::Observation;
use crate::render_score::{RenderScore, Scratch, render_score};
use crate::{Explanation, ModelTemplate, PoseError, PoseEstimate};

/// Placements kept for the quick fit, per hypothesis refined fully.
const COARSE_KEEP_PER_HYPOTHESIS: usize = 6;
/// Observed points the quick fit of every orientation hypothesis uses.
const COARSE_POINTS: usize = 64;
/// Model samples the quick fit uses (about half face the camera).
const COARSE_MODEL_SAMPLES: usize = 160;
/// Model samples splatted to place a hypothesis.
const SPLAT_SAMPLES: usize = 250;
/// Model samples the full refinement uses.
const FINE_MODEL_SAMPLES: usize = 700;
/// The quick fit: a few steps with a wide radius.
const COARSE: Schedule = Schedule { iterations: 4, radius: (0.03, 0.015), sigma: 0.006, point_share: 0.1 };
/// Finalists rendered at most, and how much worse than the best fit (factor, offset) they may
/// be.
const RENDERED: usize = 4;
const RENDER_SLACK: (f32, f32) = (2.0, 0.03);
/// The refinement of the hypotheses (iterations set by [`Estimator::iterations`]).
const FINE: Schedule = Schedule { iterations: 15, radius: (0.015, 0.005), sigma: 0.004, point_share: 0.0 };
/// The winner's last steps.
const POLISH: Schedule = Schedule { iterations: 6, radius: (0.006, 0.004), sigma: 0.003, point_share: 0.0 };
/// Symmetric variants of the winner whose coloured fit is within this of the best one's are
/// ones the colours cannot tell apart (the label is out of sight): a prior chooses among them.
/// The variants share their geometry, so only label pixels matched or not move the cost; a
/// visible label moves it by its share of the points, tenths. The variants are not polished
/// again, and on a noisy frame with its camera a little off they differ by up to ~0.025 with
/// the label out of sight (a second look at a box on its side), so 0.02 let that noise choose.
const PRIOR_SLACK: f32 = 0.05;
/// Slides of the winner by the silhouettes' centroid difference, at most, and the smallest one
/// worth a rendering, pixels.
const SLIDES: usize = 2;
const MIN_SLIDE_PX: f32 = 0.1;
/// Truncation of the quick fit's cost and of the refined one, m.
const COARSE_TAU: f32 = 0.012;
const FINE_TAU: f32 = 0.006;
/// An observed point within this of the model surface is an inlier, m.
const INLIER_TOL: f32 = 0.005;
/// A refined fit worse than this (of 2: half its points unexplained) explains nothing.
const MAX_FIT_COST: f32 = 1.0;
/// A pose may sink this far into its support before it counts as impossible, m.
const SUPPORT_SLACK: f32 = 0.005;
/// Hypotheses closer than this (rotation modulo symmetry, rad; translation, m) are one.
const DISTINCT_COARSE: (f32, f32) = (20.0 * PI / 180.0, 0.02);
const DISTINCT_FINE: (f32, f32) = (8.0 * PI / 180.0, 0.01);
/// World up only joins the dominant normal as an up direction when they differ by this (cos).
const SEPARATE_UP_COS: f32 = 0.985;

/// Pose estimator configuration (builder style); [`Estimator::estimate`] runs it.
///
/// Deterministic: the one seed ([`Estimator::seed`], default 0) draws the model's surface
/// samples and the observed points each fit uses, from ChaCha8 streams; the same inputs and
/// seed give the same pose bit for bit. A caller that wants independent draws per scene derives
/// the seed from the scene seed (e.g. with `world::seed::splitmix64`).
#[derive(Clone, Debug, PartialEq)]
#[must_use]
pub struct Estimator {
    yaw_steps: usize,
    hypotheses: usize,
    iterations: usize,
    points: usize,
    model_points: usize,
    min_points: usize,
    support_z: Option<f32>,
    seed: u64,
}

impl Default for Estimator {
    fn default() -> Self {
        Self {
            yaw_steps: 12,
            hypotheses: 6,
            iterations: 15,
            points: 300,
            model_points: 2000,
            min_points: 30,
            support_z: Some(TABLE_TOP_Z),
            seed: 0,
        }
    }
}

impl Estimator {
    /// The defaults: 12 yaw steps (30 deg) for each of the 6 object axes turned along the
    /// dominant normal and world up, and 24 roll steps about the observed long axis; the best 6
    /// distinct quick fits refined with 15 ICP iterations on 200 of 300 observed points; at most
    /// 4 of those rendered; 2000 model surface samples; seed 0; resting on the table top.
    pub fn new() -> Self {
        Self::default()
    }

    /// Yaw steps per axis and up direction in the hypothesis grid (the roll sweep about the long
    /// axis takes twice as many), rounded up to a multiple of 4 so that the grid holds every
    /// quarter turn and symmetric duplicates drop out exactly.
    pub fn yaw_steps(mut self, steps: usize) -> Self {
        self.yaw_steps = steps.max(1).next_multiple_of(4);
        self
    }

    /// Distinct hypotheses refined fully ([`Estimator::iterations`]); the quick fits before
    /// them are 6 times as many.
    pub fn hypotheses(mut self, count: usize) -> Self {
        self.hypotheses = count.max(1);
        self
    }

    /// ICP iterations of the full refinement.
    pub fn iterations(mut self, iterations: usize) -> Self {
        self.iterations = iterations.max(1);
        self
    }

    /// Observed points the winner's final polish uses (fewer if the mask has fewer); the
    /// refinement uses two thirds of them, the quick fits 64.
    pub fn points(mut self, points: usize) -> Self {
        self.points = points.max(COARSE_POINTS);
        self
    }

    /// Surface samples of the model template.
    pub fn model_points(mut self, points: usize) -> Self {
        self.model_points = points.max(FINE_MODEL_SAMPLES);
        self
    }

    /// Masked pixels with depth below which there is nothing to fit ([`PoseError::TooFewPoints`]).
    pub fn min_points(mut self, points: usize) -> Self {
        self.min_points = points.max(3);
        self
    }

    /// Height of the surface the object rests on (default the table top): poses whose lowest
    /// point is more than 5 mm below it are rejected. `None` accepts any height.
    pub fn support_z(mut self, z: Option<f32>) -> Self {
        self.support_z = z;
        self
    }

    /// The seed of every random draw: the model's surface samples and the observed points the
    /// fits use.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// The model prepared with this configuration's sample count and seed, for
    /// [`Estimator::estimate_with`].
    pub fn template(&self, model: &ObjectModel) -> ModelTemplate {
        ModelTemplate::new(model, self.model_points, self.seed)
    }

    /// Estimates the pose of `model` from one frame: `rgb` (interleaved, 3 bytes a pixel),
    /// `depth` (z-depth in metres, 0 = no return) and `mask` (the target's pixels), all
    /// row-major for `camera`'s image.
    pub fn estimate(
        &self,
        model: &ObjectModel,
        rgb: &[u8],
        depth: &[f32],
        mask: &[bool],
        camera: &CameraModel,
    ) -> Result<PoseEstimate, PoseError> {
        self.estimate_with(&self.template(model), rgb, depth, mask, camera)
    }

    /// [`Estimator::estimate`] where the orientation is roughly known beforehand (`prior`: the
    /// pose a robot expects after its own action): of the symmetric variants the colours seen
    /// cannot tell apart (a box with its label out of sight), the one nearest `prior`.
    pub fn estimate_near(
        &self,
        model: &ObjectModel,
        rgb: &[u8],
        depth: &[f32],
        mask: &[bool],
        camera: &CameraModel,
        prior: Rotation,
    ) -> Result<PoseEstimate, PoseError> {
        self.estimate_from(&self.template(model), rgb, depth, mask, camera, Some(prior))
    }

    /// How well each model at its pose explains `mask` in the frame, measured as an estimate
    /// is ([`PoseEstimate`]'s mask IoU and colour agreement), with no fit: poses fitted to one
    /// mask judged against another. The mask is read once for all of them.
    pub fn explanations(
        &self,
        posed: &[(&ObjectModel, Pose)],
        rgb: &[u8],
        depth: &[f32],
        mask: &[bool],
        camera: &CameraModel,
    ) -> Result<Vec<Explanation>, PoseError> {
        let obs = Observation::new(camera, rgb, depth, mask, self.min_points)?;
        let mut scratch = Scratch::new(camera.intrinsics.pixel_count());
        Ok(posed
            .iter()
            .map(|(model, pose)| {
                let score = render_score(model, pose, &obs, &mut scratch);
                Explanation { mask_iou: score.iou, colour_agreement: score.colour_agreement }
            })
            .collect())
    }

    /// [`Estimator::estimate`] with a template built once (see [`Estimator::template`]).
    pub fn estimate_with(
        &self,
        template: &ModelTemplate,
        rgb: &[u8],
        depth: &[f32],
        mask: &[bool],
        camera: &CameraModel,
    ) -> Result<PoseEstimate, PoseError> {
        self.estimate_from(template, rgb, depth, mask, camera, None)
    }

    /// The estimate, with or without a prior orientation.
    ///
    /// The steps: the observed points drawn and classified by colour; orientation hypotheses
    /// placed and quickly fitted (`hypotheses_fitted`); the best distinct ones refined
    /// (`finalists`); the finalists rendered and compared (`rendered_best`); the winner
    /// polished (`polished`) and slid across the line of sight (`slid`); with a prior, the
    /// variant nearest it (`nearest_variant`).
    fn estimate_from(
        &self,
        template: &ModelTemplate,
        rgb: &[u8],
        depth: &[f32],
        mask: &[bool],
        camera: &CameraModel,
        prior: Option<Rotation>,
    ) -> Result<PoseEstimate, PoseError> {
        let obs = Observation::new(camera, rgb, depth, mask, self.min_points)?;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let data = sample_indices(obs.points.len(), self.points, &mut rng);
        let palette = Palette::new(template.model());
        let colours: Vec<ColourClass> =
            obs.pixels.iter().map(|&i| palette.classify(&rgb[3 * i as usize..3 * i as usize + 3])).collect();
        let fits = self.fits(template, &obs, &data, &colours);

        let coarse_fits = self.hypotheses_fitted(template, &obs, camera, &fits);
        let (seeds, finalists) = self.finalists(template, &coarse_fits, &fits);
        let pixels = camera.intrinsics.pixel_count();
        let best = rendered_best(template, &finalists, &obs, pixels)
            .ok_or(PoseError::NoHypothesisConverged { hypotheses: seeds })?;
        let mut scratch = Scratch::new(pixels);
        let best = self.polished(template, &fits.polish, &obs, &mut scratch, best);
        let (score, pose) = self.slid(template, camera, &obs, &mut scratch, best);
        let pose = prior.map_or(pose, |prior| nearest_variant(template, &fits.polish, pose, prior));
        Ok(PoseEstimate {
            pose,
            depth_rmse: score.depth_rmse,
            mask_iou: score.iou,
            inlier_fraction: fits.polish.inlier_fraction(&pose, INLIER_TOL),
            colour_agreement: score.colour_agreement,
            see_through: score.see_through,
        })
    }

    /// Which observed points (`data`, a uniform random order) and model samples each stage
    /// matches.
    fn fits<'a>(
        &self,
        template: &'a ModelTemplate,
        obs: &'a Observation<'a>,
        data: &'a [u32],
        colours: &'a [ColourClass],
    ) -> Fits<'a> {
        // Hypotheses are placed and quickly fitted on geometry alone: symmetric duplicates are
        // gone from them, and colour picks the variant before the refinement.
        let coarse = Fit {
            colours: None,
            template,
            obs,
            data: &data[..data.len().min(COARSE_POINTS)],
            model_samples: COARSE_MODEL_SAMPLES,
            surface: &template.coarse,
            support_z: self.support_z,
        };
        // Placements are only ranked: half the quick fit's samples do.
        let placement = Fit {
            data: &data[..data.len().min(COARSE_POINTS / 2)],
            model_samples: COARSE_MODEL_SAMPLES / 2,
            ..coarse
        };
        // The final polish of the winner uses every sample; the refinement of the hypotheses
        // two thirds of them.
        let polish = Fit {
            colours: Some(colours),
            template,
            obs,
            data,
            model_samples: FINE_MODEL_SAMPLES,
            surface: &template.fine,
            support_z: self.support_z,
        };
        let fine = Fit {
            data: &data[..(2 * data.len()).div_ceil(3)],
            model_samples: 2 * FINE_MODEL_SAMPLES / 3,
            ..polish
        };
        Fits { placement, coarse, coloured: Fit { colours: Some(colours), ..coarse }, fine, polish }
    }

    /// Step 1, hypotheses: each object axis along the dominant normal (and world up), yaw
    /// swept, and turns about the observed long axis; placed so that the model's visible
    /// surface centroid is the observed centroid; the more plausible placements quickly fitted.
    /// Best first.
    fn hypotheses_fitted(
        &self,
        template: &ModelTemplate,
        obs: &Observation<'_>,
        camera: &CameraModel,
        fits: &Fits<'_>,
    ) -> Vec<(f32, Pose)> {
        let mut ups: Vec<Vector> = dominant_normal(&obs.normals).into_iter().collect();
        if ups.first().is_none_or(|n| n.dot(Vector::Z) < SEPARATE_UP_COS) {
            ups.push(Vector::Z);
        }
        let view = (obs.centroid - obs.eye).normalize_or(-Vector::Z);
        // Splat bins about twice the pixel footprint of the samples' spacing at the target.
        let sample_spacing =
            template.fine.spacing * (template.points.len() as f32 / SPLAT_SAMPLES as f32).sqrt();
        let footprint = camera.intrinsics.fy / (obs.centroid - obs.eye).length().max(0.1);
        let bin = (2.0 * sample_spacing * footprint).max(2.0);
        let mut rotations = orientations(&ups, self.yaw_steps);
        if let Some(axis) = principal_axis(&obs.points, obs.centroid) {
            // Twice as fine: thin features (a handle) fix the roll, and they are quickly out of
            // the refinement's reach.
            rotations.extend(orientations(&[axis], 2 * self.yaw_steps));
        }
        let rotations = unique_modulo(rotations, template.symmetries());
        // Each hypothesis is independent of the others: both cores share them, and the
        // results keep their order, so the estimate is the one a single thread makes.
        let mut placed: Vec<(f32, Pose)> = rotations
            .into_par_iter()
            .filter_map(|r| {
                // First guess from the camera-facing samples, then the centroid of what a
                // z-buffer at that guess sees (parts hidden behind others left out).
                let c = template.visible_centroid(r, view, SPLAT_SAMPLES)?;
                let guess = Pose::from_parts(obs.centroid - r * c, r);
                let c = template.splat_centroid(&guess, camera, SPLAT_SAMPLES, bin).unwrap_or(c);
                let pose = Pose::from_parts(obs.centroid - r * c, r);
                Some((fits.placement.cost(&pose, COARSE_TAU), pose))
            })
            .collect();
        // Only the more plausible placements get the quick fit.
        placed.sort_by(|a, b| a.0.total_cmp(&b.0));
        let keep = self.hypotheses * COARSE_KEEP_PER_HYPOTHESIS;
        let mut coarse_fits: Vec<(f32, Pose)> = placed[..keep.min(placed.len())]
            .par_iter()
            .map(|(_, pose)| {
                let pose = fits.coarse.refine(*pose, COARSE);
                (fits.coarse.cost(&pose, COARSE_TAU), pose)
            })
            .collect();
        coarse_fits.sort_by(|a, b| a.0.total_cmp(&b.0));
        coarse_fits
    }

    /// Step 2: the best distinct quick fits, each as the symmetric variant whose label agrees
    /// best with the colours seen, refined fully; impossible poses (in the table) and fits that
    /// explain little dropped; the distinct ones near the best kept for rendering, the dearest
    /// step. Returns how many were refined, and the finalists.
    fn finalists(
        &self,
        template: &ModelTemplate,
        coarse_fits: &[(f32, Pose)],
        fits: &Fits<'_>,
    ) -> (usize, Vec<Pose>) {
        let seeds = distinct(coarse_fits, template, self.hypotheses, DISTINCT_COARSE);
        let seeds: Vec<Pose> = seeds
            .iter()
            .map(|seed| {
                template
                    .symmetries()
                    .iter()
                    .map(|&s| Pose::from_parts(seed.translation, (seed.rotation * s).normalize()))
                    .map(|p| (fits.coloured.cost(&p, COARSE_TAU), p))
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map_or(*seed, |(_, p)| p)
            })
            .collect();
        let schedule = Schedule { iterations: self.iterations, ..FINE };
        let mut refined: Vec<(f32, Pose)> = seeds
            .par_iter()
            .map(|&pose| {
                let pose = fits.fine.refine(pose, schedule);
                (fits.fine.cost(&pose, FINE_TAU), pose)
            })
            .filter(|(cost, pose)| *cost <= MAX_FIT_COST && pose.is_finite() && self.rests(template, pose))
            .collect();
        refined.sort_by(|a, b| a.0.total_cmp(&b.0));
        let threshold = refined.first().map_or(0.0, |(c, _)| RENDER_SLACK.0 * c + RENDER_SLACK.1);
        let near: Vec<(f32, Pose)> = refined.iter().copied().filter(|(c, _)| *c <= threshold).collect();
        (seeds.len(), distinct(&near, template, RENDERED, DISTINCT_FINE))
    }

    /// Step 4: the winner polished with every sample and a tight radius, kept if it renders no
    /// worse.
    fn polished(
        &self,
        template: &ModelTemplate,
        polish: &Fit<'_>,
        obs: &Observation<'_>,
        scratch: &mut Scratch,
        (score, pose): (RenderScore, Pose),
    ) -> (RenderScore, Pose) {
        let polished = polish.refine(pose, POLISH);
        if polished.is_finite() && self.rests(template, &polished) {
            let polished_score = render_score(template.model(), &polished, obs, scratch);
            if polished_score.cost <= score.cost {
                return (polished_score, polished);
            }
        }
        (score, pose)
    }

    /// Step 5: slides across the line of sight by the difference of the silhouettes' centroids
    /// while the rendering improves: the fit pins depth and tilt, but a face seen head-on is
    /// held in its plane only by its few outline samples, while every pixel of the rendering
    /// counts here.
    fn slid(
        &self,
        template: &ModelTemplate,
        camera: &CameraModel,
        obs: &Observation<'_>,
        scratch: &mut Scratch,
        (mut score, mut pose): (RenderScore, Pose),
    ) -> (RenderScore, Pose) {
        for _ in 0..SLIDES {
            let (du, dv) = score.shift;
            if du.hypot(dv) < MIN_SLIDE_PX {
                break;
            }
            let k = &camera.intrinsics;
            let lateral = camera.camera_to_world.rotation
                * Vector::new(du * score.depth_mean / k.fx, dv * score.depth_mean / k.fy, 0.0);
            let slid = Pose::from_parts(pose.translation + lateral, pose.rotation);
            let slid_score = render_score(template.model(), &slid, obs, scratch);
            if slid_score.cost >= score.cost || !self.rests(template, &slid) {
                break;
            }
            (score, pose) = (slid_score, slid);
        }
        (score, pose)
    }

    /// Whether the object at `pose` does not sink into its support.
    fn rests(&self, template: &ModelTemplate, pose: &Pose) -> bool {
        self.support_z.is_none_or(|z| template.lowest_z(pose) >= z - SUPPORT_SLACK)
    }
}

/// Of the symmetric variants of `pose` that fit the colours as well as the best one
/// ([`PRIOR_SLACK`]), the one nearest `prior`.
fn nearest_variant(template: &ModelTemplate, fit: &Fit<'_>, pose: Pose, prior: Rotation) -> Pose {
    let variants: Vec<(f32, Pose)> = template
        .symmetries()
        .iter()
        .map(|&s| Pose::from_parts(pose.translation, (pose.rotation * s).normalize()))
        .map(|p| (fit.cost(&p, FINE_TAU), p))
        .collect();
    let best = variants.iter().map(|(c, _)| *c).fold(f32::INFINITY, f32::min);
    variants
        .into_iter()
        .filter(|(c, _)| *c <= best + PRIOR_SLACK)
        .map(|(_, p)| p)
        .min_by(|a, b| {
            rotation_angle_between(a.rotation, prior).total_cmp(&rotation_angle_between(b.rotation, prior))
        })
        .unwrap_or(pose)
}

/// The fits of one estimate: which observed points and model samples each stage matches
/// ([`Estimator::fits`]).
struct Fits<'a> {
    /// Ranks the placed hypotheses (half the quick fit's samples).
    placement: Fit<'a>,
    /// The quick fit of the more plausible placements, on geometry alone.
    coarse: Fit<'a>,
    /// The quick fit's samples with colour: picks a hypothesis's symmetric variant.
    coloured: Fit<'a>,
    /// The full refinement of the distinct hypotheses (two thirds of the samples).
    fine: Fit<'a>,
    /// The winner's polish (every sample).
    polish: Fit<'a>,
}

/// Step 3, render and compare: each finalist with each of its symmetric variants; depth and
/// silhouette rank the shapes, colour picks among poses that depth cannot tell apart. `None`
/// when there is no finalist.
fn rendered_best(
    template: &ModelTemplate,
    finalists: &[Pose],
    obs: &Observation<'_>,
    pixels: usize,
) -> Option<(RenderScore, Pose)> {
    let candidates: Vec<Pose> = finalists
        .iter()
        .flat_map(|pose| {
            template
                .symmetries()
                .iter()
                .map(|&s| Pose::from_parts(pose.translation, (pose.rotation * s).normalize()))
        })
        .collect();
    // Rendered on both cores, each with scratch buffers of its own (of `pixels`); the first of
    // the cheapest wins, as in order.
    let scores: Vec<RenderScore> = candidates
        .par_iter()
        .map_init(|| Scratch::new(pixels), |scratch, c| render_score(template.model(), c, obs, scratch))
        .collect();
    let mut best: Option<(RenderScore, Pose)> = None;
    for (score, candidate) in scores.into_iter().zip(candidates) {
        if best.is_none_or(|(b, _)| score.cost < b.cost) {
            best = Some((score, candidate));
        }
    }
    best
}

/// `count` of `0..n` drawn without replacement (a partial Fisher-Yates shuffle), in draw order,
/// so that every prefix is a uniform subsample too.
fn sample_indices(n: usize, count: usize, rng: &mut ChaCha8Rng) -> Vec<u32> {
    let mut all: Vec<u32> = (0..n as u32).collect();
    let count = count.min(n);
    for i in 0..count {
        let j = rng.random_range(i..n);
        all.swap(i, j);
    }
    all.truncate(count);
    all
}

/// `rotations` without those that equal an earlier one up to a symmetry of the shape (the
/// render stage puts the symmetric variants back).
fn unique_modulo(rotations: Vec<math::Rotation>, symmetries: &[math::Rotation]) -> Vec<math::Rotation> {
    if symmetries.len() < 2 {
        return rotations;
    }
    let mut out: Vec<math::Rotation> = Vec::with_capacity(rotations.len());
    for r in rotations {
        // 1e-4 in |dot| is about 1.6 deg.
        if !out.iter().any(|kept| symmetries[1..].iter().any(|&s| kept.dot(r * s).abs() > 1.0 - 1e-4)) {
            out.push(r);
        }
    }
    out
}

/// Up to `count` poses from `sorted` (best first), skipping any within `tol` (rotation modulo
/// the template's symmetries, translation) of one already taken.
fn distinct(sorted: &[(f32, Pose)], template: &ModelTemplate, count: usize, tol: (f32, f32)) -> Vec<Pose> {
    let mut out: Vec<Pose> = Vec::with_capacity(count);
    for (_, pose) in sorted {
        if out.len() == count {
            break;
        }
        let duplicate = out.iter().any(|kept| {
            (kept.translation - pose.translation).length() < tol.1
                && template
                    .symmetries()
                    .iter()
                    .any(|&s| rotation_angle_between(kept.rotation * s, pose.rotation) < tol.0)
        });
        if !duplicate {
            out.push(*pose);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::{Catalogue, ObjectClass};

    #[test]
    fn symmetric_hypotheses_are_dropped() {
        let cat = Catalogue::builtin();
        let t = ModelTemplate::new(cat.model(ObjectClass::CrackerBox), 800, 0);
        let rotations = orientations(&[Vector::new(0.1, 0.2, 1.0).normalize()], 12);
        assert_eq!(unique_modulo(rotations, t.symmetries()).len(), 72 / 4);
    }
}
