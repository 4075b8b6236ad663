//! Motion planning of the episode's steps on constructed piles.

use math::{Pose, Rotation, Vector};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use robot::panda;
use world::layout::TABLE_TOP_Z;
use world::{Catalogue, ObjectClass, PlacedObject};

use episode::Failure;
use episode::motion::{LIFT, Motion};
use episode::scene_world::{PILE_BASE, attached, collision_world};

/// A sugar box lying flat along y on the table: its rotation, its pose, and the cup's tip frame
/// on its free (-y) end, from above.
fn lying_box() -> (Rotation, Pose, Pose) {
    let flat = Rotation::from_rotation_x(-std::f32::consts::FRAC_PI_2);
    let target = Pose::from_parts(Vector::new(0.5, 0.0, TABLE_TOP_Z + 0.019), flat);
    let tip = Pose::from_parts(
        Vector::new(0.5, -0.05, TABLE_TOP_Z + 0.038),
        Rotation::from_rotation_x(std::f32::consts::PI),
    );
    (flat, target, tip)
}

#[test]
fn a_neighbour_resting_on_the_target_does_not_stop_the_lift_but_the_arm_is_still_checked() {
    let cat = Catalogue::builtin();
    let class = ObjectClass::SugarBox;
    let model = cat.model(class);
    // The target lies flat along y (0.038 m thick); a second box lies across its +y end, on it.
    let (flat, target, tip) = lying_box();
    let across = Pose::from_parts(
        Vector::new(0.5, 0.08, TABLE_TOP_Z + 0.038 + 0.019),
        Rotation::from_rotation_z(std::f32::consts::FRAC_PI_2) * flat,
    );
    let pile = [PlacedObject { class, pose: target }, PlacedObject { class, pose: across }];
    let world = collision_world(&cat, &pile, &[]);
    let mut without = world.clone();
    without.remove(PILE_BASE);
    let mut motion = Motion::new();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (plan, _) = motion
        .plan_pick(&panda::HOME, &tip, model, &target, &world, &without, &mut rng)
        .expect("the lift may push the box lying on the target");
    let lifted = panda::tip_pose(&plan.end).translation;
    assert!((lifted - (tip.translation + Vector::Z * LIFT)).length() < 0.005, "{lifted:?}");

    // Checked against the pile too, the same lift is refused at its first step: the test above
    // has something to pass.
    let q_grasp = motion.ik_pose(&tip, &panda::HOME, &mut rng).unwrap();
    let held = attached(model, &target, &tip);
    let up = tip.translation + Vector::Z * LIFT;
    assert_eq!(motion.line(&q_grasp, &tip, up, &without, Some(&held), &mut rng), Err(Failure::Collision));

    // The arm is still checked against the pile: with the other box standing on the cup's
    // spot, the approach collides.
    let blocking =
        Pose::from_parts(Vector::new(0.5, -0.05, TABLE_TOP_Z + 0.038 + 0.0875 + 0.002), Rotation::IDENTITY);
    let pile = [PlacedObject { class, pose: target }, PlacedObject { class, pose: blocking }];
    let world = collision_world(&cat, &pile, &[]);
    let mut without = world.clone();
    without.remove(PILE_BASE);
    let blocked = motion.plan_pick(&panda::HOME, &tip, model, &target, &world, &without, &mut rng);
    assert!(matches!(blocked, Err(Failure::Collision)), "{:?}", blocked.map(|_| ()));
}

#[test]
fn a_deferred_free_motion_is_marked_rough_until_shortcut() {
    let cat = Catalogue::builtin();
    let class = ObjectClass::SugarBox;
    let model = cat.model(class);
    let (_, target, tip) = lying_box();
    let world = collision_world(&cat, &[PlacedObject { class, pose: target }], &[]);
    let mut without = world.clone();
    without.remove(PILE_BASE);
    let path_of = |plan: &episode::motion::Plan| match &plan.segments[0] {
        episode::motion::Segment::Path(p) => p.clone(),
        other => panic!("segment 0 is {other:?}"),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (eager, _) =
        Motion::new().plan_pick(&panda::HOME, &tip, model, &target, &world, &without, &mut rng).unwrap();
    assert!(eager.rough.is_empty());

    let mut motion = Motion::new();
    motion.defer_shortcuts(true);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut plan, _) =
        motion.plan_pick(&panda::HOME, &tip, model, &target, &world, &without, &mut rng).unwrap();
    assert_eq!(plan.rough, vec![0]);
    let rough = path_of(&plan);
    motion.shortcut(&mut plan, &world, None, &mut rng);
    assert!(plan.rough.is_empty());
    let smooth = path_of(&plan);
    assert_eq!((smooth.first(), smooth.last()), (rough.first(), rough.last()));
    assert!(robot::rrt::path_length(&smooth) <= robot::rrt::path_length(&rough) + 1e-6);
    assert_eq!(plan.end, eager.end, "the same step, only its free motion smoothed later");
}
