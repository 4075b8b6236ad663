//! Whole-episode CPU time (target <= 2 s): observation, grasps, planning, physics, metrics.
//!
//! - `episode/direct`: scene 2, task 1 (a direct pick-and-place) with the random planner.
//! - `episode/reorient`: scene 2, task 0 (needs a reorientation) with the search planner,
//!   measured against `episode/direct` in the same run.
//!
//! Both in the oracle regime: the episode's own cost, without perception's.
//!
//! Run: `cargo bench --bench episode` (single-threaded).

use criterion::{Criterion, criterion_group, criterion_main};
use episode::{RandomPlanner, Regime, SearchPlanner};
use scene::Scene;
use simworld::run_episode;
use world::{Catalogue, Realism};

fn episodes(c: &mut Criterion) {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, 2).expect("scene");
    let direct =
        run_episode(&cat, &scene, 1, &mut RandomPlanner::default(), 0, Regime::Oracle, Realism::Ideal, None)
            .expect("episode");
    let reorient = run_episode(&cat, &scene, 0, &mut SearchPlanner, 0, Regime::Oracle, Realism::Ideal, None)
        .expect("episode");
    // Benchmark what the names say, or nothing.
    assert!(!direct.needs_reorientation && direct.success, "scene 2 task 1 is no longer a direct success");
    assert!(
        reorient.needs_reorientation && reorient.success,
        "scene 2 task 0 no longer needs a reorientation"
    );
    let mut group = c.benchmark_group("episode");
    group.sample_size(10);
    group.bench_function("direct", |b| {
        b.iter(|| {
            run_episode(
                &cat,
                &scene,
                1,
                &mut RandomPlanner::default(),
                0,
                Regime::Oracle,
                Realism::Ideal,
                None,
            )
            .expect("episode")
        })
    });
    group.bench_function("reorient", |b| {
        b.iter(|| {
            run_episode(&cat, &scene, 0, &mut SearchPlanner, 0, Regime::Oracle, Realism::Ideal, None)
                .expect("episode")
        })
    });
    group.finish();
}

criterion_group!(benches, episodes);
criterion_main!(benches);
