//! Perception's latency distribution before and after it reads the sentence, in one run.
//!
//! Over the tasks of the first test-range scenes (seeds from 900,000), each task's frame and
//! sentence goes, alternating, through
//! - `before`: heightmap, text encoder and scene-task network on the sentence as given, what
//!   perception did before it read sentences;
//! - `after`: the reading, then the same on the restated sentence (`Perceiver::perceive`);
//! - `after, full stage`: the perception stage as the perception process runs it, with the pose
//!   estimate and the presence checks (`Sight::see`), whether it accepts the task or not.
//!
//! Prints p50 / p99 / max of each. Run: `cargo bench --bench perception [-- SCENES]` (default
//! 40; one intra-op thread per ONNX Runtime session, `REORIENT_MODELS_DIR` as everywhere).

use std::time::Instant;

use planner::{Kind, LearnedPlanner};
use scene::Scene;
use world::{Catalogue, Shelf};

/// The test range's first seed (docs/evaluation.md, "Splits").
const SEED_BASE: u64 = 900_000;

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() -> anyhow::Result<()> {
    // `cargo bench` passes `--bench`; the first number is the scene count.
    let scenes = std::env::args().skip(1).find_map(|a| a.parse::<u64>().ok()).unwrap_or(40);
    let cat = Catalogue::builtin();
    let mut diff = LearnedPlanner::open(Kind::ReorientDiff { guided: true }, &models::env_models_dir(), 1)?;
    let (mut before, mut after, mut full) = (Vec::new(), Vec::new(), Vec::new());
    for seed in SEED_BASE..SEED_BASE + scenes {
        let scene = Scene::generate(&cat, seed)?;
        let Some(task) = scene.tasks.first() else { continue };
        let frame = scene.camera_frame(&cat);
        let shelf = Shelf::with_objects(&cat, &scene.shelf_objects);

        let t = Instant::now();
        let heights =
            vision::heightmap_from_depth(&frame.depth, &frame.camera, &vision::HeightmapGrid::pile())?;
        let p = diff.perceiver();
        let embedding = p.text.embed(&task.prompt)?;
        std::hint::black_box((heights, p.scene_task.run(&frame.rgb, &frame.depth, &embedding)?));
        before.push(t.elapsed().as_secs_f64() * 1e3);

        let t = Instant::now();
        std::hint::black_box(diff.perceiver().perceive(
            &frame.rgb,
            &frame.depth,
            &frame.camera,
            &task.prompt,
            &shelf,
            &cat,
        )?);
        after.push(t.elapsed().as_secs_f64() * 1e3);

        let t = Instant::now();
        std::hint::black_box(diff.sight.see(
            &frame.rgb,
            &frame.depth,
            &frame.camera,
            &task.prompt,
            &shelf,
            &cat,
        )?);
        full.push(t.elapsed().as_secs_f64() * 1e3);
    }
    println!(
        "perception over the first task of {scenes} test-range scenes (from seed {SEED_BASE}), one thread:\n"
    );
    println!("| perception | calls | p50 ms | p99 ms | max ms |");
    println!("|---|---|---|---|---|");
    for (name, mut ms) in [
        ("before: the sentence as given", before),
        ("after: read, then restated", after),
        ("after, full stage: with pose estimate and presence checks", full),
    ] {
        ms.sort_by(f64::total_cmp);
        if ms.is_empty() {
            println!("| {name} | 0 | - | - | - |");
            continue;
        }
        println!(
            "| {name} | {} | {:.1} | {:.1} | {:.1} |",
            ms.len(),
            quantile(&ms, 0.5),
            quantile(&ms, 0.99),
            ms[ms.len() - 1]
        );
    }
    Ok(())
}
