//! The learned planners' stages on one task.
//!
//! - `planner/reading`: the sentence read by the text encoder against the grounding lexicon.
//! - `planner/perception_unread`: heightmap, text encoder and scene-task network on the
//!   sentence as given, what perception cost before it read the sentence first.
//! - `planner/perception`: the reading, then heightmap, text encoder, scene-task network on the
//!   restated sentence (one frame + sentence).
//! - `planner/prepare`: perception + pose estimate + grasps + the two heightmap encodings.
//! - `planner/sample_guided`: 40 poses, K = 20, classifier-free + feasibility guidance, ranked.
//! - `planner/sample_unguided`: the same without feasibility guidance.
//! - `planner/m1m2_grid`: ReorientBot's 80 x 512 candidate grid scored with M1 and M2 and
//!   ranked.
//! - `planner/reorientbot`: ReorientBot's two stages with its own networks: the footprint-clear
//!   grid x 32 place grasps (stage 1), then 32 pick grasps x at most 1000 poses (stage 2).
//!
//! Run: `cargo bench --bench planner` (needs the ONNX Runtime library: `scripts/setup-ort`);
//! `REORIENT_BENCH_THREADS=2` gives every ONNX Runtime session two intra-op threads;
//! `REORIENT_MODELS_DIR=DIR` benches another models directory.

use criterion::{Criterion, criterion_group, criterion_main};
use episode::StageTimes;
use planner::{Kind, LearnedPlanner};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scene::Scene;
use world::{Catalogue, Shelf};

/// The demo scene (README's main job): task 0 needs a reorientation and perception accepts it.
/// (A training scene; for timing that does not matter.)
const SEED: u64 = 3;

fn stages(c: &mut Criterion) {
    let cat = Catalogue::builtin();
    let dir = models::env_models_dir();
    let scene = Scene::generate(&cat, SEED).expect("scene");
    let task = &scene.tasks[0];
    let frame = scene.camera_frame(&cat);
    // REORIENT_BENCH_THREADS: intra-op threads per ONNX Runtime session (default 1; the machine
    // has 2 cores).
    let threads = std::env::var("REORIENT_BENCH_THREADS").ok().and_then(|t| t.parse().ok()).unwrap_or(1);
    let mut diff = LearnedPlanner::open(Kind::ReorientDiff { guided: true }, &dir, threads).expect("models");
    let mut plain =
        LearnedPlanner::open(Kind::ReorientDiff { guided: false }, &dir, threads).expect("models");
    let mut grid = LearnedPlanner::open(Kind::M1M2Grid, &dir, threads).expect("models");
    let mut bot = LearnedPlanner::open(Kind::ReorientBot, &dir, threads).expect("models");
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let prep = diff
        .prepare(&cat, &frame, &task.prompt, &scene.shelf_objects, None, &mut rng, &mut StageTimes::default())
        .expect("perception accepts the task");
    let bot_prep = bot
        .prepare(&cat, &frame, &task.prompt, &scene.shelf_objects, None, &mut rng, &mut StageTimes::default())
        .expect("perception accepts the task");
    let others: Vec<_> =
        episode::belief::others(&cat, &scene.objects, task.target_index).iter().map(|o| o.aabb).collect();
    let frame = scene.camera_frame(&cat);
    let shelf = Shelf::with_objects(&cat, &scene.shelf_objects);

    let mut group = c.benchmark_group("planner");
    group.sample_size(20);
    group.bench_function("reading", |b| b.iter(|| diff.perceiver().read(&task.prompt).expect("reads")));
    group.bench_function("perception_unread", |b| {
        b.iter(|| {
            let heights =
                vision::heightmap_from_depth(&frame.depth, &frame.camera, &vision::HeightmapGrid::pile())
                    .expect("heightmap");
            let p = diff.perceiver();
            let embedding = p.text.embed(&task.prompt).expect("embeds");
            (heights, p.scene_task.run(&frame.rgb, &frame.depth, &embedding).expect("runs"))
        })
    });
    group.bench_function("perception", |b| {
        b.iter(|| {
            diff.perceiver()
                .perceive(&frame.rgb, &frame.depth, &frame.camera, &task.prompt, &shelf, &cat)
                .expect("perceives")
        })
    });
    group.bench_function("prepare", |b| {
        b.iter(|| {
            diff.prepare(
                &cat,
                &frame,
                &task.prompt,
                &scene.shelf_objects,
                None,
                &mut ChaCha8Rng::seed_from_u64(0),
                &mut StageTimes::default(),
            )
            .expect("ok")
        })
    });
    group.bench_function("sample_guided", |b| {
        b.iter(|| diff.rank(&prep, &cat, &[], &mut ChaCha8Rng::seed_from_u64(1)).expect("samples"))
    });
    group.bench_function("sample_unguided", |b| {
        b.iter(|| plain.rank(&prep, &cat, &[], &mut ChaCha8Rng::seed_from_u64(1)).expect("samples"))
    });
    group.sample_size(10);
    group.bench_function("m1m2_grid", |b| {
        b.iter(|| grid.rank(&prep, &cat, &[], &mut ChaCha8Rng::seed_from_u64(1)).expect("scores"))
    });
    group.bench_function("reorientbot", |b| {
        b.iter(|| bot.rank(&bot_prep, &cat, &others, &mut ChaCha8Rng::seed_from_u64(1)).expect("two stages"))
    });
    group.finish();
}

criterion_group!(benches, stages);
criterion_main!(benches);
