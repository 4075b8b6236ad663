//! `reorient scenes`: a scene set for camera-replay. Settings are balanced over target objects
//! and faces as in `eval`; each (setting, episode seed) is one episode: its frame rendered
//! straight into the message, its prompt with the shelf map, its scene truth. Capture times are
//! spaced one second apart, the timing `camera-replay --mode recorded:SPEED` replays.

use ::scene::{Conditions, Scene};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use msgs::{Header, SceneTruth, TaskPrompt, Topic};
use record::SceneSetEntry;
use simworld::camera::{render_frame, scene_truth, task_prompt};
use world::Catalogue;

use crate::cli::ScenesArgs;
use evaluation::balanced_settings;

pub fn run(args: &ScenesArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.count > 0, "--count must be at least 1");
    anyhow::ensure!(args.seeds > 0, "--seeds must be at least 1");
    let catalogue = Catalogue::builtin();
    let settings = balanced_settings(&catalogue, args.seed_base, args.count)?;
    let total = settings.len() as u64 * args.seeds;
    let bar = ProgressBar::new(total).with_style(
        ProgressStyle::with_template("scenes {bar:30} {pos}/{len} [{elapsed_precise} < {eta}]")
            .context("progress bar template")?,
    );
    let mut entries = Vec::new();
    let mut segmentation = Vec::new();
    for s in &settings {
        let scene = Scene::generate(&catalogue, s.seed).with_context(|| format!("scene {}", s.seed))?;
        for k in 0..args.seeds {
            let episode = entries.len() as u64 + 1;
            let capture_ns = episode * 1_000_000_000;
            let header = |topic| Header::new(topic, episode, 0, k, capture_ns);
            let conditions = Conditions::draw(args.realism, &catalogue, &scene, s.task, k)?;
            let mut frame = msgs::zeroed::<msgs::RgbdFrame>();
            render_frame(&catalogue, &scene, &conditions, &mut frame, &mut segmentation)?;
            frame.header = header(Topic::RgbdFrame);
            let mut prompt = *msgs::zeroed::<TaskPrompt>();
            task_prompt(&scene, s.task, &mut prompt)?;
            prompt.header = header(Topic::TaskPrompt);
            let mut truth = *msgs::zeroed::<SceneTruth>();
            scene_truth(&scene, s.task, &mut truth)?;
            truth.header = header(Topic::SceneTruth);
            entries.push(SceneSetEntry { frame, prompt, truth });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let meta = vec![
        ("seed_base".to_string(), args.seed_base.to_string()),
        ("settings".to_string(), settings.len().to_string()),
        ("seeds".to_string(), args.seeds.to_string()),
        ("world".to_string(), args.realism.name().to_string()),
    ];
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    record::write_scene_set(&args.out, &entries, &meta)?;
    let bytes = std::fs::metadata(&args.out).map(|m| m.len()).unwrap_or(0);
    println!("| scene set | settings | seeds | episodes | size |");
    println!("|---|---|---|---|---|");
    println!(
        "| {} | {} (scenes {}..) | {} | {} | {:.1} MB |",
        args.out.display(),
        settings.len(),
        args.seed_base,
        args.seeds,
        entries.len(),
        bytes as f64 / 1e6
    );
    Ok(())
}
