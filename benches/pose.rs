//! Pose estimation benchmarks: one target's 6-DoF pose from a 320 x 240 RGB-D frame and its
//! mask.
//!
//! - `pose/estimate/{pitcher,cracker_box}`: the default [`pose::Estimator`] on the task-0 target
//!   of scenes 1 (a pitcher lying on its side, 4,640 masked pixels) and 4 (a cracker box,
//!   5,040), the model template built inside the call as `estimate` does;
//! - `pose/single_hypothesis/…`: the same-run baseline, the coarsest grid (4 yaw steps) and
//!   one refined hypothesis: the frame's fixed costs (observation, template, placements, 6
//!   quick fits, one refinement, one rendering per symmetric variant, polish);
//! - `pose/template/…`: building the model template alone (what a caller saves by keeping it).
//!
//! Run: `cargo bench --bench pose` (on every core: the estimator shares its hypotheses among them).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use pose::Estimator;
use scene::Scene;
use vision::CameraModel;
use world::layout::pile_camera;
use world::render::segment_of_pile_object;
use world::{Catalogue, ObjectModel};

struct Frame {
    name: &'static str,
    model: ObjectModel,
    rgb: Vec<u8>,
    depth: Vec<f32>,
    mask: Vec<bool>,
}

fn frame(cat: &Catalogue, seed: u64, name: &'static str) -> Frame {
    let scene = Scene::generate(cat, seed).expect("scene");
    let target = scene.task(0).expect("task").target_index;
    let rendered = scene.camera_frame(cat);
    let segment = segment_of_pile_object(target);
    let mask = rendered.segmentation.iter().map(|&s| s == segment).collect();
    let model = cat.model(scene.objects[target].class).clone();
    assert!(model.class.ycb_id().contains(name), "{} is not a {name}", model.class);
    Frame { name, model, rgb: rendered.rgb, depth: rendered.depth, mask }
}

fn estimate(c: &mut Criterion) {
    let cat = Catalogue::builtin();
    let camera: CameraModel = pile_camera();
    let frames = [frame(&cat, 1, "pitcher"), frame(&cat, 4, "cracker_box")];
    let full = Estimator::new();
    let single = Estimator::new().yaw_steps(4).hypotheses(1);
    let mut group = c.benchmark_group("pose");
    for f in &frames {
        let run = |e: &Estimator| e.estimate(&f.model, &f.rgb, &f.depth, &f.mask, &camera).expect("estimate");
        group.bench_function(format!("estimate/{}", f.name), |b| b.iter(|| black_box(run(&full))));
        group.bench_function(format!("single_hypothesis/{}", f.name), |b| b.iter(|| black_box(run(&single))));
        group.bench_function(format!("template/{}", f.name), |b| {
            b.iter(|| black_box(full.template(&f.model)))
        });
    }
    group.finish();
}

criterion_group!(benches, estimate);
criterion_main!(benches);
