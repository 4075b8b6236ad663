//! The perception stage part by part, under criterion, so that a regression names its part:
//! - `perception/read`: the sentence read (its spans embedded, half on each core's encoder,
//!   matched to the lexicon), the encoder's memo emptied first; `perception/read_one_encoder`:
//!   the same on one encoder; `perception/read_warm`: the same with every span remembered;
//! - `perception/text_encoder`: the restated sentence's embedding, as the network is asked it
//!   (memo emptied first);
//! - `perception/scene_task`: the scene-task network on the frame and that embedding;
//! - `perception/heightmap`: the pile's heightmap from the depth image;
//! - `perception/pose_estimate`: the target's pose on the network's mask (`estimate_target`);
//! - `perception/presence_check`: every other catalogue model fitted to that mask
//!   (`better_model`), on the first validation scene whose estimate is not a clear fit.
//!
//! The frames are the realistic world's first camera frames of validation scenes (from seed
//! 100,000). Run: `cargo bench --bench perception_parts` (one intra-op thread per model).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use planner::{Kind, LearnedPlanner, Perceived, better_model, estimate_target};
use scene::{Conditions, Scene};
use world::render::RgbdFrame;
use world::{Catalogue, Realism, Shelf};

/// The validation range's first seed (docs/evaluation.md, "Splits").
const SEED_BASE: u64 = 100_000;

/// A task's frame (without its segmentation, what the robot is given), sentence and shelf.
struct Case {
    frame: RgbdFrame,
    prompt: String,
    shelf: Shelf,
}

fn case(cat: &Catalogue, seed: u64) -> Option<Case> {
    let scene = Scene::generate(cat, seed).expect("validation scene");
    let task = scene.tasks.first()?;
    let conditions = Conditions::draw(Realism::Realistic, cat, &scene, 0, 0).expect("conditions");
    let frame = conditions.camera_frame(cat, &scene).without_segmentation();
    Some(Case { frame, prompt: task.prompt.clone(), shelf: Shelf::with_objects(cat, &scene.shelf_objects) })
}

fn parts(c: &mut Criterion) {
    let cat = Catalogue::builtin();
    let mut diff = LearnedPlanner::open(Kind::ReorientDiff { guided: true }, &models::env_models_dir(), 1)
        .expect("models");
    let first = case(&cat, SEED_BASE).expect("a task");
    // The first scene whose target's estimate leaves the presence check to decide.
    let contested = (SEED_BASE..SEED_BASE + 200)
        .filter_map(|s| case(&cat, s))
        .find(|k| {
            diff.sight.see(&k.frame.rgb, &k.frame.depth, &k.frame.camera, &k.prompt, &k.shelf, &cat).is_ok()
                && diff.sight.laps().iter().any(|(p, _)| p.starts_with("presence check"))
        })
        .expect("a contested validation scene");
    let f = &first.frame;
    let mut group = c.benchmark_group("perception");
    group.sample_size(20);
    // Cold: the encoder's memo emptied before each call, every span encoded; warm: every span
    // seen before, as a running process mostly finds them.
    group.bench_function("read", |b| {
        b.iter(|| {
            diff.sight.perceiver.text.forget();
            black_box(diff.sight.perceiver.read(&first.prompt).expect("read"))
        })
    });
    // The same, the spans on one encoder: the twin kept from the warm-up set aside.
    let twin = diff.sight.perceiver.text.take_twin().expect("the warm-up's encoder is kept as the twin");
    group.bench_function("read_one_encoder", |b| {
        b.iter(|| {
            diff.sight.perceiver.text.forget();
            black_box(diff.sight.perceiver.read(&first.prompt).expect("read"))
        })
    });
    diff.sight.perceiver.text.set_twin(twin);
    group.bench_function("read_warm", |b| {
        b.iter(|| black_box(diff.sight.perceiver.read(&first.prompt).expect("read")))
    });
    let reading = diff.sight.perceiver.read(&first.prompt).expect("read");
    let asked = reading.restated().unwrap_or_else(|| first.prompt.clone());
    group.bench_function("text_encoder", |b| {
        b.iter(|| {
            diff.sight.perceiver.text.forget();
            black_box(diff.sight.perceiver.text.embed(&asked).expect("embed"))
        })
    });
    let embedding = diff.sight.perceiver.text.embed(&asked).expect("embed");
    group.bench_function("scene_task", |b| {
        b.iter(|| {
            black_box(diff.sight.perceiver.scene_task.run(&f.rgb, &f.depth, &embedding).expect("network"))
        })
    });
    group.bench_function("heightmap", |b| {
        b.iter(|| {
            black_box(
                vision::heightmap_from_depth(&f.depth, &f.camera, &vision::HeightmapGrid::pile())
                    .expect("heightmap"),
            )
        })
    });
    let perceive = |diff: &mut LearnedPlanner, k: &Case| -> Perceived {
        let f = &k.frame;
        diff.sight
            .perceiver
            .perceive(&f.rgb, &f.depth, &f.camera, &k.prompt, &k.shelf, &cat)
            .expect("perceive")
    };
    let perceived = perceive(&mut diff, &first);
    let class = perceived.target.expect("the first scene's target is perceived");
    let estimator = pose::Estimator::new();
    group.bench_function("pose_estimate", |b| {
        b.iter(|| {
            let mut p = perceived.clone();
            black_box(estimate_target(&estimator, cat.model(class), &f.rgb, &f.depth, &f.camera, &mut p))
        })
    });
    let mut p = perceive(&mut diff, &contested);
    let class = p.target.expect("the contested scene's target is perceived");
    let g = &contested.frame;
    let fit =
        estimate_target(&estimator, cat.model(class), &g.rgb, &g.depth, &g.camera, &mut p).expect("estimate");
    group.bench_function("presence_check", |b| {
        b.iter(|| {
            black_box(better_model(
                &estimator,
                class,
                &fit,
                (&p.mask, &p.mask_logits),
                &g.rgb,
                &g.depth,
                &g.camera,
                &cat,
            ))
        })
    });
    group.finish();
}

criterion_group!(benches, parts);
criterion_main!(benches);
