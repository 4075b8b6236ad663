//! One episode: observe, plan, execute in physics, measure.
//!
//! 1. Observation: the camera frame becomes the robot's [`Belief`]: in the belief regime from
//!    perception (the target, its estimated pose, pick grasps on the predicted mask, the
//!    placement, obstacles from the observed depth); in the oracle regime from the truth.
//! 2. A direct pick-and-place is tried first: a pick grasp that, carried unchanged to the
//!    placement, is approachable through the shelf's front and has motion plans for both.
//! 3. Otherwise the planner's candidate reorientation poses are tried in order (first checked
//!    with IK alone, for the carry and the regrasp, where the planner asks for it): a pick grasp
//!    whose release at the candidate has IK and motion plans; executed; the object settles (the
//!    regrasp looks at it once the scene is at rest, [`REST_WAIT_STEPS`] at most after the
//!    release's settle and the retreat); a place grasp that serves both the settled pose and
//!    the placement is planned (from a wider draw of place grasps when the first gives no plan)
//!    and executed. The robot sees where the object settled by looking again (the oracle reads
//!    it). When none serves the settled pose, the object is picked up again from there
//!    for the next candidates (new pick grasps from a camera over it), up to
//!    [`MAX_REORIENTATIONS`] in all.
//!
//! The robot ([`Robot`]) holds no scene; the world ([`WorldPort`]: `simworld::SimWorld` in one
//! process, the world process over the bus) executes its plans, renders the frames it asks for
//! and judges the outcome on the true poses.
//! 4. Outcome (docs/reference.md, section 9): reorient success (placement still possible from the
//!    settled pose), place success (released inside the target compartment), overall success
//!    (AUC > 0.9 and label within 20 deg of the commanded facing), judged once the scene is at
//!    rest as well.
//!
//! Planning time runs from the observation to the first executable plan (the direct plan, or
//! the first reorientation whose pick and carry are planned), as ReorientBot measures it.
//! The episode's randomness comes from the scene seed's `Episode` stream, indexed by task index
//! and episode seed, so an episode is reproducible from `(scene seed, task index, episode seed)`.

use std::time::Instant;

use grasp::{Grasp, GraspParams, mask_of_segment, pick_grasps, place_grasps};
use math::{Pose, Rotation, Vector};
use rand_chacha::ChaCha8Rng;
use robot::{CollisionWorld, Joints, panda};
use serde_json::{Value, json};
use world::layout::{camera_over, over_table};
use world::render::segment_of_pile_object;
use world::shelf::HOLD_YAWS;
use world::{Catalogue, ObjectClass, ObjectModel, PlacedObject, RgbdFrame, WorldError, pose_json};

use crate::belief::{Belief, Obstacle, Regime, Reobserved, Reobserver, obstacles_around, others, reobserve};
use crate::execute::{ExecError, predicted_rest};
use crate::failure::Failure;
use crate::motion::{Check, IkStart, Motion, Plan, PlanningTimes};
use crate::planner::{PlanContext, Planner, StageTimes};
use crate::port::WorldPort;
use crate::scene_world::attached;

/// Place grasps a regrasp draws when the first set gave it no plan.
const REGRASP_PLACE_GRASPS: usize = 128;
/// Reorientations an episode executes at most. When no regrasp serves the object where it
/// settled (and nothing moved since), the robot picks it up again from there and puts it down
/// at the next candidate, as an operator would rather than give up; the oracle resets instead.
pub const MAX_REORIENTATIONS: usize = 3;
/// How far the settle foresight tilts a release to see whether it still comes to rest within
/// reach, rad.
const RELEASE_TILT: f32 = 4.0 * std::f32::consts::PI / 180.0;
/// Smallest +y component of a shelf-placement approach (through the open front).
const FRONT_APPROACH: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// What happened in an episode.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Planner name.
    pub planner: &'static str,
    /// Scene seed.
    pub seed: u64,
    /// Task index.
    pub task_index: usize,
    /// Episode seed.
    pub episode_seed: u64,
    /// Whether no direct pick-and-place existed.
    pub needs_reorientation: bool,
    /// Placement was still possible from the settled pose (true for direct episodes).
    pub reorient_success: bool,
    /// The object was released inside the target compartment.
    pub place_success: bool,
    /// The final pose matches the target (AUC and facing).
    pub success: bool,
    /// Why it failed.
    pub failure: Option<Failure>,
    /// Observation to first executable plan, ms (None when no plan was found).
    pub planning_ms: Option<f64>,
    /// Time in IK, RRT and their counts.
    pub times: PlanningTimes,
    /// CPU time stepping physics, ms.
    pub sim_ms: f64,
    /// Whole episode from the observation (the camera frame), ms.
    pub total_ms: f64,
    /// Candidates considered.
    pub candidates_tried: usize,
    /// Reorientations executed: a second one starts where the first left the object when no
    /// regrasp served it there ([`MAX_REORIENTATIONS`]).
    pub reorientations: usize,
    /// From each settle that left no regrasp to the next executable plan, summed, ms (None
    /// when there was no second reorientation).
    pub replanning_ms: Option<f64>,
    /// Nearest-neighbour AUC of the final pose against the target.
    pub auc: Option<f32>,
    /// Label facing error, degrees.
    pub facing_error_deg: Option<f32>,
    /// The reorientation pose executed.
    pub reorientation_pose: Option<Pose>,
    /// Where the object settled after the release.
    pub settled_pose: Option<Pose>,
    /// The object's final pose.
    pub final_pose: Option<Pose>,
    /// Target placement.
    pub placement: Pose,
    /// A learned planner's time split (perception, grasps, sampling).
    pub stages: Option<StageTimes>,
    /// The planner's note (e.g. why it proposed nothing).
    pub planner_note: Option<String>,
}

impl Outcome {
    /// `{"planner", "seed", "task_index", "needs_reorientation", "reorient_success",
    /// "place_success", "success", "failure", "planning_ms", "adds_auc", "facing_error_deg", ...}`.
    pub fn to_json(&self) -> Value {
        json!({
            "planner": self.planner,
            "seed": self.seed,
            "task_index": self.task_index,
            "episode_seed": self.episode_seed,
            "needs_reorientation": self.needs_reorientation,
            "reorient_success": self.reorient_success,
            "place_success": self.place_success,
            "success": self.success,
            "failure": self.failure.map(|f| f.name()),
            "planning_ms": self.planning_ms,
            "ik_ms": self.times.ik_ms,
            "rrt_ms": self.times.rrt_ms,
            "ik_calls": self.times.ik_calls,
            "rrt_calls": self.times.rrt_calls,
            "foresight_ms": self.times.foresight_ms,
            "foresight_drops": self.times.foresight_drops,
            "sim_ms": self.sim_ms,
            "total_ms": self.total_ms,
            "candidates_tried": self.candidates_tried,
            "reorientations": self.reorientations,
            "replanning_ms": self.replanning_ms,
            "adds_auc": self.auc,
            "facing_error_deg": self.facing_error_deg,
            "reorientation_pose": self.reorientation_pose.as_ref().map(pose_json),
            "settled_pose": self.settled_pose.as_ref().map(pose_json),
            "final_pose": self.final_pose.as_ref().map(pose_json),
            "placement": pose_json(&self.placement),
            "perception_ms": self.stages.map(|s| s.perception_ms),
            "grasps_ms": self.stages.map(|s| s.grasps_ms),
            "sampling_ms": self.stages.map(|s| s.sampling_ms),
            "motion_planning_ms": self.times.ik_ms + self.times.rrt_ms,
            "planner_note": self.planner_note,
        })
    }
}

/// Errors that are not outcomes: bad input or a broken world.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EpisodeError {
    /// Scene or simulation problem (e.g. a task index out of range).
    #[error(transparent)]
    World(#[from] WorldError),
    /// The belief regime was asked for without perception to form the belief.
    #[error(
        "planner {0:?} has no perception of its own and none was given: the belief regime needs the models (or use the oracle regime)"
    )]
    NoPerception(&'static str),
    /// The world could not do what only an oracle asks of it (a reset, the truth).
    #[error("the world could not serve the oracle: {0}")]
    Refused(Failure),
}

impl From<ExecError> for EpisodeError {
    fn from(e: ExecError) -> Self {
        match e {
            ExecError::World(w) => EpisodeError::World(w),
            ExecError::Failed(f) => EpisodeError::Refused(f),
        }
    }
}

/// Splits an execution result into an outcome failure (inner) or a broken world (outer).
fn split(r: Result<(), ExecError>) -> Result<Result<(), Failure>, EpisodeError> {
    match r {
        Ok(()) => Ok(Ok(())),
        Err(ExecError::Failed(f)) => Ok(Err(f)),
        Err(ExecError::World(w)) => Err(w.into()),
    }
}

/// Perception that turns the first frame and the sentence into a [`Belief`] (the shelf map is
/// known). The learned planners bring their own ([`Planner::observer`]).
pub trait Observer {
    /// The belief, or why perception gives none.
    fn observe(
        &mut self,
        catalogue: &Catalogue,
        frame: &RgbdFrame,
        prompt: &str,
        shelf: &[PlacedObject],
        rng: &mut ChaCha8Rng,
    ) -> Result<Belief, String>;
}

/// The robot while it plans and executes one task: what it believes, its motion planner and
/// its randomness. It holds no scene: what it knows of the world comes from its belief, from
/// frames it asks the [`WorldPort`] for and, in the oracle regime alone, from
/// [`WorldPort::truth`].
pub struct Robot<'a> {
    /// The object models.
    pub catalogue: &'a Catalogue,
    /// What it knows of the scene.
    pub belief: Belief,
    /// The target's model.
    pub model: &'a ObjectModel,
    /// IK and motion planning, with their times.
    pub motion: Motion,
    /// Its randomness (the episode's stream).
    pub rng: ChaCha8Rng,
    regime: Regime,
    /// Pose estimation for a second look (the belief regime).
    reobserver: Option<&'a mut dyn Reobserver>,
    /// Where the object was last put down, and the last look at it after it settled.
    released: Option<Pose>,
    /// Where the last checked candidate was foreseen to come to rest once released.
    foreseen_rest: Option<Pose>,
    last_look: Option<(RgbdFrame, Reobserved)>,
    /// Where the object was seen to settle after the last release, and the table then.
    settled: Option<(Pose, Vec<Obstacle>)>,
    /// Why the last look found nothing, worth reporting.
    pub(crate) note: Option<String>,
    start: Instant,
    planning_ms: Option<f64>,
}

/// Where a reorientation starts: the object, the pick grasps seen on it (object frame), the
/// arm, and the obstacles with and without the object.
struct Start {
    object: Pose,
    picks: Vec<Grasp>,
    q: Joints,
    world: CollisionWorld,
    without: CollisionWorld,
}

/// Pose estimation with the `pose` crate's estimator, resting on the table.
impl Reobserver for pose::Estimator {
    fn estimate(
        &mut self,
        model: &ObjectModel,
        frame: &RgbdFrame,
        mask: &[bool],
        prior: Rotation,
    ) -> Result<Pose, String> {
        self.estimate_near(model, &frame.rgb, &frame.depth, mask, &frame.camera, prior)
            .map(|e| e.pose)
            .map_err(|e| format!("pose estimate after the release: {e}"))
    }
}

impl Outcome {
    /// Nothing happened yet, in an episode known by its ids alone (the robot's side of the
    /// graph, which holds no scene).
    pub fn blank(
        planner: &'static str,
        seed: u64,
        task_index: usize,
        episode_seed: u64,
        placement: Pose,
    ) -> Self {
        Outcome { seed, task_index, episode_seed, placement, ..Self::empty_of(planner) }
    }

    fn empty_of(planner: &'static str) -> Self {
        Outcome {
            planner,
            seed: 0,
            task_index: 0,
            episode_seed: 0,
            needs_reorientation: false,
            reorient_success: false,
            place_success: false,
            success: false,
            failure: None,
            planning_ms: None,
            times: PlanningTimes::default(),
            sim_ms: 0.0,
            total_ms: 0.0,
            candidates_tried: 0,
            reorientations: 0,
            replanning_ms: None,
            auc: None,
            facing_error_deg: None,
            reorientation_pose: None,
            settled_pose: None,
            final_pose: None,
            placement: Pose::IDENTITY,
            stages: None,
            planner_note: None,
        }
    }
}

impl<'a> Robot<'a> {
    /// A robot believing `belief`, drawing from `rng`.
    pub fn new(
        catalogue: &'a Catalogue,
        belief: Belief,
        rng: ChaCha8Rng,
        regime: Regime,
        reobserver: Option<&'a mut dyn Reobserver>,
    ) -> Self {
        Robot {
            catalogue,
            model: catalogue.model(belief.class),
            belief,
            motion: Motion::new(),
            rng,
            regime,
            reobserver,
            released: None,
            foreseen_rest: None,
            last_look: None,
            settled: None,
            note: None,
            start: Instant::now(),
            planning_ms: None,
        }
    }

    /// Observation to the first executable plan, ms (None while there is none).
    pub fn planning_ms(&self) -> Option<f64> {
        self.planning_ms
    }

    /// Time in IK, RRT and the foresight so far.
    pub fn planning_times(&self) -> PlanningTimes {
        self.motion.times
    }

    /// What the robot has to report beyond its outcome (why a second look found nothing).
    pub fn note(&mut self) -> Option<String> {
        self.note.take()
    }

    /// Counts planning time from `start` (the observation) instead of the robot's creation.
    pub fn started_at(&mut self, start: Instant) {
        self.start = start;
    }

    /// The episode; the inner result is the failure reason, if any. `oracle_target` is the
    /// task's true target class, given in the oracle regime only (the learned planners' own
    /// perception uses it in place of the predicted class).
    pub fn run(
        &mut self,
        planner: &mut dyn Planner,
        frame: &RgbdFrame,
        oracle_target: Option<ObjectClass>,
        port: &mut dyn WorldPort,
        out: &mut Outcome,
    ) -> Result<Result<(), Failure>, EpisodeError> {
        // The search plans many steps it drops: only the chosen ones are smoothed.
        self.motion.defer_shortcuts(true);
        let object = self.belief.object;
        let picks = self.belief.picks.clone();
        let places = self.belief.places.clone();
        let (world, without) = self.belief.worlds(self.catalogue, &object);

        // Direct pick-and-place.
        match self.plan_transfer(&port.joints(), &picks, &object, &world, &without) {
            Ok((pick, place)) => {
                self.planning_ms.get_or_insert(self.start.elapsed().as_secs_f64() * 1e3);
                out.reorient_success = true;
                return self.execute_place(port, &pick, &place, out);
            }
            Err(Failure::NoIk | Failure::NoPath | Failure::Collision) => {}
            Err(other) => return Ok(Err(other)),
        }

        out.needs_reorientation = true;
        let ctx = PlanContext {
            catalogue: self.catalogue,
            belief: &self.belief,
            prompt: &self.belief.prompt,
            frame,
            oracle_target,
        };
        let candidates = planner.propose(&ctx, &mut self.rng);
        let paired = planner.paired_picks();
        out.stages = planner.stages();
        out.planner_note = planner.note();
        let mut last = if candidates.is_empty() { Failure::NoCandidate } else { Failure::NoPath };
        let mut start = Start { object, picks, q: port.joints(), world, without };
        // Since when a reorientation's object is to be picked up again.
        let mut again: Option<Instant> = None;
        let mut executed = false;
        let mut first_start = true;
        for (i, pose) in candidates.into_iter().enumerate().take(planner.budget()) {
            out.candidates_tried += 1;
            self.foreseen_rest = None;
            // A paired grasp was chosen for the object where it was first seen; once picked up
            // again from a settle, every grasp seen there.
            let own: Vec<Grasp>;
            let picks = match paired.as_ref().and_then(|p| p.get(i)).filter(|_| first_start) {
                Some(g) => {
                    own = vec![*g];
                    &own
                }
                None => &start.picks,
            };
            if planner.prefilter() && !self.feasible(picks, &places, &start.object, &pose, &start.without) {
                last = Failure::NoIk;
                continue;
            }
            let (pick, put_down) = match self.plan_reorientation(
                &start.q,
                picks,
                &start.object,
                &pose,
                &start.world,
                &start.without,
            ) {
                Ok(p) => p,
                Err(f) => {
                    last = f;
                    continue;
                }
            };
            // The check again, now that the hold is chosen: the arm stands at the release while
            // the object settles, and what tips onto the cup comes to rest elsewhere.
            if planner.prefilter()
                && !self.settles_within_reach_robustly(
                    &places,
                    &pose,
                    put_down.release_config().as_ref(),
                    &start.without,
                )
            {
                last = Failure::NoIk;
                continue;
            }
            self.planning_ms.get_or_insert(self.start.elapsed().as_secs_f64() * 1e3);
            out.reorientation_pose = Some(pose);
            match again.take() {
                Some(since) => *out.replanning_ms.get_or_insert(0.0) += since.elapsed().as_secs_f64() * 1e3,
                // The oracle starts each candidate from the untouched scene.
                None if executed => port.reset()?,
                None => {}
            }
            executed = true;
            out.reorientations += 1;
            out.settled_pose = None;
            self.released = Some(pose);
            let result = self.execute_reorientation(port, &pick, &put_down, &places, out)?;
            match result {
                Ok(()) if out.success => return Ok(Ok(())),
                // The object settled, nothing moved since, and no regrasp serves it there: pick
                // it up again from where it lies for the next candidate.
                Err(f @ (Failure::NoIk | Failure::NoPath | Failure::Collision))
                    if !planner.resets()
                        && out.settled_pose.is_some()
                        && out.reorientations < MAX_REORIENTATIONS =>
                {
                    let since = Instant::now();
                    match self.start_from(port)? {
                        Some(next) => {
                            start = next;
                            first_start = false;
                            again = Some(since);
                            last = f;
                        }
                        None => return Ok(Err(f)),
                    }
                }
                r if !planner.resets() => return Ok(r),
                Ok(()) => last = Failure::NotPlaced,
                Err(f) => last = f,
            }
            out.reorient_success = false;
            out.place_success = false;
        }
        Ok(Err(last))
    }

    /// Where the object lies once the scene is at rest after a release, and what else lies on
    /// the table: in the oracle regime the truth; in the belief regime a second look from over
    /// the release ([`reobserve`]), the obstacles seen then added to those seen before.
    fn look_after_release(
        &mut self,
        port: &mut dyn WorldPort,
    ) -> Result<Result<(Pose, Vec<Obstacle>), Failure>, EpisodeError> {
        if let Err(f) = split(port.settle())? {
            return Ok(Err(f));
        }
        if self.regime == Regime::Oracle {
            return Ok(split_value(port.truth())?
                .map(|truth| (truth.target, others(self.catalogue, &truth.pile, truth.index))));
        }
        let expected = self.released.unwrap_or(self.belief.object);
        // How the robot expects the object to lie: its drop foreseen in the believed scene.
        let prior = self.foreseen_rest.take().unwrap_or_else(|| self.foresee(&expected, None));
        let frame = match split_value(port.look(&camera_over(expected.translation)))? {
            Ok(frame) => frame,
            Err(f) => return Ok(Err(f)),
        };
        let Some(reobserver) = self.reobserver.as_deref_mut() else {
            return Ok(Err(Failure::LostSight));
        };
        let seen = match reobserve(
            reobserver,
            self.catalogue,
            &self.belief,
            &frame,
            expected.translation,
            prior.rotation,
        ) {
            Ok(seen) => seen,
            Err(reason) => {
                self.last_look = None;
                self.note = Some(reason);
                return Ok(Err(Failure::LostSight));
            }
        };
        let mut obstacles = self.belief.obstacles.clone();
        obstacles.extend(obstacles_around(
            self.catalogue,
            &frame,
            &self.belief.shelf,
            self.model,
            &seen.pose,
            &seen.mask,
        ));
        let pose = seen.pose;
        self.last_look = Some((frame, seen));
        Ok(Ok((pose, obstacles)))
    }

    /// Where a second reorientation starts once the object has settled: the table as last
    /// seen, the arm where it stopped, pick grasps on the object seen from over it (None when
    /// none are found).
    fn start_from(&mut self, port: &mut dyn WorldPort) -> Result<Option<Start>, EpisodeError> {
        let (object, obstacles, frame, mask) = if self.regime == Regime::Oracle {
            let Ok(truth) = split_value(port.truth())? else { return Ok(None) };
            let Ok(frame) = split_value(port.look(&camera_over(truth.target.translation)))? else {
                return Ok(None);
            };
            let mask = mask_of_segment(&frame.segmentation, segment_of_pile_object(truth.index));
            (truth.target, others(self.catalogue, &truth.pile, truth.index), frame, mask)
        } else {
            let Some((frame, seen)) = self.last_look.take() else { return Ok(None) };
            let mut obstacles = self.belief.obstacles.clone();
            obstacles.extend(obstacles_around(
                self.catalogue,
                &frame,
                &self.belief.shelf,
                self.model,
                &seen.pose,
                &seen.mask,
            ));
            (seen.pose, obstacles, frame, seen.mask)
        };
        // The oracle's frames are the truth's exact renders; the robot's come from its camera.
        let params =
            if self.regime == Regime::Oracle { GraspParams::exact() } else { GraspParams::default() };
        let Ok(picks) = pick_grasps(&frame.depth, &frame.camera, &mask, &params, &mut self.rng) else {
            return Ok(None);
        };
        let picks = picks.iter().map(|g| g.transformed(&object.inverse())).collect();
        self.belief.object = object;
        // The oracle knows the pile as it lies now. The robot plans among what it saw from
        // over the object as well, but keeps the first look's obstacles as what was there
        // before: a later look's columns may hold parts of the object it misfitted.
        let (world, without) = if self.regime == Regime::Oracle {
            self.belief.obstacles = obstacles;
            self.belief.worlds(self.catalogue, &object)
        } else {
            let first_look = std::mem::replace(&mut self.belief.obstacles, obstacles);
            let worlds = self.belief.worlds(self.catalogue, &object);
            self.belief.obstacles = first_look;
            worlds
        };
        Ok(Some(Start { object, picks, q: port.joints(), world, without }))
    }

    /// Pick the object at `object` with one of `grasps` (object frame) and place it at the task's
    /// placement: the hold (tip frame in the object frame) is chosen where it is hardest, at the
    /// placement (approach through the front, and a rotation about it that keeps the wrist clear
    /// of the compartment), and the pick must then reach the same hold.
    pub fn plan_transfer(
        &mut self,
        q: &Joints,
        grasps: &[Grasp],
        object: &Pose,
        world: &CollisionWorld,
        without: &CollisionWorld,
    ) -> Result<(Plan, Plan), Failure> {
        let placement = self.belief.placement;
        let mut last = Failure::NoIk;
        for g in grasps {
            let at_place = g.transformed(&placement);
            if at_place.approach().y < FRONT_APPROACH {
                continue;
            }
            let Some(tip_place) = self.clear_hold(&at_place, &placement, without) else { continue };
            let tip_pick = *object * placement.inv_mul(&tip_place);
            let r = (|| {
                let (mut pick, held) =
                    self.motion.plan_pick(q, &tip_pick, self.model, object, world, without, &mut self.rng)?;
                let mut place =
                    self.motion.plan_shelf_place(&pick.end, &tip_place, &held, without, &mut self.rng)?;
                self.motion.shortcut(&mut pick, world, None, &mut self.rng);
                self.motion.shortcut(&mut place, without, Some(&held), &mut self.rng);
                Ok((pick, place))
            })();
            match r {
                Ok(plans) => return Ok(plans),
                Err(f) => last = f,
            }
        }
        Err(last)
    }

    /// Pick with one of `grasps`, the arm starting at `q`, and put the object down at `pose`.
    #[allow(clippy::too_many_arguments)]
    pub fn plan_reorientation(
        &mut self,
        q: &Joints,
        grasps: &[Grasp],
        object: &Pose,
        pose: &Pose,
        world: &CollisionWorld,
        without: &CollisionWorld,
    ) -> Result<(Plan, Plan), Failure> {
        let mut last = Failure::NoIk;
        for g in grasps {
            let at_release = g.transformed(pose);
            let Some(tip_release) = self.clear_hold(&at_release, pose, without) else { continue };
            let tip_pick = *object * pose.inv_mul(&tip_release);
            let r = (|| {
                let (mut pick, held) =
                    self.motion.plan_pick(q, &tip_pick, self.model, object, world, without, &mut self.rng)?;
                let mut down =
                    self.motion.plan_put_down(&pick.end, &tip_release, &held, without, &mut self.rng)?;
                self.motion.shortcut(&mut pick, world, None, &mut self.rng);
                self.motion.shortcut(&mut down, without, Some(&held), &mut self.rng);
                Ok((pick, down))
            })();
            match r {
                Ok(plans) => return Ok(plans),
                Err(f) => last = f,
            }
        }
        Err(last)
    }

    /// A tip frame on `grasp` (world) with the object at `pose` whose configuration is
    /// collision-free with the object held: the rotation about the approach is free at grasp
    /// time, so [`HOLD_YAWS`] rotations are tried.
    pub fn clear_hold(&mut self, grasp: &Grasp, pose: &Pose, world: &CollisionWorld) -> Option<Pose> {
        let base = Rotation::from_rotation_arc(Vector::Z, grasp.approach());
        let tips: Vec<Pose> = (0..HOLD_YAWS)
            .map(|k| {
                let yaw = Rotation::from_rotation_z(k as f32 * std::f32::consts::TAU / HOLD_YAWS as f32);
                Pose::from_parts(grasp.point, base * yaw)
            })
            .collect();
        // The object rests (or is about to) at `pose`: contact with its support is expected.
        // First the posture IK finds from home at each rotation; only when every one collides,
        // other postures: the first ones are those the later motions reach most easily.
        let first = tips.iter().find(|tip| {
            let held = attached(self.model, pose, tip);
            self.motion.tool_clear(tip, world, Some(&held), Check::Contact)
                && self
                    .motion
                    .ik_pose(tip, &panda::HOME, &mut self.rng)
                    .is_ok_and(|q| self.motion.contact_ok(&q, world, Some(&held)))
        });
        // The seeded attempt from home was made above, so only the restarts are new.
        first.copied().or_else(|| {
            tips.into_iter().find(|tip| {
                let held = attached(self.model, pose, tip);
                self.motion
                    .ik_pose_clear(
                        tip,
                        IkStart::Restarts,
                        world,
                        Some(&held),
                        Check::Contact,
                        None,
                        &mut self.rng,
                    )
                    .is_ok()
            })
        })
    }

    /// IK-only check of a candidate: some pick grasp reaches the object in the pile and at the
    /// candidate with the same hold, and some place grasp reaches it where it will come to rest
    /// after the release ([`predicted_rest`]) and at the placement.
    fn feasible(
        &mut self,
        picks: &[Grasp],
        places: &[Grasp],
        object: &Pose,
        pose: &Pose,
        world: &CollisionWorld,
    ) -> bool {
        reachable(&mut self.motion, &mut self.rng, picks, object, pose, false, world)
            && self.settles_within_reach(places, pose, None, world)
    }

    /// Whether the object released at `pose` (with the arm at `arm` while it settles, where
    /// given) is foreseen to rest where some place grasp reaches it and the placement. The
    /// drop is simulated in the believed scene: the model at `pose` among the obstacles the
    /// robot knows of.
    fn settles_within_reach(
        &mut self,
        places: &[Grasp],
        pose: &Pose,
        arm: Option<&Joints>,
        world: &CollisionWorld,
    ) -> bool {
        let rest = self.foresee(pose, arm);
        self.foreseen_rest = Some(rest);
        reachable(&mut self.motion, &mut self.rng, places, &rest, &self.belief.placement, true, world)
    }

    /// Where the object released at `pose` comes to rest in the believed scene
    /// ([`predicted_rest`]), its time kept.
    fn foresee(&mut self, pose: &Pose, arm: Option<&Joints>) -> Pose {
        let start = Instant::now();
        let rest = predicted_rest(self.model, &self.belief.obstacles, pose, arm);
        self.motion.times.foresight_ms += start.elapsed().as_secs_f64() * 1e3;
        self.motion.times.foresight_drops += 1;
        rest
    }

    /// [`Robot::settles_within_reach`] for `pose` and for `pose` tilted by [`RELEASE_TILT`]
    /// about the world's x and y axes: a release the foresight calls good only when nothing
    /// goes wrong is one a small error in the belief or the release spoils.
    fn settles_within_reach_robustly(
        &mut self,
        places: &[Grasp],
        pose: &Pose,
        arm: Option<&Joints>,
        world: &CollisionWorld,
    ) -> bool {
        let tilted = |axis: Vector| {
            Pose::from_parts(pose.translation, Rotation::from_axis_angle(axis, RELEASE_TILT) * pose.rotation)
        };
        let variants = [tilted(Vector::X), tilted(-Vector::Y)];
        // The pose itself last: its foreseen rest is the prior of the look after the release.
        variants.iter().all(|p| self.settles_within_reach(places, p, arm, world))
            && self.settles_within_reach(places, pose, arm, world)
    }

    fn execute_reorientation(
        &mut self,
        port: &mut dyn WorldPort,
        pick: &Plan,
        put_down: &Plan,
        places: &[Grasp],
        out: &mut Outcome,
    ) -> Result<Result<(), Failure>, EpisodeError> {
        let r = split(port.execute(pick).and_then(|_| port.execute(put_down)));
        if let Err(f) = r? {
            return Ok(Err(f));
        }
        match self.regrasp_and_place(port, places, out)? {
            // No regrasp was planned (nothing moved): the object seldom settles at the candidate
            // itself, so a wider choice of holds is worth its planning time.
            Err(f @ (Failure::NoIk | Failure::NoPath | Failure::Collision)) if !out.reorient_success => {
                let params = GraspParams::default().count(REGRASP_PLACE_GRASPS);
                match place_grasps(self.model, &self.belief.placement, &params, &mut self.rng) {
                    Ok(more) => self.replan_regrasp(port, &more, out),
                    // The same draw gave the first set, so this cannot fail otherwise.
                    Err(_) => Ok(Err(f)),
                }
            }
            r => Ok(r),
        }
    }

    /// After a release on the table: regrasp the settled object with one of `places` (object
    /// frame) and place it.
    pub fn regrasp_and_place(
        &mut self,
        port: &mut dyn WorldPort,
        places: &[Grasp],
        out: &mut Outcome,
    ) -> Result<Result<(), Failure>, EpisodeError> {
        let (settled, obstacles) = match self.look_after_release(port)? {
            Ok(seen) => seen,
            Err(f) => return Ok(Err(f)),
        };
        self.settled = Some((settled, obstacles));
        self.replan_regrasp(port, places, out)
    }

    /// The regrasp and place from the last look after the release.
    fn replan_regrasp(
        &mut self,
        port: &mut dyn WorldPort,
        places: &[Grasp],
        out: &mut Outcome,
    ) -> Result<Result<(), Failure>, EpisodeError> {
        let Some((settled, obstacles)) = self.settled.clone() else { return Ok(Err(Failure::LostSight)) };
        out.settled_pose = Some(settled);
        if !over_table(settled.translation) {
            return Ok(Err(Failure::LeftTable));
        }
        let seen_before = std::mem::replace(&mut self.belief.obstacles, obstacles);
        let (world, without) = self.belief.worlds(self.catalogue, &settled);
        self.belief.obstacles = seen_before;
        let (regrasp, place) = match self.plan_transfer(&port.joints(), places, &settled, &world, &without) {
            Ok(p) => p,
            Err(f) => return Ok(Err(f)),
        };
        out.reorient_success = true;
        self.execute_place(port, &regrasp, &place, out)
    }

    fn execute_place(
        &mut self,
        port: &mut dyn WorldPort,
        pick: &Plan,
        place: &Plan,
        out: &mut Outcome,
    ) -> Result<Result<(), Failure>, EpisodeError> {
        let r = split(port.execute(pick).and_then(|_| port.execute(place)));
        if let Err(f) = r? {
            return Ok(Err(f));
        }
        let j = match split_value(port.judge())? {
            Ok(j) => j,
            Err(f) => return Ok(Err(f)),
        };
        out.final_pose = Some(j.final_pose);
        out.place_success = j.place_success;
        out.auc = Some(j.auc);
        out.facing_error_deg = Some(j.facing_error_deg);
        out.success = j.success;
        Ok(j.failure.map_or(Ok(()), Err))
    }
}

/// [`split`] for a result with a value.
fn split_value<T>(r: Result<T, ExecError>) -> Result<Result<T, Failure>, EpisodeError> {
    match r {
        Ok(v) => Ok(Ok(v)),
        Err(ExecError::Failed(f)) => Ok(Err(f)),
        Err(ExecError::World(w)) => Err(w.into()),
    }
}

/// Whether some grasp of `grasps` (object frame) reaches the object at `from` and at `to` with
/// one hold: IK at `to`, then a collision-free configuration at `from` (with `front`, only
/// grasps approaching through the shelf's front count at `to`). Every grasp of the set: the
/// first 8 alone rejected candidates only a later one serves.
fn reachable(
    motion: &mut Motion,
    rng: &mut ChaCha8Rng,
    grasps: &[Grasp],
    from: &Pose,
    to: &Pose,
    front: bool,
    world: &CollisionWorld,
) -> bool {
    grasps.iter().any(|g| {
        let at_to = g.transformed(to);
        if front && at_to.approach().y < FRONT_APPROACH {
            return false;
        }
        let Ok(q_to) = motion.ik(at_to.point, at_to.approach(), &panda::HOME, rng) else {
            return false;
        };
        let tip_from = *from * to.inv_mul(&panda::tip_pose(&q_to));
        motion.ik_pose_clear(&tip_from, IkStart::Seed(&q_to), world, None, Check::Free, None, rng).is_ok()
    })
}
