//! The robot acts on its belief, and the belief's errors reach the execution.

mod common;

use math::{Pose, Rotation, Vector};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use scene::Scene;
use world::Catalogue;
use world::layout::TABLE_TOP_Z;

use episode::motion::Plan;
use episode::port::Logged;
use episode::{Belief, Failure, GivenPlanner, Outcome, Regime, Robot};
use simworld::SimWorld;

/// A sugar box lying label up at (0.5, -0.3), to go on the middle shelf facing front: a direct
/// pick-and-place.
fn one_box(cat: &Catalogue) -> Scene {
    let pose = Pose::from_parts(
        Vector::new(0.5, -0.3, TABLE_TOP_Z + 0.02),
        Rotation::from_rotation_x(-std::f32::consts::FRAC_PI_2),
    );
    common::one_box(cat, 78, pose)
}

/// Runs the robot believing `belief` against the true `scene`: the outcome and the plans sent.
fn act(cat: &Catalogue, scene: &Scene, belief: Belief) -> (Outcome, Result<(), Failure>, Vec<Plan>) {
    let frame = scene.camera_frame(cat);
    let mut world = Logged::new(
        SimWorld::new(cat, scene, &scene.tasks[0], scene::Conditions::ideal(), Regime::Belief).unwrap(),
    );
    let mut out = simworld::outcome_for_task("given", scene, 0, 0);
    let mut robot = Robot::new(cat, belief, ChaCha8Rng::seed_from_u64(5), Regime::Belief, None);
    let mut planner =
        GivenPlanner { name: "given", poses: vec![], budget: 1, stages: None, note: None, prefilter: false };
    let r = robot.run(&mut planner, &frame, None, &mut world, &mut out).unwrap();
    (out, r, world.plans)
}

#[test]
fn an_estimate_three_centimetres_off_changes_the_execution_and_nothing_corrects_it() {
    let cat = Catalogue::builtin();
    let scene = one_box(&cat);
    let frame = scene.camera_frame(&cat);
    let belief =
        simworld::oracle_belief(&cat, &scene, &scene.tasks[0], &frame, &mut ChaCha8Rng::seed_from_u64(3))
            .unwrap();
    let (right, r, right_plans) = act(&cat, &scene, belief.clone());
    assert!(r.is_ok() && right.success, "{r:?}");

    // The same belief with the object believed 3 cm further along x: the grasps move with it.
    let mut off = belief;
    off.object = Pose::from_parts(off.object.translation + Vector::new(0.03, 0.0, 0.0), off.object.rotation);
    let (wrong, r, wrong_plans) = act(&cat, &scene, off);
    assert_ne!(right_plans.first(), wrong_plans.first(), "the plan did not follow the belief");
    // The cup goes down where the object is believed to be: it misses, or it holds the box
    // 3 cm off and places it elsewhere (the compartment's walls take up part of the offset).
    let moved = match (right.final_pose, wrong.final_pose) {
        (Some(a), Some(b)) => (a.translation - b.translation).length(),
        _ => f32::INFINITY,
    };
    assert!(r.is_err() || moved > 0.005, "the error was corrected: {r:?}, final poses {moved} m apart");
}

#[test]
fn suction_on_nothing_is_a_failed_outcome() {
    let cat = Catalogue::builtin();
    let scene = one_box(&cat);
    let frame = scene.camera_frame(&cat);
    let mut belief =
        simworld::oracle_belief(&cat, &scene, &scene.tasks[0], &frame, &mut ChaCha8Rng::seed_from_u64(3))
            .unwrap();
    // Believed 15 cm across (the box is 8.9 cm wide that way), on empty table: whichever grasp
    // is tried, the cup comes down on the table, 6 cm or more from the box.
    belief.object =
        Pose::from_parts(belief.object.translation + Vector::new(0.15, 0.0, 0.0), belief.object.rotation);
    let (out, r, _) = act(&cat, &scene, belief);
    assert_eq!(r, Err(Failure::SuctionMissed), "{out:?}");
    assert!(!out.success);
}

#[test]
fn the_oracle_samples_its_picks_as_the_robot_does_on_the_model_at_the_true_pose() {
    let cat = Catalogue::builtin();
    let scene = one_box(&cat);
    let task = &scene.tasks[0];
    let frame = scene.camera_frame(&cat);
    let belief =
        simworld::oracle_belief(&cat, &scene, task, &frame, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
    // The robot's sampler (`planner::grasps_for`) given the truth for its estimate: the same
    // grasps, so the oracle's lead is perception's and not another way of choosing grasps.
    let truth = scene.objects[task.target_index].pose;
    let model = cat.model(task.target_class);
    let params = grasp::GraspParams::exact();
    let on_model = grasp::pick_grasps_on_model(
        &frame.depth,
        &frame.camera,
        model,
        &truth,
        &params,
        &mut ChaCha8Rng::seed_from_u64(3),
    )
    .unwrap();
    let in_object: Vec<grasp::Grasp> = on_model.iter().map(|g| g.transformed(&truth.inverse())).collect();
    assert!(!in_object.is_empty());
    assert_eq!(belief.picks, in_object);
}
