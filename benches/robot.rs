//! Robot benchmarks: IK solves and RRT-Connect in a pile scene, each with a same-run baseline.
//!
//! - `ik/solve` (one suction IK from home to a random reachable target) against `ik/fk`
//!   (one forward-kinematics evaluation): the ratio is the cost of a solve in FK evaluations.
//! - `rrt/pile` (from 15 cm above the reorientation area to 3 cm above a pile object; table,
//!   shelf and pile as obstacles, 2.5 mm clearance at 5 mm resolution) against
//!   `rrt/table_only` (the same query with only the table and floor); `rrt/wall` is a query
//!   that needs the trees (pick points either side of a 30 cm wall). Each runs with the
//!   checker's clearance (`RobotChecker::in_world`, as the episode planner does); the `_boolean`
//!   variants run the same queries with a yes/no check at every sub-step, the baseline.
//! - `check/yes_no` and `check/clearance` (one collision check, and one clearance query as RRT
//!   edges use it, at configurations along the `rrt/pile` query's straight line, in the pile
//!   world) against `check/fk` (one forward-kinematics evaluation): their cost in FK
//!   evaluations.
//!
//! Run: `cargo bench --bench robot` (single-threaded).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use math::Vector;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use robot::{CollisionWorld, IkSolver, Joints, RobotChecker, RrtParams, SuctionTarget, panda, rrt_connect};
use scene::Scene;
use world::Catalogue;
use world::layout::{environment, table_and_floor};

fn ik(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let targets: Vec<SuctionTarget> = (0..256)
        .map(|_| {
            let q: Joints =
                std::array::from_fn(|i| rng.random_range(panda::LIMITS.min[i]..panda::LIMITS.max[i]));
            let tip = panda::tip_pose(&q);
            SuctionTarget { point: tip.translation, approach: tip.rotation * Vector::Z }
        })
        .collect();
    let solver = IkSolver::default();
    let mut group = c.benchmark_group("ik");
    let mut k = 0;
    group.bench_function("solve", |b| {
        b.iter(|| {
            k = (k + 1) % targets.len();
            black_box(solver.solve(&targets[k], &panda::HOME, &mut rng).ok())
        })
    });
    group.bench_function("fk", |b| b.iter(|| black_box(panda::tip_pose(black_box(&panda::HOME)))));
    group.finish();
}

/// Obstacles: the fixed environment (or just table and floor) plus every pile object's parts.
fn obstacles(cat: &Catalogue, scene: &Scene, with_pile: bool) -> CollisionWorld {
    let mut w = CollisionWorld::new();
    let statics = if with_pile { environment() } else { table_and_floor() };
    for p in statics {
        w.add(0, p.pose, p.shape);
    }
    if with_pile {
        for (i, o) in scene.objects.iter().enumerate() {
            for (pose, shape) in cat.model(o.class).parts_at(o.pose) {
                w.add(i as u32 + 1, pose, shape.clone());
            }
        }
    }
    w
}

fn rrt(c: &mut Criterion) {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, 1).expect("scene");
    let task = scene.task(0).expect("task");
    let target = scene.objects[task.target_index];
    let top = cat.model(target.class).world_aabb(target.pose);
    // From above the reorientation area (15 cm over the table) down to 3 cm above the target's
    // top, in among the pile, approaching straight down.
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut solve = |point: Vector| {
        IkSolver::default()
            .solve(&SuctionTarget { point, approach: -Vector::Z }, &panda::HOME, &mut rng)
            .expect("IK")
    };
    let start = solve(Vector::new(0.5, -0.4, 0.175));
    let goal = solve(Vector::new(target.pose.translation.x, target.pose.translation.y, top.maxs.z + 0.03));
    let checker = RobotChecker::new().with_margin(0.0025);
    let resolution = panda::edge_resolution(0.005);
    let params = RrtParams::default();
    let mut group = c.benchmark_group("rrt");
    for (name, with_pile) in [("pile", true), ("table_only", false)] {
        let world = obstacles(&cat, &scene, with_pile);
        // A benchmark of a failing query would measure nothing: check the query once first.
        let valid = |q: &Joints| checker.check(q, &world, None).is_ok();
        let path = rrt_connect(&start, &goal, valid, &panda::LIMITS, &resolution, &params, &mut rng)
            .unwrap_or_else(|e| {
                panic!(
                    "rrt/{name}: {e}; start {:?}, goal {:?}",
                    checker.check(&start, &world, None),
                    checker.check(&goal, &world, None)
                )
            });
        eprintln!(
            "rrt/{name}: {} waypoints, {} iterations, {} checks",
            path.waypoints.len(),
            path.iterations,
            path.checks
        );
        let mut seed = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                seed += 1;
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let valid = checker.in_world(&world, None);
                black_box(
                    rrt_connect(&start, &goal, valid, &panda::LIMITS, &resolution, &params, &mut rng).ok(),
                )
            })
        });
        if with_pile {
            let mut seed = 0;
            group.bench_function(format!("{name}_boolean"), |b| {
                b.iter(|| {
                    seed += 1;
                    let mut rng = ChaCha8Rng::seed_from_u64(seed);
                    let valid = |q: &Joints| checker.check(q, &world, None).is_ok();
                    black_box(
                        rrt_connect(&start, &goal, valid, &panda::LIMITS, &resolution, &params, &mut rng)
                            .ok(),
                    )
                })
            });
        }
    }
    // A query that needs the trees: two pick points on either side of a 30 cm wall.
    let mut wall = CollisionWorld::new();
    for p in table_and_floor() {
        wall.add(0, p.pose, p.shape);
    }
    wall.add(
        1,
        math::Pose::from_translation(Vector::new(0.5, 0.0, 0.175)),
        parry3d::shape::SharedShape::cuboid(0.15, 0.01, 0.15),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut solve = |y: f32| {
        let t = SuctionTarget { point: Vector::new(0.5, y, 0.08), approach: -Vector::Z };
        IkSolver::default().solve(&t, &panda::HOME, &mut rng).expect("IK")
    };
    let (a, b) = (solve(-0.15), solve(0.15));
    let mut seed = 0;
    group.bench_function("wall", |bench| {
        bench.iter(|| {
            seed += 1;
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let valid = checker.in_world(&wall, None);
            black_box(rrt_connect(&a, &b, valid, &panda::LIMITS, &resolution, &params, &mut rng).ok())
        })
    });
    let mut seed = 0;
    group.bench_function("wall_boolean", |bench| {
        bench.iter(|| {
            seed += 1;
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let valid = |q: &Joints| checker.check(q, &wall, None).is_ok();
            black_box(rrt_connect(&a, &b, valid, &panda::LIMITS, &resolution, &params, &mut rng).ok())
        })
    });
    group.finish();
}

fn check(c: &mut Criterion) {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, 1).expect("scene");
    let world = obstacles(&cat, &scene, true);
    let target = scene.objects[scene.task(0).expect("task").target_index];
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut solve = |point: Vector| {
        IkSolver::default()
            .solve(&SuctionTarget { point, approach: -Vector::Z }, &panda::HOME, &mut rng)
            .expect("IK")
    };
    let (a, b) = (solve(Vector::new(0.5, -0.4, 0.175)), solve(target.pose.translation + Vector::Z * 0.12));
    let configs: Vec<Joints> =
        (0..64).map(|k| std::array::from_fn(|i| a[i] + (b[i] - a[i]) * k as f32 / 63.0)).collect();
    let checker = RobotChecker::new().with_margin(0.0025);
    let free = configs.iter().filter(|q| checker.check(q, &world, None).is_ok()).count();
    eprintln!("check: {free} of {} configurations free", configs.len());
    let mut group = c.benchmark_group("check");
    let mut k = 0;
    group.bench_function("yes_no", |bench| {
        bench.iter(|| {
            k = (k + 1) % configs.len();
            black_box(checker.check(&configs[k], &world, None).is_ok())
        })
    });
    group.bench_function("clearance", |bench| {
        bench.iter(|| {
            k = (k + 1) % configs.len();
            black_box(checker.clearance(&configs[k], &world, None, robot::collision::CLEARANCE_LIMIT))
        })
    });
    group.bench_function("fk", |bench| {
        bench.iter(|| {
            k = (k + 1) % configs.len();
            black_box(panda::tip_pose(black_box(&configs[k])))
        })
    });
    group.finish();
}

criterion_group!(benches, ik, rrt, check);
criterion_main!(benches);
