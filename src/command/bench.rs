//! `reorient bench SET.mcap`: replays a scene set through the launched five-process graph once
//! per planner, in one run of this command, and reports end-to-end and per-stage latency,
//! the share within the budget, throughput and success side by side.
//!
//! With `--recorder-overhead` each planner also runs without the recorder, right after the run
//! with it, on the same episodes: the latency ratio of the two is the recorder's cost.
//!
//! Latency comes from the message headers on the shared monotonic clock: planning is the
//! outcome's `planning_ms` (frame captured -> first executable motion plan), end to end runs
//! to the outcome's publication (the executor also simulates the plan in physics), and each
//! stage is its header's start -> end.

use std::path::{Path, PathBuf};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use launch::Config;
use profile::bench::{BenchReport, BenchRun, LatencyChart, STAGES, Spread, markdown};

use super::launch::{EpisodeReport, RunOptions, RunReport, graph_planner, run_graph, scenes_path};
use crate::cli::BenchArgs;

/// One graph run of the bench.
struct Row {
    planner: String,
    recorder: bool,
    report: RunReport,
}

fn end_to_end_ms(e: &EpisodeReport) -> Option<f64> {
    e.outcome.map(|o| pipeline::clock::ms_between(o.header.capture_ns, o.header.stage_end_ns))
}

impl Row {
    fn planning(&self) -> Vec<f64> {
        self.report.episodes.iter().filter_map(EpisodeReport::planning_ms).collect()
    }

    fn end_to_end(&self) -> Vec<f64> {
        self.report.episodes.iter().filter_map(end_to_end_ms).collect()
    }

    fn stage(&self, name: &str) -> Vec<f64> {
        self.report.episodes.iter().filter_map(|e| e.stages.get(name).copied()).collect()
    }

    /// Episodes per second from the first capture to the last outcome.
    fn throughput(&self) -> Option<f64> {
        let outcomes: Vec<_> = self.report.episodes.iter().filter_map(|e| e.outcome).collect();
        let first = outcomes.iter().map(|o| o.header.capture_ns).min()?;
        let last = outcomes.iter().map(|o| o.header.stage_end_ns).max()?;
        let s = (last.saturating_sub(first)) as f64 / 1e9;
        (s > 0.0).then(|| outcomes.len() as f64 / s)
    }

    fn summary(&self) -> BenchRun {
        let eps = &self.report.episodes;
        let planning = self.planning();
        let budget = self.report.budget_ms as f64;
        BenchRun {
            budget_ms: budget,
            end_to_end_ms: Spread::of(&self.end_to_end()),
            episodes: eps.len(),
            outcomes: eps.iter().filter(|e| e.outcome.is_some()).count(),
            planned: planning.len(),
            planner: self.planner.clone(),
            planning_ms: Spread::of(&planning),
            recorder: self.recorder,
            restarts: self.report.restarts.len(),
            stages_ms: STAGES.iter().map(|s| (s.to_string(), Spread::of(&self.stage(s)))).collect(),
            // As the eval judges: a plan found after the budget is no success.
            success: eps
                .iter()
                .filter(|e| e.success() && e.planning_ms().is_some_and(|ms| ms <= budget))
                .count(),
            throughput_per_s: self.throughput(),
            within_budget: planning.iter().filter(|&&ms| ms <= budget).count(),
        }
    }
}

/// The scene set repeated `repeat` times, episodes renumbered, in a temporary file.
fn repeated_set(scenes: &Path, repeat: usize, dir: &Path) -> anyhow::Result<(PathBuf, usize)> {
    let set = record::open_scene_set(scenes)?;
    let entries = record::entries_of(&set)?;
    let mut all = Vec::with_capacity(entries.len() * repeat);
    for _ in 0..repeat {
        for e in &entries {
            let id = (all.len() + 1) as u64;
            // A 537 KB frame has no Clone: copied through its checked bytes.
            let mut frame = msgs::from_bytes::<msgs::RgbdFrame>(msgs::bytes_of(&*e.frame))?;
            let (mut prompt, mut truth) = (e.prompt, e.truth);
            frame.header.episode = id;
            prompt.header.episode = id;
            truth.header.episode = id;
            all.push(record::SceneSetEntry { frame, prompt, truth });
        }
    }
    let path = dir.join(format!("reorient-bench-{}.mcap", std::process::id()));
    let mut meta =
        vec![("bench_of".to_string(), scenes.display().to_string()), ("repeat".into(), repeat.to_string())];
    // The frames' world goes with them: camera replay checks it against the graph's.
    if let Some(world) = set.metadata.get("world") {
        meta.push(("world".into(), world.clone()));
    }
    record::write_scene_set(&path, &all, &meta)?;
    Ok((path, all.len()))
}

pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    if args.repeat == 0 {
        anyhow::bail!("--repeat 0: nothing to run");
    }
    for p in &args.planners {
        graph_planner(p)?;
    }
    let mut config = Config::load(&args.launch)?;
    if let Some(budget) = args.budget_ms {
        if budget == 0 {
            anyhow::bail!("--budget-ms 0: the planning budget must be a positive number of ms");
        }
        config.run.budget_ms = budget;
    }
    let scenes = scenes_path(Some(&args.scenes), &config)?;
    let tmp = std::env::temp_dir();
    let (set, n) = repeated_set(&scenes, args.repeat, &tmp)?;
    let result = bench(args, &config, &set, n);
    let _ = std::fs::remove_file(&set);
    let rows = result?;

    let report = BenchReport {
        repeat: args.repeat,
        runs: rows.iter().map(Row::summary).collect(),
        scenes: scenes.display().to_string(),
    };
    let table = markdown(&report.runs);
    println!("\n{table}");
    if args.recorder_overhead {
        println!("{}", overhead_lines(&rows));
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let chart = LatencyChart { runs: &report.runs };
        std::fs::write(dir.join("bench.json"), serde_json::to_string_pretty(&report)?)?;
        std::fs::write(dir.join("bench.md"), format!("{table}\n{}\n", overhead_lines(&rows)))?;
        std::fs::write(dir.join("latency.svg"), plot::svg(&chart)?)?;
        std::fs::write(dir.join("latency.png"), plot::png(&chart)?)?;
        println!("wrote {}/bench.md, bench.json, latency.svg, latency.png", dir.display());
    }
    if rows.iter().any(|r| r.report.failed) {
        anyhow::bail!("a process failed for good in one of the runs (see above)");
    }
    Ok(())
}

fn bench(args: &BenchArgs, config: &Config, set: &Path, n: usize) -> anyhow::Result<Vec<Row>> {
    let variants: Vec<(String, bool)> = args
        .planners
        .iter()
        .flat_map(|p| {
            let mut v = vec![(p.clone(), true)];
            if args.recorder_overhead {
                v.push((p.clone(), false));
            }
            v
        })
        .collect();
    let bar = ProgressBar::new((variants.len() * n) as u64);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} episodes  {msg}  [{elapsed}]")?);
    let tmp = std::env::temp_dir();
    let mut rows = Vec::new();
    for (planner, recorder) in variants {
        bar.set_message(format!("{planner}{}", if recorder { "" } else { " (no recorder)" }));
        let record =
            recorder.then(|| tmp.join(format!("reorient-bench-{}-{planner}.mcap", std::process::id())));
        let opts = RunOptions {
            episodes: n,
            record: record.clone(),
            planner: planner.clone(),
            regime: args.regime,
            world: args.realism,
            scenes: set.to_path_buf(),
            no_camera: false,
            host: None,
            run: None,
            live: None,
            live_host: None,
            verbose: false,
            progress: Some(bar.clone()),
        };
        let report = run_graph(config.clone(), &opts);
        if let Some(r) = &record {
            let _ = std::fs::remove_file(r);
        }
        rows.push(Row { planner, recorder, report: report? });
    }
    bar.finish_and_clear();
    Ok(rows)
}

/// Per planner: the recorder's cost, from the same episodes run with and without it.
fn overhead_lines(rows: &[Row]) -> String {
    let mut out = Vec::new();
    let (mut all_a, mut all_b, mut all_n) = (0.0, 0.0, 0);
    for with in rows.iter().filter(|r| r.recorder) {
        let Some(without) = rows.iter().find(|r| !r.recorder && r.planner == with.planner) else { continue };
        // Paired by episode: the same frame, prompt and seed in both runs.
        let pairs: Vec<(f64, f64)> = with
            .report
            .episodes
            .iter()
            .filter_map(|a| {
                let b = without.report.episodes.iter().find(|b| b.episode == a.episode)?;
                Some((end_to_end_ms(a)?, end_to_end_ms(b)?))
            })
            .collect();
        let (sum_a, sum_b) = pairs.iter().fold((0.0, 0.0), |(x, y), (a, b)| (x + a, y + b));
        (all_a, all_b, all_n) = (all_a + sum_a, all_b + sum_b, all_n + pairs.len());
        let p50 = |r: &Row| Spread::of(&r.end_to_end()).map(|v| v.p50);
        let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) if b > 0.0 => format!("{:+.1}%", 100.0 * (a / b - 1.0)),
            _ => "-".into(),
        };
        out.push(format!(
            "recorder overhead, {}: end-to-end total over {} paired episodes {} ({:.0} vs {:.0} ms), p50 {}",
            with.planner,
            pairs.len(),
            ratio(Some(sum_a), Some(sum_b)),
            sum_a,
            sum_b,
            ratio(p50(with), p50(without)),
        ));
    }
    if out.len() > 1 && all_b > 0.0 {
        out.push(format!(
            "recorder overhead, all planners: end-to-end total over {all_n} paired episodes {:+.1}% ({all_a:.0} vs {all_b:.0} ms)",
            100.0 * (all_a / all_b - 1.0)
        ));
    }
    out.join("\n")
}
