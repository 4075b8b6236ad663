//! Whole episodes on constructed scenes: outcomes and failure reasons.

mod common;

use math::{Pose, Rotation, Vector};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use scene::Scene;
use world::layout::TABLE_TOP_Z;
use world::{Catalogue, ObjectClass, Realism};

use episode::belief::others;
use episode::execute::predicted_rest;
use episode::{Failure, GivenPlanner, RandomPlanner, Regime, SearchPlanner};
use simworld::run_episode;

/// A scene with one sugar box at `pose` and a task to put it on the middle shelf facing front.
fn one_box(cat: &Catalogue, pose: Pose) -> Scene {
    common::one_box(cat, 77, pose)
}

/// Lying on its back: the label face (-y) points up, so a grasp on it, seen from above, is the
/// grasp that pushes the box into the shelf label-first.
fn label_up(x: f32, y: f32) -> Pose {
    Pose::from_parts(
        Vector::new(x, y, TABLE_TOP_Z + 0.019 + 0.001),
        Rotation::from_rotation_x(-std::f32::consts::FRAC_PI_2),
    )
}

#[test]
fn a_directly_placeable_object_needs_no_reorientation() {
    let cat = Catalogue::builtin();
    let scene = one_box(&cat, label_up(0.5, -0.3));
    let out =
        run_episode(&cat, &scene, 0, &mut RandomPlanner::default(), 0, Regime::Oracle, Realism::Ideal, None)
            .unwrap();
    assert!(!out.needs_reorientation, "{:?}", out.failure);
    assert!(out.success, "{:?} auc {:?} facing {:?}", out.failure, out.auc, out.facing_error_deg);
    assert!(out.auc.unwrap() > 0.9 && out.facing_error_deg.unwrap() < 20.0);
    assert!(out.planning_ms.is_some() && out.candidates_tried == 0);
}

#[test]
fn standing_upright_needs_a_reorientation_and_search_finds_one() {
    let cat = Catalogue::builtin();
    // Upright, the camera sees only the top: no top grasp goes into the shelf front-first.
    let upright = Pose::from_translation(Vector::new(0.5, -0.3, TABLE_TOP_Z + 0.0875 + 0.001));
    let scene = one_box(&cat, upright);
    let out =
        run_episode(&cat, &scene, 0, &mut SearchPlanner, 0, Regime::Oracle, Realism::Ideal, None).unwrap();
    assert!(out.needs_reorientation);
    assert!(out.success, "{:?}", out.failure);
    assert!(out.reorient_success && out.place_success);
    assert!(out.reorientation_pose.is_some() && out.settled_pose.is_some());
}

#[test]
fn an_unreachable_placement_fails_for_lack_of_ik() {
    let cat = Catalogue::builtin();
    let mut scene = one_box(&cat, label_up(0.5, -0.3));
    // A placement 1.3 m away, behind the shelf: beyond the arm's reach.
    scene.tasks[0].placement.translation = Vector::new(0.0, 1.3, 0.4);
    let out =
        run_episode(&cat, &scene, 0, &mut RandomPlanner::default(), 0, Regime::Oracle, Realism::Ideal, None)
            .unwrap();
    assert!(!out.success && !out.reorient_success);
    assert_eq!(out.failure, Some(Failure::NoIk));
}

#[test]
fn episodes_are_deterministic() {
    let cat = Catalogue::builtin();
    let scene = one_box(&cat, label_up(0.45, -0.35));
    let a =
        run_episode(&cat, &scene, 0, &mut RandomPlanner::default(), 3, Regime::Oracle, Realism::Ideal, None)
            .unwrap();
    let b =
        run_episode(&cat, &scene, 0, &mut RandomPlanner::default(), 3, Regime::Oracle, Realism::Ideal, None)
            .unwrap();
    assert_eq!(a.final_pose, b.final_pose);
    assert_eq!(a.failure, b.failure);
    assert_eq!(a.times.ik_calls, b.times.ik_calls);
}

#[test]
fn task_index_out_of_range_is_an_error() {
    let cat = Catalogue::builtin();
    let scene = one_box(&cat, label_up(0.5, -0.3));
    let err =
        run_episode(&cat, &scene, 3, &mut RandomPlanner::default(), 0, Regime::Oracle, Realism::Ideal, None)
            .unwrap_err();
    assert!(err.to_string().contains("task index 3 is out of range"), "{err}");
}

#[test]
fn a_scene_without_a_visible_target_has_no_task_to_run() {
    let cat = Catalogue::builtin();
    let mut scene = one_box(&cat, label_up(0.5, -0.3));
    scene.tasks.clear();
    let err = run_episode(&cat, &scene, 0, &mut SearchPlanner, 0, Regime::Oracle, Realism::Ideal, None)
        .unwrap_err();
    assert!(err.to_string().contains("scene 77 has 0 tasks"), "{err}");
}

#[test]
fn a_prefiltering_planner_skips_an_unreachable_candidate_with_ik_alone() {
    let cat = Catalogue::builtin();
    let upright = Pose::from_translation(Vector::new(0.5, -0.3, TABLE_TOP_Z + 0.0875 + 0.001));
    let scene = one_box(&cat, upright);
    // Lying 1.6 m out along x: beyond the arm's reach.
    let far = Pose::from_translation(Vector::new(1.6, -0.3, TABLE_TOP_Z + 0.0875 + 0.001));
    let run = |prefilter: bool| {
        let mut planner =
            GivenPlanner { name: "given", poses: vec![far], budget: 1, stages: None, note: None, prefilter };
        run_episode(&cat, &scene, 0, &mut planner, 0, Regime::Oracle, Realism::Ideal, None).unwrap()
    };
    let (checked, planned) = (run(true), run(false));
    for out in [&checked, &planned] {
        assert!(out.needs_reorientation && !out.success && out.candidates_tried == 1);
        assert!(out.reorientation_pose.is_none(), "nothing was executed");
    }
    // Rejected by the check, the candidate's failure is the IK's.
    assert_eq!(checked.failure, Some(Failure::NoIk));
    // The direct attempt costs both the same; the check then takes a few IK calls where
    // planning tries every pick grasp at 8 rotations.
    assert!(
        checked.times.ik_calls < planned.times.ik_calls,
        "{} IK calls with the check, {} without",
        checked.times.ik_calls,
        planned.times.ik_calls
    );
}

#[test]
fn a_pose_balanced_on_an_edge_is_foreseen_to_topple_and_a_flat_one_to_stay() {
    let cat = Catalogue::builtin();
    let model = cat.model(ObjectClass::SugarBox);
    let scene = one_box(&cat, Pose::from_translation(Vector::new(0.5, 0.0, TABLE_TOP_Z + 0.0875 + 0.001)));
    let resting = |rotation: Rotation| episode::candidates::resting_pose(model, [0.5, -0.4], rotation);
    let turn = |a: &Pose, b: &Pose| a.rotation.angle_between(b.rotation).to_degrees();
    // Lying on its back: stable.
    let flat = resting(Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
    let rest = predicted_rest(model, &others(&cat, &scene.objects, 0), &flat, None);
    assert!(turn(&flat, &rest) < 2.0, "turned {} deg", turn(&flat, &rest));
    assert!((rest.translation - flat.translation).length() < 0.01);
    // On an edge, 30 deg off lying flat: it falls over.
    let edge = resting(Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2 + 0.52));
    let rest = predicted_rest(model, &others(&cat, &scene.objects, 0), &edge, None);
    assert!(turn(&edge, &rest) > 20.0, "turned {} deg", turn(&edge, &rest));
    assert!((rest.rotation * Vector::Y).z.abs() > 0.99, "it ends flat on a face: {rest:?}");
}

#[test]
fn an_arm_standing_where_a_released_box_topples_changes_where_it_rests() {
    let cat = Catalogue::builtin();
    let model = cat.model(ObjectClass::SugarBox);
    let scene = one_box(&cat, Pose::from_translation(Vector::new(0.5, 0.0, TABLE_TOP_Z + 0.0875 + 0.001)));
    // On an edge, 30 deg off lying flat: alone it falls over onto a face.
    let edge = episode::candidates::resting_pose(
        model,
        [0.5, -0.4],
        Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2 + 0.52),
    );
    let alone = predicted_rest(model, &others(&cat, &scene.objects, 0), &edge, None);
    // The cup pointing down, 1 cm above where the fallen box's top face will be: the box
    // lands on it.
    let over = alone.translation + Vector::Z * 0.03;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let q = episode::motion::Motion::new().ik(over, -Vector::Z, &robot::panda::HOME, &mut rng).unwrap();
    let beside = predicted_rest(model, &others(&cat, &scene.objects, 0), &edge, Some(&q));
    let moved = (beside.translation - alone.translation).length();
    let turned = beside.rotation.angle_between(alone.rotation).to_degrees();
    assert!(moved > 0.01 || turned > 10.0, "the arm changed nothing: {moved} m, {turned} deg");
    // An arm far away changes nothing.
    let home = predicted_rest(model, &others(&cat, &scene.objects, 0), &edge, Some(&robot::panda::HOME));
    assert!((home.translation - alone.translation).length() < 1e-4, "{home:?} vs {alone:?}");
}

#[test]
fn the_foresights_drops_are_counted_and_timed() {
    let cat = Catalogue::builtin();
    let upright = Pose::from_translation(Vector::new(0.5, -0.3, TABLE_TOP_Z + 0.0875 + 0.001));
    let scene = one_box(&cat, upright);
    // Laid on its back where it stands: reachable, so the prefilter drops it to see where it
    // rests.
    let candidate = label_up(0.5, -0.3);
    let run = |prefilter: bool| {
        let mut planner = GivenPlanner {
            name: "given",
            poses: vec![candidate],
            budget: 1,
            stages: None,
            note: None,
            prefilter,
        };
        run_episode(&cat, &scene, 0, &mut planner, 0, Regime::Oracle, Realism::Ideal, None).unwrap()
    };
    let (checked, planned) = (run(true), run(false));
    assert!(checked.needs_reorientation && checked.candidates_tried == 1);
    assert!(checked.times.foresight_drops >= 1, "{:?}", checked.times);
    assert!(checked.times.foresight_ms > 0.0, "{:?}", checked.times);
    // Without the prefilter the oracle foresees nothing: it looks at the truth after a release.
    assert_eq!(planned.times.foresight_drops, 0, "{:?}", planned.times);
    assert_eq!(planned.times.foresight_ms, 0.0);
    let row = checked.to_json();
    assert_eq!(row["foresight_drops"], checked.times.foresight_drops);
}

#[test]
fn an_object_no_regrasp_serves_where_it_settled_is_reoriented_again_from_there() {
    // Scene 100's first task, random planner, episode seed 0 (found with `reorient eval
    // --planners random`, field "reorientations"): the first candidate executed leaves the box
    // where no place grasp reaches it. Picked up from where it lies, not from the pile, it is
    // put down at a later candidate and then placed.
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, 100).unwrap();
    let out =
        run_episode(&cat, &scene, 0, &mut RandomPlanner::default(), 0, Regime::Oracle, Realism::Ideal, None)
            .unwrap();
    assert!(out.needs_reorientation);
    assert_eq!(out.reorientations, 2, "{:?}", out.failure);
    assert!(out.success, "{:?}", out.failure);
    assert!(out.replanning_ms.is_some_and(|ms| ms > 0.0));
    // The oracle resets the scene after a failure instead: each reorientation starts from the
    // pile, and none is ever replanned from a settle.
    let search =
        run_episode(&cat, &scene, 0, &mut SearchPlanner, 0, Regime::Oracle, Realism::Ideal, None).unwrap();
    assert!(search.replanning_ms.is_none());
}

#[test]
fn an_object_still_rolling_after_the_release_is_regrasped_where_it_comes_to_rest() {
    // Scene 100025's third task, random planner, episode seed 0 (found by running episodes with
    // and without the regrasp's wait, `WorldPort::settle`): the pitcher released at the
    // reorientation pose is still moving when the release's 2 s end. A regrasp planned on where
    // it was then comes down where it no longer is (`suction_missed` without the wait).
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, 100025).unwrap();
    let out =
        run_episode(&cat, &scene, 2, &mut RandomPlanner::default(), 0, Regime::Oracle, Realism::Ideal, None)
            .unwrap();
    assert!(out.needs_reorientation);
    assert_eq!(out.reorientations, 1);
    assert!(out.success, "{:?}", out.failure);
}

#[test]
fn waiting_for_rest_ends_with_nothing_moving() {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, 104).unwrap();
    let mut exec = episode::execute::Executor::new(
        &cat,
        &scene.objects,
        &scene.shelf_objects,
        0,
        &world::sim::ScenePhysics::nominal(),
    )
    .unwrap();
    // The tuna fish can of this pile rolls off the table first (about 6 s).
    assert!(exec.wait_for_rest(10 * episode::execute::REST_WAIT_STEPS), "the pile never came to rest");
    let before = exec.pile_poses().unwrap();
    let release = episode::motion::Plan {
        segments: vec![episode::motion::Segment::Release],
        end: robot::panda::HOME,
        rough: Vec::new(),
    };
    exec.run(&release).unwrap();
    for (a, b) in before.iter().zip(exec.pile_poses().unwrap()) {
        assert!((a.pose.translation - b.pose.translation).length() < 1e-4, "{a:?} moved to {b:?}");
    }
}
