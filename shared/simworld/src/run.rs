//! An episode in one process: the robot ([`episode::Robot`]) against the scene in physics
//! ([`SimWorld`]), for the commands and benchmarks that need no graph, and the oracle's belief.

use std::time::Instant;

use episode::{
    Belief, EpisodeError, Failure, Observer, Outcome, Planner, Regime, Reobserver, Robot, WorldPort,
};
use grasp::{GraspParams, mask_of_segment, pick_grasps, pick_grasps_on_model, place_grasps};
use math::Pose;
use rand_chacha::ChaCha8Rng;
use scene::{Conditions, Scene, Task};
use world::layout::pile_camera;
use world::render::segment_of_pile_object;
use world::seed::{Stream, rng_for};
use world::{Catalogue, Realism, RgbdFrame};

use crate::SimWorld;

/// Runs task `task_index` of `scene` in the world `realism` draws for the episode, with
/// `planner`, the robot's knowledge as `regime` says: in the belief regime its belief comes
/// from the planner's own perception ([`Planner::observer`]) or else from `observer`, on the
/// camera's frame without its segmentation; in the oracle regime from the truth.
#[allow(clippy::too_many_arguments)]
pub fn run_episode(
    catalogue: &Catalogue,
    scene: &Scene,
    task_index: usize,
    planner: &mut dyn Planner,
    episode_seed: u64,
    regime: Regime,
    realism: Realism,
    observer: Option<&mut dyn Observer>,
) -> Result<Outcome, EpisodeError> {
    let task = scene.task(task_index)?;
    let mut rng =
        rng_for(scene.seed, Stream::Episode, ((task_index as u64) << 32) | (episode_seed & 0xffff_ffff));
    let conditions = Conditions::draw(realism, catalogue, scene, task_index, episode_seed)?;
    let at_rest = conditions.at_rest(scene);
    // The camera's picture, taken before the clock starts: planning time runs from the
    // observation, as in the process graph, where the camera publishes it. The oracle's is the
    // truth: exact, from where the camera really is.
    let frame = match regime {
        Regime::Belief => conditions.camera_frame(catalogue, scene).without_segmentation(),
        Regime::Oracle => at_rest.renderer(catalogue).render(&conditions.true_camera(&pile_camera())),
    };
    let start = Instant::now();
    let mut outcome = outcome_for_task(planner.name(), scene, task_index, episode_seed);
    let mut estimator = pose::Estimator::new().seed(world::seed::splitmix64(scene.seed ^ task_index as u64));
    let belief = match regime {
        Regime::Oracle => oracle_belief(catalogue, &at_rest, task, &frame, &mut rng),
        Regime::Belief => {
            let seen = match planner.observer() {
                Some(own) => own.observe(catalogue, &frame, &task.prompt, &scene.shelf_objects, &mut rng),
                None => match observer {
                    Some(o) => o.observe(catalogue, &frame, &task.prompt, &scene.shelf_objects, &mut rng),
                    None => return Err(EpisodeError::NoPerception(planner.name())),
                },
            };
            seen.map_err(|reason| {
                outcome.planner_note = Some(reason);
                Failure::NotPerceived
            })
        }
    };
    let mut port = SimWorld::new(catalogue, scene, task, conditions, regime)?;
    let result = match belief {
        Ok(belief) => {
            let reobserver: Option<&mut dyn Reobserver> =
                (regime == Regime::Belief).then_some(&mut estimator as &mut dyn Reobserver);
            let mut robot = Robot::new(catalogue, belief, rng, regime, reobserver);
            robot.started_at(start);
            let oracle_target = (regime == Regime::Oracle).then_some(task.target_class);
            let r = robot.run(planner, &frame, oracle_target, &mut port, &mut outcome);
            if let Some(note) = robot.note() {
                outcome.planner_note = Some(note);
            }
            outcome.planning_ms = robot.planning_ms();
            outcome.times = robot.planning_times();
            r?
        }
        Err(f) => {
            // Nothing to plan with: the robot cannot tell whether a direct move would have done.
            outcome.needs_reorientation = true;
            Err(f)
        }
    };
    outcome.failure = result.err();
    if port.grasped_other() && !outcome.success {
        outcome.failure = Some(Failure::WrongObject);
    }
    outcome.sim_ms = port.sim_ms();
    outcome.total_ms = start.elapsed().as_secs_f64() * 1e3;
    Ok(outcome)
}

/// Nothing happened yet in task `task_index` of `scene` (its placement, if the task exists).
pub fn outcome_for_task(
    planner: &'static str,
    scene: &Scene,
    task_index: usize,
    episode_seed: u64,
) -> Outcome {
    let placement = scene.tasks.get(task_index).map_or(Pose::IDENTITY, |t| t.placement);
    Outcome::blank(planner, scene.seed, task_index, episode_seed, placement)
}

/// The oracle's belief: pick grasps on the target's model at its true pose where the frame
/// shows it (as the robot's are on its model at its estimate; only where that yields none, on
/// the target's true mask), the task's true placement and the true pile as obstacles. The pick
/// and place grasps are drawn from `rng` in that order.
///
/// The same grasp sampler as the robot's, so that the oracle's lead is what perception costs,
/// not a different way of choosing grasps.
pub fn oracle_belief(
    catalogue: &Catalogue,
    scene: &Scene,
    task: &Task,
    frame: &RgbdFrame,
    rng: &mut ChaCha8Rng,
) -> Result<Belief, Failure> {
    let target = task.target_index;
    let model = catalogue.model(task.target_class);
    let object = scene.objects[target].pose;
    let picks = pick_grasps_on_model(&frame.depth, &frame.camera, model, &object, &GraspParams::exact(), rng)
        .or_else(|_| {
            let mask = mask_of_segment(&frame.segmentation, segment_of_pile_object(target));
            pick_grasps(&frame.depth, &frame.camera, &mask, &GraspParams::exact(), rng)
        })
        .map_err(|_| Failure::NoPickGrasp)?;
    let places = place_grasps(model, &task.placement, &GraspParams::default(), rng)
        .map_err(|_| Failure::NoPlaceGrasp)?;
    Ok(Belief {
        prompt: task.prompt.clone(),
        class: task.target_class,
        object,
        picks: picks.iter().map(|g| g.transformed(&object.inverse())).collect(),
        places,
        placement: task.placement,
        obstacles: episode::belief::others(catalogue, &scene.objects, target),
        shelf: scene.shelf_objects.clone(),
    })
}
