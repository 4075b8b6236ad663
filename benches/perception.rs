//! The perception stage's latency distribution (`Sight::see`, what the perception process runs
//! on every frame: the sentence read, the scene-task network, the target's pose estimate and the
//! presence checks) over the first task of validation scenes, on the realistic world's first
//! camera frame (noise, calibration error, the pile at rest in the episode's physics).
//!
//! Prints p50 / p99 / max of the stage and of each of its parts, so a regression names its part.
//! Run: `cargo bench --bench perception [-- SCENES] [--per-scene]` (default 60; `--per-scene`
//! prints each scene's time and parts before the table, to find the slow ones; one ONNX Runtime intra-op
//! thread per model, `REORIENT_MODELS_DIR` as everywhere). The parts one by one, under
//! criterion: `cargo bench --bench perception_parts`.

use std::time::Instant;

use planner::{Kind, LearnedPlanner};
use scene::{Conditions, Scene};
use world::{Catalogue, Realism, Shelf};

/// The validation range's first seed (docs/evaluation.md, "Splits").
const SEED_BASE: u64 = 100_000;

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() -> anyhow::Result<()> {
    // `cargo bench` passes `--bench`; the first number is the scene count.
    let scenes = std::env::args().skip(1).find_map(|a| a.parse::<u64>().ok()).unwrap_or(60);
    let per_scene = std::env::args().any(|a| a == "--per-scene");
    let cat = Catalogue::builtin();
    let mut diff =
        LearnedPlanner::open(Kind::ReorientDiff { guided: true }, &models::env_models_dir(), threads())?;
    let mut stage = Vec::new();
    let mut parts: Vec<(&'static str, Vec<f64>)> = Vec::new();
    // The frames first, so that a profile of the run is the stage's.
    let bar = indicatif::ProgressBar::new(scenes).with_message("frames");
    let mut frames = Vec::new();
    for seed in SEED_BASE..SEED_BASE + scenes {
        bar.inc(1);
        let scene = Scene::generate(&cat, seed)?;
        let Some(task) = scene.tasks.first() else { continue };
        let conditions = Conditions::draw(Realism::Realistic, &cat, &scene, 0, 0)?;
        let frame = conditions.camera_frame(&cat, &scene).without_segmentation();
        frames.push((frame, task.prompt.clone(), Shelf::with_objects(&cat, &scene.shelf_objects)));
    }
    bar.finish_and_clear();
    for (i, (frame, prompt, shelf)) in frames.iter().enumerate() {
        let t = Instant::now();
        std::hint::black_box(diff.sight.see(&frame.rgb, &frame.depth, &frame.camera, prompt, shelf, &cat)?);
        stage.push(t.elapsed().as_secs_f64() * 1e3);
        if per_scene {
            let laps: Vec<String> = diff.sight.laps().iter().map(|(p, ms)| format!("{p} {ms:.1}")).collect();
            println!("scene {i:>2}: {:>6.1} ms | {} | {prompt}", stage[stage.len() - 1], laps.join(", "));
        }
        for (part, ms) in diff.sight.laps() {
            match parts.iter_mut().find(|(p, _)| p == part) {
                Some((_, all)) => all.push(*ms),
                None => parts.push((part, vec![*ms])),
            }
        }
    }
    println!(
        "perception stage over the first task of {scenes} validation scenes (from seed {SEED_BASE}), realistic world, one thread:\n"
    );
    println!("| part | calls | p50 ms | p99 ms | max ms | total ms |");
    println!("|---|---|---|---|---|---|");
    for (name, mut ms) in std::iter::once(("Sight::see, the stage", stage)).chain(parts) {
        ms.sort_by(f64::total_cmp);
        if ms.is_empty() {
            println!("| {name} | 0 | - | - | - | - |");
            continue;
        }
        println!(
            "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.0} |",
            ms.len(),
            quantile(&ms, 0.5),
            quantile(&ms, 0.99),
            ms[ms.len() - 1],
            ms.iter().sum::<f64>()
        );
    }
    Ok(())
}

/// ONNX Runtime's intra-op threads per model: `REORIENT_MODEL_THREADS`, default 1.
fn threads() -> usize {
    std::env::var("REORIENT_MODEL_THREADS").ok().and_then(|t| t.parse().ok()).unwrap_or(1)
}
