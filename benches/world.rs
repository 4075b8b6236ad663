//! World benchmarks: camera render, pile generation, settling after a release.
//!
//! Each figure comes with a baseline measured in the same run, so that ratios survive a noisy,
//! shared machine:
//! - `render/frame` (our renderer: per-part screen rectangles, closed-form casts) against
//!   `render/naive_parry` (every pixel cast against every part with parry's own ray casts).
//! - `settle/1s_in_pile` (one simulated second after releasing an object beside a pile) against
//!   `settle/1s_alone` (the same release on an empty table).
//! - `pile/generate` (one pile, ReorientBot's procedure) and `scene/generate` (pile attempts,
//!   visibility, shelf and tasks) have no natural baseline; they are reported in seconds.
//!
//! Run: `cargo bench --bench world` (single-threaded throughout).

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use math::{Pose, Rotation, Vector};
use parry3d::query::Ray;
use scene::Scene;
use scene::pile::generate_pile;
use world::layout::{TABLE_TOP_Z, environment, pile_camera};
use world::render::{SEGMENT_BACKGROUND, segment_of_pile_object};
use world::seed::{Stream, rng_for};
use world::{Catalogue, ObjectClass, RgbdFrame, Simulation};

const SEED: u64 = 1;

fn render(c: &mut Criterion) {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, SEED).expect("scene");
    let renderer = scene.renderer(&cat);
    let camera = pile_camera();
    let mut frame = RgbdFrame::new(camera);
    let mut group = c.benchmark_group("render");
    group.bench_function("frame", |b| {
        b.iter(|| renderer.render_into(&camera, frame.as_mut()).expect("render"))
    });
    // Baseline: what a straightforward parry renderer does, one world ray per pixel against
    // every part of every object (depth and segment only).
    let parts: Vec<_> = scene
        .objects
        .iter()
        .enumerate()
        .flat_map(|(i, o)| {
            cat.model(o.class).parts_at(o.pose).map(move |(p, s)| (p, s.clone(), segment_of_pile_object(i)))
        })
        .chain(environment().into_iter().map(|p| (p.pose, p.shape, SEGMENT_BACKGROUND)))
        .collect();
    group.bench_function("naive_parry", |b| {
        b.iter(|| {
            let mut hits = 0usize;
            for v in 0..camera.intrinsics.height {
                for u in 0..camera.intrinsics.width {
                    let origin = camera.camera_to_world.translation;
                    let ray = Ray::new(origin, (camera.unproject(u, v, 1.0) - origin).normalize());
                    let mut best = (f32::MAX, SEGMENT_BACKGROUND);
                    for (pose, shape, seg) in &parts {
                        if let Some(t) = shape.cast_ray(pose, &ray, best.0, true) {
                            best = (t, *seg);
                        }
                    }
                    hits += best.1 as usize;
                }
            }
            black_box(hits)
        })
    });
    group.finish();
}

fn piles(c: &mut Criterion) {
    let cat = Catalogue::builtin();
    let mut group = c.benchmark_group("pile");
    group.sample_size(10);
    group.bench_function("generate", |b| {
        b.iter(|| generate_pile(&cat, &mut rng_for(SEED, Stream::Pile, 0)).expect("pile"))
    });
    group.finish();
    let mut group = c.benchmark_group("scene");
    group.sample_size(10);
    group.bench_function("generate", |b| b.iter(|| Scene::generate(&cat, SEED).expect("scene")));
    group.finish();
}

/// A simulation of the scene's pile (or an empty table) with a sugar box released 10 cm above
/// the reorientation area, tilted so that it tips over.
fn release(cat: &Catalogue, scene: Option<&Scene>) -> Simulation {
    let mut sim = Simulation::new();
    sim.add_static(&environment());
    for o in scene.map(|s| s.objects.as_slice()).unwrap_or_default() {
        sim.add_object(cat.model(o.class), o.pose).expect("pile object");
    }
    let pose = Pose::from_parts(Vector::new(0.5, -0.35, TABLE_TOP_Z + 0.2), Rotation::from_rotation_x(0.4));
    sim.add_object(cat.model(ObjectClass::SugarBox), pose).expect("released object");
    sim
}

fn settle(c: &mut Criterion) {
    let cat = Catalogue::builtin();
    let scene = Scene::generate(&cat, SEED).expect("scene");
    let mut group = c.benchmark_group("settle");
    // One iteration = one simulated second (240 steps): the time per iteration is the CPU cost
    // per simulated second.
    let one_second = |mut sim: Simulation| {
        for _ in 0..240 {
            sim.step();
        }
        sim
    };
    group.bench_function("1s_in_pile", |b| {
        b.iter_batched(|| release(&cat, Some(&scene)), one_second, BatchSize::LargeInput)
    });
    group.bench_function("1s_alone", |b| {
        b.iter_batched(|| release(&cat, None), one_second, BatchSize::LargeInput)
    });
    group.finish();
}

criterion_group!(benches, render, piles, settle);
criterion_main!(benches);
