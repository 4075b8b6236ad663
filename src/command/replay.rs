//! `reorient replay RUN.mcap [--verify]`: re-runs a recorded run through the process graph and
//! compares what the processes publish with what they published then.
//!
//! The run's camera inputs (frames, prompts, scene truths) become a scene set that
//! camera-replay publishes in lock-step, under the same episode ids and seeds, to the planner
//! named in the run's metadata. Every stage is a function of its inputs and seeds, so every
//! message must come out byte-identical, timestamps and `Outcome.planning_ms` aside.

use std::path::Path;

use anyhow::Context;
use launch::Config;
use msgs::Topic;
use record::Kind;

use super::launch::{RunOptions, RunReport, run_graph};
use crate::cli::ReplayArgs;

/// What a replay found.
pub struct Verdict {
    pub report: RunReport,
    /// The topics whose messages differ (empty: identical).
    pub differences: Vec<record::TopicDiff>,
    /// Messages compared per topic.
    pub compared: Vec<(Topic, usize)>,
}

/// Re-runs `run` through the graph of `launch_file`, recording to `out`, and compares.
pub fn replay(run: &Path, launch_file: &Path, out: &Path, verbose: bool) -> anyhow::Result<Verdict> {
    let recorded = record::read(run)?;
    if recorded.kind != Kind::Run {
        anyhow::bail!("{}: not a recorded run (kind \"{}\")", run.display(), recorded.kind);
    }
    let planner = recorded
        .metadata
        .get("planner")
        .with_context(|| format!("{}: the run's metadata names no planner", run.display()))?
        .clone();
    let entries = record::entries_of(&recorded)?;
    let first = entries[0].episode();
    if first != 1 {
        // camera-replay numbers episodes from 1.
        anyhow::bail!(
            "{}: the run starts at episode {first}, not 1; replay needs the whole run",
            run.display()
        );
    }

    let dir = out.parent().unwrap_or(Path::new("."));
    let scenes =
        dir.join(format!("{}.inputs.mcap", out.file_stem().map_or("replay".into(), |s| s.to_string_lossy())));
    let meta = [("replay_of".to_string(), run.display().to_string())];
    record::write_scene_set(&scenes, &entries, &meta)?;

    let config = Config::load(launch_file)?;
    let opts = RunOptions {
        episodes: entries.len(),
        record: Some(std::path::absolute(out)?),
        planner,
        scenes: std::path::absolute(&scenes)?,
        no_camera: false,
        verbose,
        progress: None,
    };
    let report = run_graph(config, &opts)?;
    let _ = std::fs::remove_file(&scenes);
    if report.failed {
        anyhow::bail!("the replay's graph failed (see above)");
    }
    let replayed = record::read(out)?;
    let differences = record::compare_masked(&recorded, &replayed, &Topic::ALL, &record::mask_planning_ms);
    let compared = Topic::ALL.iter().map(|&t| (t, recorded.by_topic(t).count())).collect();
    Ok(Verdict { report, differences, compared })
}

pub fn run(args: &ReplayArgs) -> anyhow::Result<()> {
    let out = match &args.out {
        Some(p) => p.clone(),
        None => std::env::temp_dir().join(format!("reorient-replay-{}.mcap", std::process::id())),
    };
    let v = replay(&args.run, &args.launch, &out, true);
    if args.out.is_none() {
        let _ = std::fs::remove_file(&out);
    }
    let v = v?;
    super::launch::print_summary(&v.report);
    println!();
    println!("| topic | messages | identical |");
    println!("|---|---|---|");
    for (topic, n) in &v.compared {
        let same = !v.differences.iter().any(|d| d.topic == *topic);
        println!("| {} | {n} | {} |", topic.service_name(), if same { "yes" } else { "NO" });
    }
    if args.out.is_some() {
        println!("replay recorded to {}", out.display());
    }
    if v.differences.is_empty() {
        println!(
            "replay of {}: every message identical (timestamps and planning_ms aside)",
            args.run.display()
        );
        return Ok(());
    }
    for d in &v.differences {
        println!("differs: {d}");
    }
    if args.verify {
        anyhow::bail!("{} topics differ from the recording", v.differences.len());
    }
    Ok(())
}
