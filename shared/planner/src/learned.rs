//! `reorientdiff`, `reorientdiff-noguide`, `reorientbot` and `m1m2-grid` as `episode::Planner`s.

use std::path::Path;
use std::time::Instant;

use episode::belief::obstacles_around;
use episode::candidates::{candidates_clear_of, resting_pose, table_grid};
use episode::{Belief, Observer, PlanContext, Planner, StageTimes};
use grasp::{Grasp, GraspParams, pick_grasps, pick_grasps_on_model, place_grasps};
use math::{Pose, pose_to_array, quat_from_xyzw};
use models::reorientbot::{Pickable, Reorientable};
use models::sampler::{Noise, Request, SamplerConfig, SamplerModels, Samples, sample};
use models::{Feasibility, FeasibilityInput, Manifest, SceneTask, ScoreModel, TextEncoder};
use parry3d::bounding_volume::Aabb;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use vision::CameraModel;
use world::layout::REORIENT_AREA;
use world::{Catalogue, ObjectClass, ObjectModel, PlacedObject, RgbdFrame, Shelf};

use crate::grounding::{Extreme, Property, Reading, Referent};
use crate::{MIN_MASK_PIXELS, Perceived, Perceiver, PlannerError, Unplaced, mask_above};

/// Which learned planner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Guided diffusion sampling (`guided`) or the sampler without feasibility guidance.
    ReorientDiff { guided: bool },
    /// The candidate grid ranked by ReorientDiff's M1 * M2, one pick and one place grasp per
    /// pose: not ReorientBot's two-stage selection (docs/decisions.md), hence not its name.
    M1M2Grid,
    /// ReorientBot's two-stage selection with its own networks ([`crate::reorientbot`]).
    ReorientBot,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::ReorientDiff { guided: true } => "reorientdiff",
            Kind::ReorientDiff { guided: false } => "reorientdiff-noguide",
            Kind::M1M2Grid => "m1m2-grid",
            Kind::ReorientBot => "reorientbot",
        }
    }

    /// Whether the executor checks each proposed pose with IK (carry and regrasp) before motion
    /// planning it: yes for every learned planner. The check is ~1 ms; planning a pose that fails
    /// it costs up to seconds of RRT-Connect.
    pub fn prefilter(self) -> bool {
        true
    }

    /// Whether the graph's sampler process runs it: not ReorientBot, whose poses come paired
    /// with pick grasps that the graph's pose batch cannot carry.
    pub fn runs_in_graph(self) -> bool {
        self != Kind::ReorientBot
    }

    /// The planner called `name`, if it is a learned one.
    pub fn by_name(name: &str) -> Option<Kind> {
        [
            Kind::ReorientDiff { guided: true },
            Kind::ReorientDiff { guided: false },
            Kind::M1M2Grid,
            Kind::ReorientBot,
        ]
        .into_iter()
        .find(|k| k.name() == name)
    }
}

/// Motion planning tries at most this many of the grid ranking's best candidates.
pub const M1M2_GRID_BUDGET: usize = 20;
/// ReorientBot's motion planning tries every pair its stage 2 keeps: three per pick grasp.
pub const REORIENTBOT_BUDGET: usize = crate::reorientbot::TOP_PER_GRASP * grasp::DEFAULT_GRASPS;

/// What the last proposal saw and produced (for reports and pictures).
#[derive(Debug, Clone)]
pub struct Proposal {
    pub perceived: Perceived,
    pub estimate: pose::PoseEstimate,
    pub picks: Vec<Grasp>,
    pub places: Vec<Grasp>,
    /// Every sample (ReorientDiff) with its scores; None for the grid ranking.
    pub samples: Option<Samples>,
    /// The proposed poses, in order.
    pub poses: Vec<Pose>,
}

/// One task's perception, pose estimate, grasps and feasibility inputs.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub perceived: Perceived,
    pub estimate: pose::PoseEstimate,
    pub picks: Vec<Grasp>,
    pub places: Vec<Grasp>,
    pub in1: FeasibilityInput,
    pub in2: FeasibilityInput,
}

/// The feasibility models and the diffusion sampler: reorientation poses for a perceived
/// target and its grasps (the sampler process; the last stage of a learned planner).
pub struct Ranker {
    pub kind: Kind,
    networks: Networks,
    /// The diffusion sampler's settings (the model card's defaults; ReorientDiff's only).
    pub sampler: SamplerConfig,
}

/// The networks a kind ranks with, and only those: each is an ONNX Runtime session with its
/// weights in memory.
enum Networks {
    /// ReorientDiff: the diffusion model, guided by M1 and M2 and ranked by them.
    Diffusion { diffusion: Box<ScoreModel>, m1: Feasibility, m2: Feasibility },
    /// `m1m2-grid`: M1 and M2 over the grid.
    Grid { m1: Feasibility, m2: Feasibility },
    /// ReorientBot's own pickable and reorientable networks.
    ReorientBot { pickable: Pickable, reorientable: Reorientable },
}

/// Poses to try, best first, with their M1 and M2 scores.
#[derive(Debug, Clone)]
pub struct Ranked {
    pub poses: Vec<Pose>,
    pub m1: Vec<f32>,
    pub m2: Vec<f32>,
    /// Every sample (ReorientDiff); None for the grid ranking.
    pub samples: Option<Samples>,
    /// The pick grasp (index into the request's picks) to try with each pose, where the
    /// planner pairs them (ReorientBot); None: every pick grasp.
    pub picks: Option<Vec<usize>>,
}

/// What the ranker needs of one task.
pub struct RankInput<'a> {
    pub class: ObjectClass,
    /// Phi, [301 x 64].
    pub phi: &'a [f32],
    /// Object-frame grasps.
    pub picks: &'a [Grasp],
    pub places: &'a [Grasp],
    pub in1: &'a FeasibilityInput,
    pub in2: &'a FeasibilityInput,
    /// The boxes of what else lies on the table as the robot believes it (ReorientBot drops a
    /// grid position whose footprint meets one).
    pub clear_of: &'a [Aabb],
}

impl Ranker {
    /// The models of `manifest`, `threads` intra-op threads each; the sampler's defaults come
    /// from the diffusion model's card, guidance on for `reorientdiff` only.
    pub fn open(kind: Kind, manifest: &Manifest, threads: usize) -> Result<Self, PlannerError> {
        let sampler = SamplerConfig {
            guidance: matches!(kind, Kind::ReorientDiff { guided: true }),
            ..ScoreModel::card_defaults(manifest)?
        };
        let feasibility = || -> Result<_, PlannerError> {
            Ok((Feasibility::open(manifest, "m1", threads)?, Feasibility::open(manifest, "m2", threads)?))
        };
        let networks = match kind {
            Kind::ReorientDiff { .. } => {
                let (m1, m2) = feasibility()?;
                Networks::Diffusion { diffusion: Box::new(ScoreModel::open(manifest, threads)?), m1, m2 }
            }
            Kind::M1M2Grid => {
                let (m1, m2) = feasibility()?;
                Networks::Grid { m1, m2 }
            }
            Kind::ReorientBot => Networks::ReorientBot {
                pickable: Pickable::open(manifest, threads)?,
                reorientable: Reorientable::open(manifest, threads)?,
            },
        };
        Ok(Ranker { kind, networks, sampler })
    }

    /// The first and second network's encodings of the heightmap, with the target's class and
    /// pile pose: M1's and M2's, or ReorientBot's pickable and reorientable networks'.
    pub fn features(
        &mut self,
        heightmap: &[f32],
        class: ObjectClass,
        object_pose: &Pose,
    ) -> Result<(FeasibilityInput, FeasibilityInput), String> {
        let err = |e: models::ModelError| e.to_string();
        let object_pose = pose_to_array(object_pose);
        let class_index = class.index();
        let [f1, f2] = match &mut self.networks {
            Networks::ReorientBot { pickable, reorientable } => {
                [pickable.encode(heightmap).map_err(err)?, reorientable.encode(heightmap).map_err(err)?]
            }
            Networks::Diffusion { m1, m2, .. } | Networks::Grid { m1, m2 } => {
                [m1.encode(heightmap).map_err(err)?, m2.encode(heightmap).map_err(err)?]
            }
        };
        let in1 = FeasibilityInput { feature: f1, class_index, object_pose };
        let in2 = FeasibilityInput { feature: f2, class_index, object_pose };
        Ok((in1, in2))
    }

    /// How many ranked poses motion planning tries.
    pub fn budget(&self) -> usize {
        match self.kind {
            Kind::ReorientDiff { .. } => self.sampler.keep,
            Kind::M1M2Grid => M1M2_GRID_BUDGET,
            Kind::ReorientBot => REORIENTBOT_BUDGET,
        }
    }

    /// The reorientation poses to try, best first: sampled (ReorientDiff, noise from `seed`),
    /// the scored grid (`m1m2-grid`) or ReorientBot's two stages (its stage 1 drawing from
    /// `seed`).
    pub fn rank(
        &mut self,
        input: &RankInput<'_>,
        catalogue: &Catalogue,
        seed: u64,
    ) -> Result<Ranked, String> {
        let err = |e: models::ModelError| e.to_string();
        let model = catalogue.model(input.class);
        let (picks, places) = (input.picks, input.places);
        if picks.is_empty() || places.is_empty() {
            return Err("no grasps".into());
        }
        match &mut self.networks {
            Networks::Diffusion { diffusion, m1, m2 } => {
                let n = self.sampler.samples;
                let eta1: Vec<[f32; 6]> = (0..n).map(|i| picks[i % picks.len()].to_array()).collect();
                let eta2: Vec<[f32; 6]> = (0..n).map(|i| places[i % places.len()].to_array()).collect();
                let noise = Noise::draw(&self.sampler, seed);
                let req = Request { phi: input.phi, m1: input.in1, m2: input.in2, eta1: &eta1, eta2: &eta2 };
                let mut sm = SamplerModels { diffusion, m1, m2 };
                let samples = sample(&mut sm, &req, &self.sampler, &noise).map_err(err)?;
                let mut ranked =
                    Ranked { poses: Vec::new(), m1: Vec::new(), m2: Vec::new(), samples: None, picks: None };
                for &i in &samples.order {
                    if let Some(p) = on_table(model, &samples.poses[i]) {
                        ranked.poses.push(p);
                        ranked.m1.push(samples.m1[i]);
                        ranked.m2.push(samples.m2[i]);
                    }
                }
                ranked.samples = Some(samples);
                Ok(ranked)
            }
            Networks::Grid { m1, m2 } => {
                let grid = table_grid(model);
                let q: Vec<[f32; 7]> = grid.iter().map(pose_to_array).collect();
                let eta1: Vec<[f32; 6]> = (0..q.len()).map(|i| picks[i % picks.len()].to_array()).collect();
                let eta2: Vec<[f32; 6]> = (0..q.len()).map(|i| places[i % places.len()].to_array()).collect();
                let s1 = m1.score(input.in1, &eta1, &q).map_err(err)?;
                let s2 = m2.score(input.in2, &eta2, &q).map_err(err)?;
                let best = models::sampler::rank(&s1, &s2, M1M2_GRID_BUDGET);
                Ok(Ranked {
                    poses: best.iter().map(|&i| grid[i]).collect(),
                    m1: best.iter().map(|&i| s1[i]).collect(),
                    m2: best.iter().map(|&i| s2[i]).collect(),
                    samples: None,
                    picks: None,
                })
            }
            Networks::ReorientBot { pickable, reorientable } => {
                reorientbot_rank(pickable, reorientable, model, input, seed)
            }
        }
    }
}

/// ReorientBot's selection ([`crate::reorientbot`]): the footprint-clear grid, its stage 1 on
/// the place grasps, its stage 2 on the pick grasps. `m1` holds each pose's stage-1 mean, `m2`
/// its stage-2 product.
fn reorientbot_rank(
    pickable: &mut Pickable,
    reorientable: &mut Reorientable,
    model: &ObjectModel,
    input: &RankInput<'_>,
    seed: u64,
) -> Result<Ranked, String> {
    use crate::reorientbot::{stage1, stage2};
    let err = |e: models::ModelError| e.to_string();
    let grid = candidates_clear_of(model, input.clear_of);
    if grid.is_empty() {
        return Err("no grid position is clear of what lies on the table".into());
    }
    let q: Vec<[f32; 7]> = grid.iter().map(pose_to_array).collect();
    // Stage 1: each candidate's score averaged over the place grasps.
    let eta2: Vec<[f32; 6]> = input.places.iter().map(Grasp::to_array).collect();
    let mean = pickable.mean_score(input.in1, &eta2, &q).map_err(err)?;
    let kept = stage1(&mean, &mut ChaCha8Rng::seed_from_u64(seed));
    if kept.is_empty() {
        return Err("ReorientBot's stage 1 kept no candidate".into());
    }
    // Stage 2: every pick grasp with every kept candidate, grasp-major.
    let q_kept: Vec<[f32; 7]> = kept.iter().map(|&i| q[i]).collect();
    let eta1: Vec<[f32; 6]> = input.picks.iter().map(Grasp::to_array).collect();
    let heads = reorientable.score(input.in2, &eta1, &q_kept).map_err(err)?;
    let products: Vec<f32> = heads.iter().map(|h| h.product()).collect();
    let pairs = stage2(&products, eta1.len(), kept.len());
    Ok(Ranked {
        poses: pairs.iter().map(|p| grid[kept[p.candidate]]).collect(),
        m1: pairs.iter().map(|p| mean[kept[p.candidate]]).collect(),
        m2: pairs.iter().map(|p| p.score).collect(),
        samples: None,
        picks: Some(pairs.iter().map(|p| p.grasp).collect()),
    })
}

/// Mask logit thresholds the pose estimate tries in turn: the network's decision boundary, then
/// stricter cores, then a looser mask. A predicted mask that spills onto a neighbour leaves no
/// pose hypothesis that explains it; its confident core usually belongs to the target alone. A
/// mask covering a sliver of the target is too little to fit; the looser one may not be.
pub const MASK_THRESHOLDS: [f32; 4] = [0.0, 2.0, 4.0, -2.0];

/// Share of a class's predicted mask its pose estimate must explain (IoU of the rendered model
/// and the mask) for the class to count as present: a named target, or a relative
/// reference's candidate. The network draws a mask for a named object that is not there,
/// often on a look-alike, and a model fitted to another object's pixels explains little of
/// them. Read off the
/// evaluation's relative tasks (the right class had 0.64-0.97 but for one task at 0.33, a mask
/// drawn for an absent class as little as 0.34); on 72 validation tasks any threshold from 0 to
/// 0.5 chooses the same (`cargo run --release -p planner --example relative_threshold`).
pub const MIN_PRESENT_IOU: f32 = 0.35;

/// Why `estimate` is no sign of its object, if it is not: it explains too little of its mask, or
/// the camera sees through where the model would be.
pub fn absence(estimate: &pose::PoseEstimate) -> Option<String> {
    if estimate.mask_iou < MIN_PRESENT_IOU {
        Some(format!(
            "its pose explains {:.2} of the mask drawn for it, below {MIN_PRESENT_IOU}",
            estimate.mask_iou
        ))
    } else if estimate.see_through > MAX_SEE_THROUGH {
        Some(format!(
            "the camera sees through {:.2} of where its fitted model would be, above {MAX_SEE_THROUGH}",
            estimate.see_through
        ))
    } else {
        None
    }
}

/// A named target's fit this good (IoU, and see-through below [`CLEAR_SEE_THROUGH`]) is taken
/// as the object without fitting the other catalogue models to its mask.
pub const CLEAR_IOU: f32 = 0.85;
/// See-through of a clear fit, at most.
pub const CLEAR_SEE_THROUGH: f32 = 0.05;
/// How much more of a named target's mask another catalogue model must explain ([`explained`])
/// to be taken as the object there instead. On the validation scenes every absent target's
/// best rival but one was ahead, and no present target's rival was between -0.04 and 0.11
/// (docs/decisions.md, 2026-12-20).
pub const RIVAL_MARGIN: f32 = 0.02;
/// A fitted model seen through over more than this share of its pixels is not there (present
/// targets on the validation scenes reached 0.27 where their pose explained their mask).
pub const MAX_SEE_THROUGH: f32 = 0.35;

/// How much of its mask an estimate explains, in shape and colour: IoU times colour agreement.
pub fn explained(how: impl Into<pose::Explanation>) -> f32 {
    let how = how.into();
    how.mask_iou * how.colour_agreement
}

/// Whether `estimate` is so good a fit that no other model is worth trying on its mask.
pub fn clear_fit(estimate: &pose::PoseEstimate) -> bool {
    estimate.mask_iou >= CLEAR_IOU && estimate.see_through <= CLEAR_SEE_THROUGH
}

/// Two masks whose intersection covers more than this share of the smaller one are one object.
pub const SAME_OBJECT_OVERLAP: f32 = 0.5;

/// The loosest of [`MASK_THRESHOLDS`]: every mask a pose estimate fits lies within the pixels
/// above it.
const LOOSEST_MASK_THRESHOLD: f32 = {
    let mut loosest = MASK_THRESHOLDS[0];
    let mut i = 1;
    while i < MASK_THRESHOLDS.len() {
        loosest = loosest.min(MASK_THRESHOLDS[i]);
        i += 1;
    }
    loosest
};

/// What a relative reference's candidate class looked like: the mask the network drew for it
/// by name and how well the class's estimated pose explains that mask.
#[derive(Clone, Debug)]
pub struct Claim {
    pub mask: Vec<bool>,
    /// IoU of the rendered estimate and the mask.
    pub iou: f32,
    /// IoU x the share of observed points on the model's surface.
    pub fit: f32,
}

impl Claim {
    /// The claim of what `seen` saw; without a pose estimate it claims nothing (IoU 0).
    pub fn of(seen: &Seen) -> Self {
        let (iou, fit) =
            seen.estimate.as_ref().map_or((0.0, 0.0), |e| (e.mask_iou, e.mask_iou * e.inlier_fraction));
        Claim { mask: seen.perceived.mask.clone(), iou, fit }
    }
}

/// The first of `claims` (in the order asked: heaviest first for "the heaviest") whose IoU is
/// at least `min_iou` and that no other such claim on the same object (masks overlapping by
/// more than [`SAME_OBJECT_OVERLAP`]) fits better.
pub fn first_owner(claims: &[Claim], min_iou: f32) -> Option<usize> {
    let kept = |c: &Claim| c.iou >= min_iou;
    claims.iter().position(|a| {
        kept(a)
            && !claims
                .iter()
                .any(|b| kept(b) && b.fit > a.fit && mask_overlap(&a.mask, &b.mask) > SAME_OBJECT_OVERLAP)
    })
}

/// [`first_owner`] of the claims `claim_of(i)` makes (None: class `i` claims nothing), where a
/// claim is costly (a pose estimate) and `loosest[i]` holds every mask class `i` can claim. The
/// claims are asked for in order, and for one that would win, those of the later classes that
/// may overlap it ([`may_share_object`]); the others cannot change the answer. Returns the
/// owner, as asking for every claim would.
pub fn first_owner_on_demand<E>(
    loosest: &[Vec<bool>],
    min_iou: f32,
    mut claim_of: impl FnMut(usize) -> Result<Option<Claim>, E>,
) -> Result<Option<usize>, E> {
    let n = loosest.len();
    // Outer None: not asked yet.
    let mut claims: Vec<Option<Option<Claim>>> = vec![None; n];
    let mut ask = |j: usize, claims: &mut Vec<Option<Option<Claim>>>| -> Result<(), E> {
        if claims[j].is_none() {
            claims[j] = Some(claim_of(j)?);
        }
        Ok(())
    };
    for i in 0..n {
        ask(i, &mut claims)?;
        let Some(Some(a)) = &claims[i] else { continue };
        if a.iou < min_iou {
            continue;
        }
        let rivals: Vec<usize> =
            (i + 1..n).filter(|&j| claims[j].is_none() && may_share_object(&a.mask, &loosest[j])).collect();
        for j in rivals {
            ask(j, &mut claims)?;
        }
        // Every earlier claim lost to some rival (more claims only take more away), and every
        // claim that can take this one's object is known.
        let (known, made): (Vec<usize>, Vec<Claim>) =
            claims.iter().enumerate().filter_map(|(j, c)| c.clone().flatten().map(|c| (j, c))).unzip();
        if first_owner(&made, min_iou).map(|k| known[k]) == Some(i) {
            return Ok(Some(i));
        }
    }
    Ok(None)
}

/// Whether a claim on `mask` can be taken by a class whose masks all lie within `loosest`.
/// Both masks a claim is compared on hold at least [`MIN_MASK_PIXELS`] pixels, so their
/// overlap is at most `|mask & loosest| / MIN_MASK_PIXELS`.
pub fn may_share_object(mask: &[bool], loosest: &[bool]) -> bool {
    let both = mask.iter().zip(loosest).filter(|&(&a, &b)| a && b).count();
    both as f32 > SAME_OBJECT_OVERLAP * MIN_MASK_PIXELS as f32
}

/// Intersection of two masks over the smaller one's pixels (0 when either is empty).
pub fn mask_overlap(a: &[bool], b: &[bool]) -> f32 {
    let both = a.iter().zip(b).filter(|&(&x, &y)| x && y).count();
    let smaller = a.iter().filter(|&&x| x).count().min(b.iter().filter(|&&y| y).count());
    if smaller == 0 { 0.0 } else { both as f32 / smaller as f32 }
}

/// The target classes in the order a relative reference tries them: the most of the property
/// first (the least for "lightest" and "smallest").
pub fn by_property(extreme: Extreme, catalogue: &Catalogue) -> Vec<ObjectClass> {
    let value = |c: ObjectClass| match extreme.property() {
        Property::Mass => c.mass(),
        Property::Size => catalogue.model(c).volume(),
    };
    let mut classes = ObjectClass::TARGETS.to_vec();
    classes.sort_by(|&a, &b| value(b).total_cmp(&value(a)));
    if extreme.least() {
        classes.reverse();
    }
    classes
}

/// Perception followed by the target's pose estimate (the perception process).
pub struct Sight {
    pub perceiver: Perceiver,
    estimator: pose::Estimator,
}

/// What perception and the pose estimate made of a frame.
#[derive(Debug, Clone)]
pub struct Seen {
    pub perceived: Perceived,
    /// The target's pile pose; None when there is no target or the estimate failed (then
    /// `reason` says why).
    pub estimate: Option<pose::PoseEstimate>,
    /// Why there is nothing to plan for: perception's reason or the estimate's failure.
    pub reason: Option<String>,
    /// A pose estimated for a named target but judged no sign of it ([`Sight::see`]'s
    /// presence check), kept for reports.
    pub refuted: Option<pose::PoseEstimate>,
}

impl Sight {
    pub fn open(manifest: &Manifest, threads: usize) -> Result<Self, PlannerError> {
        let mut perceiver =
            Perceiver::new(TextEncoder::open(manifest, threads)?, SceneTask::open(manifest, threads)?)?
                .with_warm_up(manifest, threads)
                .with_twin(SceneTask::open(manifest, threads)?);
        perceiver.finish_warm_up();
        Ok(Sight { perceiver, estimator: pose::Estimator::new() })
    }

    pub fn see(
        &mut self,
        rgb: &[u8],
        depth: &[f32],
        camera: &CameraModel,
        prompt: &str,
        shelf: &Shelf,
        catalogue: &Catalogue,
    ) -> Result<Seen, PlannerError> {
        self.perceiver.laps.clear();
        let reading = self.perceiver.read(prompt)?;
        if let Some(Referent::Extreme(extreme)) = reading.referent {
            return self.see_relative(rgb, depth, camera, prompt, &reading, extreme, shelf, catalogue);
        }
        let perceived =
            self.perceiver.perceive_read(rgb, depth, camera, prompt, &reading, shelf, catalogue)?;
        let mut seen = self.estimate(perceived, rgb, depth, camera, catalogue)?;
        // The network found the class by name; its pose must explain the mask, and the object
        // look like the model, for it to be there.
        if let (Some(e), Some(class)) = (seen.estimate, seen.perceived.target) {
            let why = match absence(&e) {
                Some(why) => Some(why),
                None if clear_fit(&e) => None,
                None => {
                    let masks = (&seen.perceived.mask[..], &seen.perceived.mask_logits[..]);
                    let (estimator, laps) = (&self.estimator, &mut self.perceiver.laps);
                    laps.time("presence check: the other models", || {
                        better_model(estimator, class, &e, masks, rgb, depth, camera, catalogue)
                    })
                }
            };
            if let Some(why) = why {
                seen.reason = Some(format!("no target: {} is not in view ({why})", class.ycb_id()));
                (seen.estimate, seen.refuted) = (None, Some(e));
            }
        }
        Ok(seen)
    }

    /// A relative reference ("the heaviest object", "whichever is biggest"): the network is
    /// asked for each target class by name and the pose estimate checks each mask it draws; of
    /// the classes confirmed, the one with the most (least) of the property is the target. The
    /// network resolves names far better than comparisons, but it also draws a mask for a named
    /// object that is not there, often on a look-alike ("bleach cleanser" on the mustard
    /// bottle), so a class counts only when its pose explains at least [`MIN_PRESENT_IOU`] of
    /// its mask, and when two classes claim one object the one whose model fits it better keeps
    /// it ([`first_owner`]). Mass is the catalogue's; size is the volume of the class's model.
    ///
    /// A pose estimate costs as much as a few network calls, so estimates are made only where
    /// they can change the answer: in the order asked, and for a claim that would win, those
    /// of the other classes whose loosest mask can overlap it ([`may_share_object`]). The
    /// choice is the one estimating every class would make.
    #[allow(clippy::too_many_arguments)]
    fn see_relative(
        &mut self,
        rgb: &[u8],
        depth: &[f32],
        camera: &CameraModel,
        prompt: &str,
        reading: &Reading,
        extreme: Extreme,
        shelf: &Shelf,
        catalogue: &Catalogue,
    ) -> Result<Seen, PlannerError> {
        let classes = by_property(extreme, catalogue);
        let unplaced = self.perceiver.perceive_as_each(rgb, depth, camera, prompt, reading, &classes)?;
        let loosest: Vec<Vec<bool>> =
            unplaced.iter().map(|p| mask_above(p.mask_logits(), LOOSEST_MASK_THRESHOLD).0).collect();
        // Placed, then estimated where the network found the class by name, as each class is
        // asked about.
        let mut unplaced: Vec<Option<Unplaced>> = unplaced.into_iter().map(Some).collect();
        // `None` for the classes estimated: their perception is in `seen`.
        let mut perceived: Vec<Option<Perceived>> = vec![None; classes.len()];
        let mut seen: Vec<Option<Seen>> = vec![None; classes.len()];
        let owner = first_owner_on_demand(&loosest, MIN_PRESENT_IOU, |i| {
            let Some(u) = unplaced[i].take() else { return Ok(None) };
            let p = self.perceiver.laps.time("placement", || u.placed(shelf, catalogue));
            if p.target != Some(classes[i]) {
                perceived[i] = Some(p);
                return Ok(None);
            }
            let s = self.estimate(p, rgb, depth, camera, catalogue)?;
            let claim = s.estimate.as_ref().is_some_and(|e| absence(e).is_none()).then(|| Claim::of(&s));
            seen[i] = Some(s);
            Ok::<_, PlannerError>(claim)
        })?;
        if let Some(s) = owner.and_then(|i| seen[i].take()) {
            return Ok(s);
        }
        // No owner: every class was asked ([`first_owner_on_demand`]), so placed, and estimated
        // where found.
        let mut rejected = Vec::new();
        let (mut last_estimated, mut last) = (None, None);
        for ((class, perceived), seen) in classes.into_iter().zip(perceived).zip(seen) {
            match seen {
                None => {
                    rejected.push(format!("{}: not found", class.ycb_id()));
                    last = perceived.or(last);
                }
                Some(seen) => match &seen.estimate {
                    Some(e) => {
                        if let Some(why) = absence(e) {
                            rejected.push(format!("{}: {why}", class.ycb_id()));
                        }
                        last_estimated = Some(seen.perceived);
                    }
                    None => {
                        rejected.push(format!("{}: no pose", class.ycb_id()));
                        last = Some(seen.perceived);
                    }
                },
            }
        }
        let reason = format!("no target: {:?} matched none of {}", reading.object_words, rejected.join(", "));
        match last_estimated.or(last) {
            Some(perceived) => Ok(Seen { perceived, estimate: None, reason: Some(reason), refuted: None }),
            // TARGETS is not empty, so some class was tried and left its perception here.
            None => Err(PlannerError::Input(reason)),
        }
    }

    /// Where the last [`Sight::see`] spent its time, part by part.
    pub fn laps(&self) -> &[(&'static str, f64)] {
        self.perceiver.laps.parts()
    }

    /// The target's pose estimate for an accepted `perceived`.
    fn estimate(
        &mut self,
        perceived: Perceived,
        rgb: &[u8],
        depth: &[f32],
        camera: &CameraModel,
        catalogue: &Catalogue,
    ) -> Result<Seen, PlannerError> {
        let Some(class) = perceived.target else {
            let reason = Some(format!("no target: {}", perceived.reason.clone().unwrap_or_default()));
            return Ok(Seen { perceived, estimate: None, reason, refuted: None });
        };
        let mut perceived = perceived;
        let (estimator, laps) = (&self.estimator, &mut self.perceiver.laps);
        let estimated = laps.time("pose estimate", || {
            estimate_target(estimator, catalogue.model(class), rgb, depth, camera, &mut perceived)
        });
        let (estimate, reason) = match estimated {
            Ok(e) => (Some(e), None),
            Err(reason) => (None, Some(reason)),
        };
        Ok(Seen { perceived, estimate, reason, refuted: None })
    }
}

/// Another catalogue object whose model, fitted to `mask`, explains it better than
/// `class`'s estimate `fit` does (by [`RIVAL_MARGIN`], with no more see-through), as why
/// `class` is not there: the named object's look-alike is there instead. `masks` are the mask
/// fitted and the network's logits it was drawn from: the rival must also explain the loosest
/// mask ([`LOOSEST_MASK_THRESHOLD`]) at least as well as `fit` does. A mask drawn on a part of
/// the object (its core, on a noisy frame) is fitted better by a smaller model of its colours;
/// the loosest mask reaches the rest of the object, which only the object's own model fits.
#[allow(clippy::too_many_arguments)]
pub fn better_model(
    estimator: &pose::Estimator,
    class: ObjectClass,
    fit: &pose::PoseEstimate,
    (mask, logits): (&[bool], &[f32]),
    rgb: &[u8],
    depth: &[f32],
    camera: &CameraModel,
    catalogue: &Catalogue,
) -> Option<String> {
    // Only a model that could explain the mask better is fitted ([`pose::explained_bound`]);
    // the rivals left are fitted on both cores, and compared in order.
    let better = explained(fit) + RIVAL_MARGIN;
    let rivals: Vec<ObjectClass> = ObjectClass::ALL
        .into_iter()
        .filter(|&c| c != class)
        .filter(|&c| pose::explained_bound(catalogue.model(c), camera, rgb, depth, mask) >= better)
        .collect();
    let fitted: Vec<(ObjectClass, Option<pose::PoseEstimate>)> = rivals
        .into_par_iter()
        .map(|c| (c, estimator.estimate(catalogue.model(c), rgb, depth, mask, camera).ok()))
        .collect();
    let (other, e) = fitted
        .into_iter()
        .filter_map(|(c, e)| Some((c, e?)))
        .filter(|(_, e)| e.see_through <= fit.see_through)
        .max_by(|a, b| explained(&a.1).total_cmp(&explained(&b.1)))?;
    if explained(&e) < better {
        return None;
    }
    let (loosest, _) = mask_above(logits, LOOSEST_MASK_THRESHOLD);
    let posed = [(catalogue.model(other), e.pose), (catalogue.model(class), fit.pose)];
    // A loosest mask the estimator cannot read leaves the rival's claim as it was.
    let on_loosest = estimator.explanations(&posed, rgb, depth, &loosest, camera).ok();
    let kept = on_loosest.is_some_and(|x| explained(x[0]) < explained(x[1]));
    (!kept).then(|| {
        format!(
            "{}'s model explains the mask drawn for it better: IoU x colour agreement {:.2} against {:.2}",
            other.ycb_id(),
            explained(&e),
            explained(fit)
        )
    })
}

/// The target's pile pose from `perceived`'s mask logits, thresholded at each of
/// [`MASK_THRESHOLDS`] in turn while no pose hypothesis explains the mask, or the best one
/// explains less than [`MIN_PRESENT_IOU`] of it (a mask spilling onto neighbours: its core
/// may be the target alone); of those, the estimate that explains its mask best. `perceived`'s
/// mask, pixel count and threshold become those of the mask fitted, so grasps are sampled on
/// the pixels the pose explains. The error names the thresholds tried.
pub fn estimate_target(
    estimator: &pose::Estimator,
    model: &ObjectModel,
    rgb: &[u8],
    depth: &[f32],
    camera: &CameraModel,
    perceived: &mut Perceived,
) -> Result<pose::PoseEstimate, String> {
    let template = estimator.template(model);
    let mut tried = Vec::new();
    let mut failure = None;
    let mut best: Option<(pose::PoseEstimate, Vec<bool>, usize, f32)> = None;
    for &threshold in &MASK_THRESHOLDS {
        let (mask, pixels) = mask_above(&perceived.mask_logits, threshold);
        // Too small a mask is not worth a fit.
        if pixels < MIN_MASK_PIXELS {
            continue;
        }
        tried.push(threshold.to_string());
        match estimator.estimate_with(&template, rgb, depth, &mask, camera) {
            Ok(e) => {
                let explained = e.mask_iou >= MIN_PRESENT_IOU;
                if best.as_ref().is_none_or(|(b, ..)| e.mask_iou > b.mask_iou) {
                    best = Some((e, mask, pixels, threshold));
                }
                if explained {
                    break;
                }
            }
            Err(e) => {
                // Only a mask that no pose explains is worth a stricter core.
                let stricter = matches!(e, pose::PoseError::NoHypothesisConverged { .. });
                (perceived.mask, perceived.mask_pixels, perceived.mask_threshold) = (mask, pixels, threshold);
                failure = Some(e);
                if !stricter {
                    break;
                }
            }
        }
    }
    if let Some((e, mask, pixels, threshold)) = best {
        (perceived.mask, perceived.mask_pixels, perceived.mask_threshold) = (mask, pixels, threshold);
        return Ok(e);
    }
    Err(match failure {
        Some(e) => format!("pose estimate (mask logit thresholds {}): {e}", tried.join(", ")),
        None => format!("pose estimate: fewer than {MIN_MASK_PIXELS} mask pixels"),
    })
}

/// Pick grasps on the object model at the estimated pile pose where the camera saw it
/// ([`pick_grasps_on_model`]), moved into its object frame, and place grasps on the object model
/// at the placement (the grasp process). Where the model yields none (it agrees with the depth
/// nowhere, or only at edges: an error), the picks come from the masked depth within the model's
/// silhouette ([`within_silhouette`]).
///
/// The model's own surface rather than the depth: on six validation ranges of 360 episodes each
/// it gained 234 episodes against 183 lost, with fewer `no_ik` in every one
/// (docs/evaluation.md, "Pick grasps from the fitted model").
pub fn grasps_for(
    depth: &[f32],
    camera: &CameraModel,
    mask: &[bool],
    model: &ObjectModel,
    object_pose: &Pose,
    placement: &Pose,
    rng: &mut ChaCha8Rng,
) -> Result<(Vec<Grasp>, Vec<Grasp>), String> {
    let to_object = object_pose.inverse();
    let picks =
        pick_grasps_on_model(depth, camera, model, object_pose, &GraspParams::exact(), rng).or_else(|_| {
            let on_model = within_silhouette(mask, model, object_pose, camera);
            pick_grasps(depth, camera, &on_model, &GraspParams::default(), rng)
        });
    let picks: Vec<Grasp> =
        picks.map_err(|e| format!("pick grasps: {e}"))?.iter().map(|g| g.transformed(&to_object)).collect();
    let places = place_grasps(model, placement, &GraspParams::default(), rng)
        .map_err(|e| format!("place grasps: {e}"))?;
    Ok((picks, places))
}

/// Pixels of a mask within this many pixels of the fitted model's silhouette are its own.
const SILHOUETTE_SLACK_PX: usize = 2;

/// The pixels of `mask` the model at `pose` covers in `camera`'s image, within
/// [`SILHOUETTE_SLACK_PX`]. A fitted pose explains at least [`MIN_PRESENT_IOU`] of its mask, so
/// a mask may spill onto a neighbour beside the target; a pick grasp sampled there takes hold
/// of the neighbour.
fn within_silhouette(mask: &[bool], model: &ObjectModel, pose: &Pose, camera: &CameraModel) -> Vec<bool> {
    let mut renderer = world::SceneRenderer::new();
    renderer.add_object(model, *pose, 1, None);
    let rendered = renderer.render(camera);
    let (width, height) = (camera.intrinsics.width as usize, camera.intrinsics.height as usize);
    let covered = |u: usize, v: usize| rendered.segmentation[v * width + u] == 1;
    let r = SILHOUETTE_SLACK_PX;
    (0..mask.len())
        .map(|i| {
            let (u, v) = (i % width, i / width);
            mask[i]
                && (v.saturating_sub(r)..(v + r + 1).min(height))
                    .any(|y| (u.saturating_sub(r)..(u + r + 1).min(width)).any(|x| covered(x, y)))
        })
        .collect()
}

/// A learned planner with its models: [`Sight`], [`grasps_for`], [`Ranker`] in one process.
pub struct LearnedPlanner {
    pub sight: Sight,
    pub ranker: Ranker,
    stages: Option<StageTimes>,
    note: Option<String>,
    pub last: Option<Proposal>,
    /// What [`Observer::observe`] prepared, with its times, for the `propose` that follows.
    observed: Option<(Prepared, StageTimes)>,
    /// The pick grasp of each pose of the last proposal, where the planner pairs them.
    paired: Option<Vec<Grasp>>,
}

/// A sampled pose made physical: its rotation, resting on the table at its xy moved into the
/// reorientation area. The training candidates all lie in that area; a sample outside it may
/// hang over the table's edge, and a released object there falls off.
fn on_table(model: &ObjectModel, q: &[f32; 7]) -> Option<Pose> {
    let rotation = quat_from_xyzw([q[3], q[4], q[5], q[6]])?;
    let [[x0, x1], [y0, y1]] = REORIENT_AREA;
    Some(resting_pose(model, [q[0].clamp(x0, x1), q[1].clamp(y0, y1)], rotation))
}

impl LearnedPlanner {
    /// Opens the models of `dir` (its `manifest.toml`) with `threads` intra-op threads each.
    pub fn open(kind: Kind, dir: &Path, threads: usize) -> Result<Self, PlannerError> {
        let manifest = Manifest::load(dir)?;
        Ok(LearnedPlanner {
            sight: Sight::open(&manifest, threads)?,
            ranker: Ranker::open(kind, &manifest, threads)?,
            stages: None,
            note: None,
            last: None,
            observed: None,
            paired: None,
        })
    }

    pub fn kind(&self) -> Kind {
        self.ranker.kind
    }

    /// Perception alone on a frame (the `perceive` command).
    pub fn perceiver(&mut self) -> &mut Perceiver {
        &mut self.sight.perceiver
    }

    fn try_propose(&mut self, ctx: &PlanContext<'_>, rng: &mut ChaCha8Rng) -> Result<Vec<Pose>, String> {
        let mut stages = StageTimes::default();
        // In the belief regime the observation already prepared the task; the oracle regime
        // perceives here, the episode planning on the truth.
        let prepared = match (self.observed.take(), ctx.oracle_target) {
            (Some((prep, times)), None) => {
                stages = times;
                Ok(prep)
            }
            (_, oracle_target) => self.prepare(
                ctx.catalogue,
                ctx.frame,
                ctx.prompt,
                &ctx.belief.shelf,
                oracle_target,
                rng,
                &mut stages,
            ),
        };
        let result = prepared.and_then(|mut prep| {
            let t = Instant::now();
            // ReorientBot plans on the robot's belief: its grasps (the truth's in the oracle
            // regime, as every library planner's) and what else it believes lies on the table.
            let clear_of: Vec<Aabb> = ctx.belief.obstacles.iter().map(|o| o.aabb).collect();
            if self.kind() == Kind::ReorientBot {
                (prep.picks, prep.places) = (ctx.belief.picks.clone(), ctx.belief.places.clone());
            }
            let ranked = self.rank(&prep, ctx.catalogue, &clear_of, rng);
            stages.sampling_ms = t.elapsed().as_secs_f64() * 1e3;
            let ranked = ranked?;
            self.paired = ranked.picks.as_ref().map(|ix| ix.iter().map(|&i| prep.picks[i]).collect());
            self.last = Some(Proposal {
                perceived: prep.perceived,
                estimate: prep.estimate,
                picks: prep.picks,
                places: prep.places,
                samples: ranked.samples,
                poses: ranked.poses.clone(),
            });
            Ok(ranked.poses)
        });
        self.stages = Some(stages);
        result
    }

    /// Perception, the pose estimate, grasps and the feasibility features of one task. With
    /// `expected` (the oracle regime's true target) a perception of another class is an error.
    #[allow(clippy::too_many_arguments)]
    pub fn prepare(
        &mut self,
        catalogue: &Catalogue,
        frame: &RgbdFrame,
        prompt: &str,
        shelf_objects: &[PlacedObject],
        expected: Option<ObjectClass>,
        rng: &mut ChaCha8Rng,
        stages: &mut StageTimes,
    ) -> Result<Prepared, String> {
        let t0 = Instant::now();
        self.last = None;
        let shelf = Shelf::with_objects(catalogue, shelf_objects);
        let seen = self
            .sight
            .see(&frame.rgb, &frame.depth, &frame.camera, prompt, &shelf, catalogue)
            .map_err(|e| format!("perception: {e}"))?;
        if let Some(reason) = seen.reason {
            return Err(reason);
        }
        let p = seen.perceived;
        let (Some(class), Some(estimate)) = (p.target, seen.estimate) else {
            return Err("no target".into());
        };
        if let Some(expected) = expected.filter(|&e| e != class) {
            return Err(format!(
                "perception chose {} but the task's target is {}",
                class.ycb_id(),
                expected.ycb_id()
            ));
        }
        let placement = p.placement.ok_or("no placement on the shelf map")?;
        stages.perception_ms = t0.elapsed().as_secs_f64() * 1e3;

        let t1 = Instant::now();
        let model = catalogue.model(class);
        let (picks, places) =
            grasps_for(&frame.depth, &frame.camera, &p.mask, model, &estimate.pose, &placement, rng)?;
        stages.grasps_ms = t1.elapsed().as_secs_f64() * 1e3;
        if picks.is_empty() || places.is_empty() {
            return Err("no grasps".into());
        }
        let (in1, in2) = self.ranker.features(&p.heightmap, class, &estimate.pose)?;
        Ok(Prepared { perceived: p, estimate, picks, places, in1, in2 })
    }

    /// The reorientation poses to try for a prepared task, best first; `clear_of` holds the
    /// boxes of what else lies on the table (ReorientBot's footprint filter).
    pub fn rank(
        &mut self,
        prep: &Prepared,
        catalogue: &Catalogue,
        clear_of: &[Aabb],
        rng: &mut ChaCha8Rng,
    ) -> Result<Ranked, String> {
        let class = prep.perceived.target.ok_or("no target")?;
        let input = RankInput {
            class,
            phi: &prep.perceived.phi,
            picks: &prep.picks,
            places: &prep.places,
            in1: &prep.in1,
            in2: &prep.in2,
            clear_of,
        };
        self.ranker.rank(&input, catalogue, rng.next_u64())
    }
}

impl Planner for LearnedPlanner {
    fn name(&self) -> &'static str {
        self.ranker.kind.name()
    }

    fn propose(&mut self, ctx: &PlanContext<'_>, rng: &mut ChaCha8Rng) -> Vec<Pose> {
        self.note = None;
        self.stages = None;
        self.paired = None;
        match self.try_propose(ctx, rng) {
            Ok(p) => p,
            Err(reason) => {
                self.note = Some(reason);
                Vec::new()
            }
        }
    }

    fn budget(&self) -> usize {
        self.ranker.budget()
    }

    fn paired_picks(&self) -> Option<Vec<Grasp>> {
        self.paired.clone()
    }

    fn prefilter(&self) -> bool {
        self.kind().prefilter()
    }

    fn stages(&self) -> Option<StageTimes> {
        self.stages
    }

    fn note(&self) -> Option<String> {
        self.note.clone()
    }

    fn observer(&mut self) -> Option<&mut dyn Observer> {
        Some(self)
    }
}

/// The belief of a perceived task: its class, estimated pose, grasps and placement, and the
/// rest of the table as seen in `frame`.
#[allow(clippy::too_many_arguments)]
pub fn belief_of(
    catalogue: &Catalogue,
    frame: &RgbdFrame,
    prompt: &str,
    shelf: &[PlacedObject],
    perceived: &Perceived,
    pose: &Pose,
    picks: Vec<Grasp>,
    places: Vec<Grasp>,
) -> Result<Belief, String> {
    let class = perceived.target.ok_or("no target")?;
    let placement = perceived.placement.ok_or("no placement on the shelf map")?;
    let model = catalogue.model(class);
    Ok(Belief {
        prompt: prompt.to_string(),
        class,
        object: *pose,
        picks,
        places,
        placement,
        obstacles: obstacles_around(catalogue, frame, shelf, model, pose, &perceived.mask),
        shelf: shelf.to_vec(),
    })
}

impl Observer for LearnedPlanner {
    fn observe(
        &mut self,
        catalogue: &Catalogue,
        frame: &RgbdFrame,
        prompt: &str,
        shelf: &[PlacedObject],
        rng: &mut ChaCha8Rng,
    ) -> Result<Belief, String> {
        let mut stages = StageTimes::default();
        self.observed = None;
        let prep = self.prepare(catalogue, frame, prompt, shelf, None, rng, &mut stages)?;
        let t = Instant::now();
        let belief = belief_of(
            catalogue,
            frame,
            prompt,
            shelf,
            &prep.perceived,
            &prep.estimate.pose,
            prep.picks.clone(),
            prep.places.clone(),
        )?;
        stages.grasps_ms += t.elapsed().as_secs_f64() * 1e3;
        self.observed = Some((prep, stages));
        Ok(belief)
    }
}

/// Perception for a planner that has none of its own (`random`, `search`) in the belief
/// regime: the same [`Sight`] and grasps as the learned planners'.
pub struct Eyes {
    pub sight: Sight,
}

impl Eyes {
    pub fn open(manifest: &Manifest, threads: usize) -> Result<Self, PlannerError> {
        Ok(Eyes { sight: Sight::open(manifest, threads)? })
    }
}

impl Observer for Eyes {
    fn observe(
        &mut self,
        catalogue: &Catalogue,
        frame: &RgbdFrame,
        prompt: &str,
        shelf: &[PlacedObject],
        rng: &mut ChaCha8Rng,
    ) -> Result<Belief, String> {
        let map = Shelf::with_objects(catalogue, shelf);
        let seen = self
            .sight
            .see(&frame.rgb, &frame.depth, &frame.camera, prompt, &map, catalogue)
            .map_err(|e| format!("perception: {e}"))?;
        if let Some(reason) = seen.reason {
            return Err(reason);
        }
        let p = seen.perceived;
        let (Some(class), Some(estimate), Some(placement)) = (p.target, seen.estimate, p.placement) else {
            return Err("no target".into());
        };
        let (picks, places) = grasps_for(
            &frame.depth,
            &frame.camera,
            &p.mask,
            catalogue.model(class),
            &estimate.pose,
            &placement,
            rng,
        )?;
        belief_of(catalogue, frame, prompt, shelf, &p, &estimate.pose, picks, places)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_claim_wins_unless_a_better_fit_claims_its_object() {
        let (left, right): (&[bool], &[bool]) = (&[true, true, false, false], &[false, false, true, true]);
        let claim = |mask: &[bool], iou, fit| Claim { mask: mask.to_vec(), iou, fit };
        // A look-alike asked first, on the object a later class fits better: the later one.
        assert_eq!(
            first_owner(&[claim(left, 0.8, 0.6), claim(right, 0.9, 0.9), claim(left, 0.9, 0.8)], 0.35),
            Some(1)
        );
        // Below the IoU threshold a claim neither wins nor takes an object from another.
        assert_eq!(first_owner(&[claim(left, 0.3, 0.3), claim(left, 0.6, 0.2)], 0.35), Some(1));
        assert_eq!(first_owner(&[claim(left, 0.3, 0.3)], 0.35), None);
        // Different objects: the order asked decides.
        assert_eq!(first_owner(&[claim(left, 0.5, 0.4), claim(right, 0.9, 0.9)], 0.35), Some(0));
    }

    #[test]
    fn claims_asked_on_demand_choose_the_owner_asking_all_would() {
        use rand::{RngExt, SeedableRng};
        const PIXELS: usize = 600;
        let interval = |from: usize, len: usize| -> Vec<bool> {
            (0..PIXELS).map(|p| p >= from && p < from + len).collect()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut skipped = 0;
        for _ in 0..2000 {
            let n = rng.random_range(1..=6);
            let mut loosest = Vec::new();
            let mut claims = Vec::new();
            for _ in 0..n {
                let (from, len) = (rng.random_range(0..PIXELS - 200), rng.random_range(MIN_MASK_PIXELS..200));
                loosest.push(interval(from, len));
                // The claimed mask lies within the loosest one and has at least MIN_MASK_PIXELS.
                let inner = rng.random_range(MIN_MASK_PIXELS..=len);
                let start = from + rng.random_range(0..=len - inner);
                let claim = Claim { mask: interval(start, inner), iou: rng.random(), fit: rng.random() };
                claims.push(rng.random_bool(0.8).then_some(claim));
            }
            let all: Vec<usize> = (0..n).filter(|&i| claims[i].is_some()).collect();
            let made: Vec<Claim> = all.iter().filter_map(|&i| claims[i].clone()).collect();
            let expected = first_owner(&made, MIN_PRESENT_IOU).map(|k| all[k]);
            let mut calls = 0;
            let owner = first_owner_on_demand(&loosest, MIN_PRESENT_IOU, |i| {
                calls += 1;
                Ok::<_, ()>(claims[i].clone())
            })
            .unwrap();
            assert_eq!(owner, expected);
            assert!(calls <= n);
            skipped += n - calls;
        }
        // Disjoint masks are common here, so the owner is often known early.
        assert!(skipped > 1000, "{skipped}");
    }
}
