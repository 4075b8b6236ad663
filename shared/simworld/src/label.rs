//! Training labels for reorientation candidates, as ReorientBot labels its data.
//!
//! For a scene's task, `candidates` poses are drawn from the ReorientBot grid (footprint-clear,
//! without replacement); each gets one pick grasp eta_1 and one place grasp eta_2 (object
//! frame, drawn from the sampled sets) and:
//! - the settled pose: the object dropped at the candidate among the rest of the pile, simulated
//!   for 480 steps (ReorientBot's wait);
//! - M1: picking in the pile and carrying to the candidate is feasible: a hold (one of 8
//!   rotations about the approach) with IK at release, pick, pre-grasp, lift and above-release,
//!   every one of these configurations collision-free (with the held object where it is held);
//! - M2: grasping the settled object and placing it is feasible: a front-first hold at the
//!   placement with IK at regrasp, its pre-grasp, the lift, the pre-place and the placement,
//!   all collision-free.
//!
//! Beside these, ReorientBot's own labels of the same candidate and grasps
//! ([`ReorientBotLabel`]), from a robot of their own (the `Label` stream's index with bit 32
//! set), so that ours stay as they were:
//! - pickable (its stage 1): the object dropped at the candidate and settled, the place grasp
//!   reaches it there: a hold at the settled object and its pre-grasp, collision-free;
//! - graspable, placable, reorientable (its stage 2): a hold on the pick grasp in the pile, a
//!   hold on it at the candidate, and a whole planned path (pick, carry, put down); with the
//!   joint-space length of the carry to the release, where there is one.
//!
//! Every `execute_every`-th candidate is also executed in full (motion planning and physics,
//! with exactly these grasps), so that the cheap labels can be checked against execution.
//! Randomness comes from the scene seed's `Label` stream, indexed by the task. In the realistic
//! world the frame has the camera's errors and the candidates settle, and are executed, in the
//! physics the world draws for the task (episode seed 0): the models learn what the world
//! does, not what the robot's foresight assumes.

use grasp::{Grasp, GraspParams, mask_of_segment, pick_grasps, place_grasps};
use math::{Pose, Vector};
use rand::RngExt;
use rand::seq::SliceRandom;
use robot::{CollisionWorld, Joints, panda};
use scene::{Conditions, Scene};
use vision::{Heightmap, HeightmapGrid, heightmap_from_depth};
use world::layout::{environment, over_table, pile_camera};
use world::render::segment_of_pile_object;
use world::seed::{Stream, rng_for};
use world::sim::ScenePhysics;
use world::{Catalogue, PlacedObject, Realism, RgbdFrame, Simulation};

use episode::belief::{Belief, Regime, others};
use episode::candidates::candidates;
use episode::execute::{ExecError, RELEASE_SETTLE_STEPS};
use episode::motion::{ABOVE_RELEASE, INSERT_CLEARANCE, LIFT, PRE_GRASP, PRE_PLACE, Plan, Segment};
use episode::scene_world::{PILE_BASE, attached, collision_world};
use episode::{EpisodeError, Robot, WorldPort};

use crate::{SimWorld, outcome_for_task};

/// The labeller plans as the oracle robot: labels are the simulator's ground truth.
type Episode<'a> = Robot<'a>;

/// How much to label per scene, and in which world.
#[derive(Clone, Copy, Debug)]
#[must_use]
pub struct LabelParams {
    /// Candidates per scene.
    pub candidates: usize,
    /// Execute every n-th candidate in full (0: never).
    pub execute_every: usize,
    /// The world the frame is taken and the candidates settle in (drawn as episode seed 0 of
    /// the labelled task).
    pub realism: Realism,
}

impl Default for LabelParams {
    fn default() -> Self {
        Self { candidates: 64, execute_every: 16, realism: Realism::Realistic }
    }
}

/// What full execution said about a candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Executed {
    /// The pick and carry were planned and executed, and the object came to rest on the table.
    pub m1: bool,
    /// The regrasp and placement were then planned and executed into the compartment.
    pub m2: bool,
}

/// One labelled candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct CandidateLabel {
    /// Candidate object pose on the table.
    pub pose: Pose,
    /// Pick grasp eta_1, object frame.
    pub pick: Grasp,
    /// Place grasp eta_2, object frame.
    pub place: Grasp,
    /// Where the object came to rest after release at the candidate.
    pub settled: Pose,
    /// M1 label.
    pub m1: bool,
    /// M2 label.
    pub m2: bool,
    /// Full-execution labels, for the executed subset.
    pub executed: Option<Executed>,
    /// ReorientBot's labels of the same candidate and grasps.
    pub reorientbot: ReorientBotLabel,
}

/// A candidate as ReorientBot's data sets label it (its `pickable_create_dataset.py` and
/// `reorientable_create_dataset.py`), with our robot's IK and motion planner.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReorientBotLabel {
    /// Stage 1: the place grasp reaches the object where it settled (hold and pre-grasp).
    pub pickable: bool,
    /// The pick grasp has a collision-free hold on the object in the pile.
    pub graspable: bool,
    /// The pick grasp has a collision-free hold on the object at the candidate.
    pub placable: bool,
    /// The pick, the carry and the put-down were all planned.
    pub reorientable: bool,
    /// Joint-space length (rad) of the planned carry to the release, where reorientable.
    pub length: Option<f32>,
}

/// A scene's observation and its labelled candidates.
pub struct SceneLabels {
    /// Which task.
    pub task_index: usize,
    /// The camera frame as the world's camera takes it (RGB and depth with the camera's errors,
    /// the camera it is assumed to be, the true segmentation of what it saw).
    pub frame: RgbdFrame,
    /// The heightmap over the pile.
    pub heightmap: Heightmap,
    /// The target's mask.
    pub mask: Vec<bool>,
    /// The target's pose in the pile.
    pub object_pose: Pose,
    /// The candidates.
    pub candidates: Vec<CandidateLabel>,
}

/// Labels task `task_index` of `scene`.
pub fn label_scene(
    catalogue: &Catalogue,
    scene: &Scene,
    task_index: usize,
    params: &LabelParams,
) -> Result<SceneLabels, EpisodeError> {
    let task = scene.task(task_index)?;
    let target = task.target_index;
    let conditions = Conditions::draw(params.realism, catalogue, scene, task_index, 0)?;
    // Labelled as the episode finds the scene: its pile at rest in the drawn physics.
    let scene = &conditions.at_rest(scene);
    let belief = Belief {
        prompt: task.prompt.clone(),
        class: task.target_class,
        object: scene.objects[target].pose,
        picks: Vec::new(),
        places: Vec::new(),
        placement: task.placement,
        obstacles: others(catalogue, &scene.objects, target),
        shelf: scene.shelf_objects.clone(),
    };
    let rng = rng_for(scene.seed, Stream::Label, task_index as u64);
    let rb_rng = rng_for(scene.seed, Stream::Label, (1 << 32) | task_index as u64);
    let mut rb = Episode::new(catalogue, belief.clone(), rb_rng, Regime::Oracle, None);
    let mut ep = Episode::new(catalogue, belief, rng, Regime::Oracle, None);
    let renderer = scene.renderer(catalogue);
    let frame = conditions.observe(&renderer, &pile_camera(), 0);
    let heightmap = heightmap_from_depth(&frame.depth, &frame.camera, &HeightmapGrid::pile())
        .map_err(|e| EpisodeError::World(e.into()))?;
    let mask = mask_of_segment(&frame.segmentation, segment_of_pile_object(target));
    let object = scene.objects[target].pose;
    // The labels are the simulator's truth: pick grasps on the exact render from where the
    // camera really is (the frame above is what the robot's camera gives, for its networks).
    let truth = renderer.render(&conditions.true_camera(&pile_camera()));
    let truth_mask = mask_of_segment(&truth.segmentation, segment_of_pile_object(target));
    let mut out =
        SceneLabels { task_index, frame, heightmap, mask, object_pose: object, candidates: Vec::new() };
    let params_g = GraspParams::exact();
    let Ok(picks) = pick_grasps(&truth.depth, &truth.camera, &truth_mask, &params_g, &mut ep.rng) else {
        return Ok(out);
    };
    let Ok(places) = place_grasps(ep.model, &task.placement, &params_g, &mut ep.rng) else { return Ok(out) };
    let picks: Vec<Grasp> = picks.iter().map(|g| g.transformed(&object.inverse())).collect();

    let mut poses = candidates(catalogue, &scene.objects, target);
    poses.shuffle(&mut ep.rng);
    poses.truncate(params.candidates);
    let world = collision_world(catalogue, &scene.objects, &scene.shelf_objects);
    let mut without = world.clone();
    without.remove(PILE_BASE + target as u32);
    for (k, pose) in poses.into_iter().enumerate() {
        let pick = picks[ep.rng.random_range(0..picks.len())];
        let place = places[ep.rng.random_range(0..places.len())];
        let m1 = cheap_m1(&mut ep, &pick, &object, &pose, &world, &without);
        let pile = settle(catalogue, scene, &conditions.physics, target, &pose)?;
        let settled = pile[target].pose;
        let m2 = over_table(settled.translation) && cheap_m2(&mut ep, &place, &pile, target, &settled);
        let reorientbot = ReorientBotLabel {
            pickable: over_table(settled.translation)
                && rb_pickable(&mut rb, &place, &pile, target, &settled),
            ..rb_reorientable(&mut rb, &pick, &object, &pose, [&world, &without])
        };
        let executed = (params.execute_every > 0 && k % params.execute_every == 0)
            .then(|| {
                execute_candidate(
                    &mut ep,
                    (scene, task_index, &conditions),
                    [&pick, &place],
                    &object,
                    &pose,
                    [&world, &without],
                )
            })
            .transpose()?;
        out.candidates.push(CandidateLabel { pose, pick, place, settled, m1, m2, executed, reorientbot });
    }
    Ok(out)
}

/// The pile after the target is released at `pose` (the rest as it was) and 480 steps pass,
/// in the world's `physics`.
fn settle(
    catalogue: &Catalogue,
    scene: &Scene,
    physics: &ScenePhysics,
    target: usize,
    pose: &Pose,
) -> Result<Vec<PlacedObject>, EpisodeError> {
    let mut sim = Simulation::with_physics(physics.contacts);
    sim.add_static(&environment());
    let mut ids = Vec::with_capacity(scene.objects.len());
    for (i, o) in scene.objects.iter().enumerate() {
        let at = if i == target { *pose } else { o.pose };
        ids.push((o.class, sim.add_object_with(catalogue.model(o.class), at, physics.pile(i))?));
    }
    for (j, o) in scene.shelf_objects.iter().enumerate() {
        sim.add_object_with(catalogue.model(o.class), o.pose, physics.shelf(j))?;
    }
    for _ in 0..RELEASE_SETTLE_STEPS {
        sim.step();
    }
    ids.into_iter().map(|(class, id)| Ok(PlacedObject { class, pose: sim.pose(id)? })).collect()
}

/// IK and collision checks of the waypoints of picking with `grasp` and carrying to `pose`.
fn cheap_m1(
    ep: &mut Episode<'_>,
    grasp: &Grasp,
    object: &Pose,
    pose: &Pose,
    world: &CollisionWorld,
    without: &CollisionWorld,
) -> bool {
    let at_release = grasp.transformed(pose);
    let Some(tip_release) = ep.clear_hold(&at_release, pose, without) else { return false };
    let tip_pick = *object * pose.inv_mul(&tip_release);
    let held = attached(ep.model, object, &tip_pick);
    let approach = tip_pick.rotation * Vector::Z;
    let shift = |t: &Pose, d: Vector| Pose::from_parts(t.translation + d, t.rotation);
    let mut seed = panda::HOME;
    // (tip frame, world, held?, contact expected?)
    let steps: [(Pose, &CollisionWorld, bool, bool); 4] = [
        (tip_pick, without, false, true),
        (shift(&tip_pick, -approach * PRE_GRASP), world, false, false),
        (shift(&tip_pick, Vector::Z * LIFT), without, true, true),
        (shift(&tip_release, Vector::Z * ABOVE_RELEASE), without, true, false),
    ];
    steps
        .iter()
        .all(|(tip, w, holding, contact)| reach(ep, tip, w, holding.then_some(&held), *contact, &mut seed))
}

/// IK and collision checks of the waypoints of regrasping the settled object with `grasp` and
/// placing it.
fn cheap_m2(
    ep: &mut Episode<'_>,
    grasp: &Grasp,
    pile: &[PlacedObject],
    target: usize,
    settled: &Pose,
) -> bool {
    let placement = ep.belief.placement;
    let at_place = grasp.transformed(&placement);
    if at_place.approach().y < std::f32::consts::FRAC_1_SQRT_2 {
        return false;
    }
    let world = collision_world(ep.catalogue, pile, &ep.belief.shelf);
    let mut without = world.clone();
    without.remove(PILE_BASE + target as u32);
    let Some(tip_place) = ep.clear_hold(&at_place, &placement, &without) else { return false };
    let tip_pick = *settled * placement.inv_mul(&tip_place);
    let held = attached(ep.model, settled, &tip_pick);
    let approach = tip_pick.rotation * Vector::Z;
    let shift = |t: &Pose, d: Vector| Pose::from_parts(t.translation + d, t.rotation);
    let raised = shift(&tip_place, Vector::Z * INSERT_CLEARANCE);
    let mut seed = panda::HOME;
    let steps: [(Pose, &CollisionWorld, bool, bool); 4] = [
        (tip_pick, &without, false, true),
        (shift(&tip_pick, -approach * PRE_GRASP), &world, false, false),
        (shift(&tip_pick, Vector::Z * LIFT), &without, true, true),
        (shift(&raised, -Vector::Y * PRE_PLACE), &without, true, false),
    ];
    steps
        .iter()
        .all(|(tip, w, holding, contact)| reach(ep, tip, w, holding.then_some(&held), *contact, &mut seed))
}

/// ReorientBot's pickable label: a hold of the place grasp on the object settled at `settled`
/// (the target itself no obstacle, contact expected) whose pre-grasp has collision-free IK
/// with the target counted as an obstacle.
fn rb_pickable(
    rb: &mut Episode<'_>,
    place: &Grasp,
    pile: &[PlacedObject],
    target: usize,
    settled: &Pose,
) -> bool {
    let world = collision_world(rb.catalogue, pile, &rb.belief.shelf);
    let mut without = world.clone();
    without.remove(PILE_BASE + target as u32);
    let Some(tip) = rb.clear_hold(&place.transformed(settled), settled, &without) else { return false };
    let approach = tip.rotation * Vector::Z;
    let pre = Pose::from_parts(tip.translation - approach * PRE_GRASP, tip.rotation);
    let mut seed = panda::HOME;
    reach(rb, &pre, &world, None, false, &mut seed)
}

/// ReorientBot's graspable, placable and reorientable labels of carrying the object from
/// `object` to `pose` with the pick grasp `pick`, and the carry's length. The whole plan is
/// tried only where both holds exist (without them there is none).
fn rb_reorientable(
    rb: &mut Episode<'_>,
    pick: &Grasp,
    object: &Pose,
    pose: &Pose,
    [world, without]: [&CollisionWorld; 2],
) -> ReorientBotLabel {
    let graspable = rb.clear_hold(&pick.transformed(object), object, without).is_some();
    let placable = rb.clear_hold(&pick.transformed(pose), pose, without).is_some();
    let length = (graspable && placable)
        .then(|| {
            rb.plan_reorientation(&panda::HOME, std::slice::from_ref(pick), object, pose, world, without)
                .ok()
                .map(|(_, put_down)| path_length(&put_down))
        })
        .flatten();
    ReorientBotLabel { pickable: false, graspable, placable, reorientable: length.is_some(), length }
}

/// Joint-space length of a plan's paths, rad.
fn path_length(plan: &Plan) -> f32 {
    plan.segments
        .iter()
        .filter_map(|s| match s {
            Segment::Path(p) => Some(robot::rrt::path_length(p)),
            _ => None,
        })
        .sum()
}

/// Whether the tip frame `tip` has IK and the configuration is collision-free.
fn reach(
    ep: &mut Episode<'_>,
    tip: &Pose,
    world: &CollisionWorld,
    held: Option<&robot::Attached>,
    contact: bool,
    seed: &mut Joints,
) -> bool {
    let Ok(q) = ep.motion.ik_pose(tip, seed, &mut ep.rng) else { return false };
    *seed = q;
    if contact { ep.motion.contact_ok(&q, world, held) } else { ep.motion.free_ok(&q, world, held) }
}

/// Plans and executes the candidate with exactly these grasps.
fn execute_candidate(
    ep: &mut Episode<'_>,
    (scene, task_index, conditions): (&Scene, usize, &Conditions),
    [pick, place]: [&Grasp; 2],
    object: &Pose,
    pose: &Pose,
    [world, without]: [&CollisionWorld; 2],
) -> Result<Executed, EpisodeError> {
    let Ok((grasp_plan, put_down)) =
        ep.plan_reorientation(&panda::HOME, std::slice::from_ref(pick), object, pose, world, without)
    else {
        return Ok(Executed { m1: false, m2: false });
    };
    let mut port =
        SimWorld::new(ep.catalogue, scene, scene.task(task_index)?, conditions.clone(), Regime::Oracle)?;
    let world_error = |e: ExecError| match e {
        ExecError::World(w) => Some(w),
        ExecError::Failed(_) => None,
    };
    match port.execute(&grasp_plan).and_then(|_| port.execute(&put_down)) {
        Ok(()) => {}
        Err(e) => return world_error(e).map_or(Ok(Executed { m1: false, m2: false }), |w| Err(w.into())),
    }
    let released = port.truth()?;
    if !over_table(released.target.translation) {
        return Ok(Executed { m1: false, m2: false });
    }
    let mut outcome = outcome_for_task("label", scene, task_index, 0);
    let placed = ep.regrasp_and_place(&mut port, std::slice::from_ref(place), &mut outcome)?;
    Ok(Executed { m1: true, m2: placed.is_ok() && outcome.place_success })
}
