//! Motion planning with the real arm model: paths around obstacles stay collision-free.

use math::{Pose, Vector};
use parry3d::shape::SharedShape;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use robot::rrt::edge_is_valid;
use robot::{CollisionWorld, IkSolver, RobotChecker, RrtParams, SuctionTarget, panda, rrt_connect};

/// Table top at z = 0.025 and a 30 cm-tall wall between two pick points.
fn scene() -> CollisionWorld {
    let mut w = CollisionWorld::new();
    w.add(1, Pose::from_translation(Vector::new(0.55, 0.0, 0.0125)), SharedShape::cuboid(0.4, 0.6, 0.0125));
    w.add(2, Pose::from_translation(Vector::new(0.5, 0.0, 0.175)), SharedShape::cuboid(0.15, 0.01, 0.15));
    w
}

#[test]
fn rrt_paths_are_collision_free_at_2mm() {
    let world = scene();
    let checker = RobotChecker::new();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let ik = IkSolver::default();
    let solve = |y: f32, rng: &mut ChaCha8Rng| {
        let t = SuctionTarget { point: Vector::new(0.5, y, 0.08), approach: -Vector::Z };
        ik.solve(&t, &panda::HOME, rng).unwrap()
    };
    let start = solve(-0.15, &mut rng);
    let goal = solve(0.15, &mut rng);
    // Plan with 2.5 mm clearance at a 5 mm resolution; re-check with none at 2 mm.
    let planning = RobotChecker::new().with_margin(0.0025);
    let mut plan_valid = |q: &robot::Joints| planning.check(q, &world, None).is_ok();
    let mut valid = |q: &robot::Joints| checker.check(q, &world, None).is_ok();
    assert!(plan_valid(&start) && plan_valid(&goal));
    // The straight joint-space edge goes through the wall.
    assert!(!edge_is_valid(&start, &goal, &mut valid, &panda::edge_resolution(0.002)));
    for seed in 0..5 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let path = rrt_connect(
            &start,
            &goal,
            &mut plan_valid,
            &panda::LIMITS,
            &panda::edge_resolution(0.005),
            &RrtParams::default(),
            &mut rng,
        )
        .unwrap();
        let fine = panda::edge_resolution(0.002);
        for pair in path.waypoints.windows(2) {
            assert!(edge_is_valid(&pair[0], &pair[1], &mut valid, &fine), "seed {seed}");
        }
    }
}
