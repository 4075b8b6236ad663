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
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::{Value, json};

use super::launch::{EpisodeReport, RunOptions, RunReport, graph_planner, run_graph, scenes_path};
use crate::cli::BenchArgs;

/// The stages in pipeline order, as `EpisodeReport::stages` names them.
const STAGES: [&str; 4] = ["perception", "grasps", "sampling", "executor"];

/// One graph run of the bench.
struct Row {
    planner: String,
    recorder: bool,
    report: RunReport,
}

/// p50, p90, p99 and max of `values` (any order), or None for no values.
fn spread(values: &[f64]) -> Option<[f64; 4]> {
    profile::Distribution::of(values).map(|d| [d.p50, d.p90, d.p99, d.max])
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

    fn json(&self) -> Value {
        let eps = &self.report.episodes;
        let spread_json = |v: &[f64]| match spread(v) {
            Some([p50, p90, p99, max]) => json!({"p50": p50, "p90": p90, "p99": p99, "max": max}),
            None => Value::Null,
        };
        let planning = self.planning();
        let budget = self.report.budget_ms as f64;
        json!({
            "planner": self.planner,
            "recorder": self.recorder,
            "episodes": eps.len(),
            "outcomes": eps.iter().filter(|e| e.outcome.is_some()).count(),
            "success": eps.iter().filter(|e| e.success()).count(),
            "planned": planning.len(),
            "within_budget": planning.iter().filter(|&&ms| ms <= budget).count(),
            "budget_ms": budget,
            "planning_ms": spread_json(&planning),
            "end_to_end_ms": spread_json(&self.end_to_end()),
            "stages_ms": STAGES.iter().map(|s| (s.to_string(), spread_json(&self.stage(s)))).collect::<serde_json::Map<_, _>>(),
            "throughput_per_s": self.throughput(),
            "restarts": self.report.restarts.len(),
        })
    }
}

/// The scene set repeated `repeat` times, episodes renumbered, in a temporary file.
fn repeated_set(scenes: &Path, repeat: usize, dir: &Path) -> anyhow::Result<(PathBuf, usize)> {
    let entries = record::read_scene_set(scenes)?;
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
    let meta =
        [("bench_of".to_string(), scenes.display().to_string()), ("repeat".into(), repeat.to_string())];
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
    let config = Config::load(&args.launch)?;
    let scenes = scenes_path(Some(&args.scenes), &config)?;
    let tmp = std::env::temp_dir();
    let (set, n) = repeated_set(&scenes, args.repeat, &tmp)?;
    let result = bench(args, &config, &set, n);
    let _ = std::fs::remove_file(&set);
    let rows = result?;

    let table = markdown(&rows);
    println!("\n{table}");
    if args.recorder_overhead {
        println!("{}", overhead_lines(&rows));
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let json = json!({"scenes": scenes.display().to_string(), "repeat": args.repeat, "runs": rows.iter().map(Row::json).collect::<Vec<_>>()});
        std::fs::write(dir.join("bench.json"), serde_json::to_string_pretty(&json)?)?;
        std::fs::write(dir.join("bench.md"), format!("{table}\n{}\n", overhead_lines(&rows)))?;
        let chart = LatencyChart { rows: &rows };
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
            scenes: set.to_path_buf(),
            no_camera: false,
            host: None,
            run: None,
            live: None,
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

fn ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.0}"))
}

fn markdown(rows: &[Row]) -> String {
    let budget = rows.first().map_or(1000, |r| r.report.budget_ms);
    let mut s = format!(
        "| planner | recorder | episodes | success | planning p50 / p90 / p99 / max ms | within {budget} ms | end to end p50 / p99 ms | {} | throughput /s |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        STAGES.map(|s| format!("{s} p50 / p99")).join(" | ")
    );
    for r in rows {
        let eps = &r.report.episodes;
        let planning = r.planning();
        let p = spread(&planning);
        let e = spread(&r.end_to_end());
        let within = planning.iter().filter(|&&ms| ms <= budget as f64).count();
        let stages: Vec<String> = STAGES
            .iter()
            .map(|st| {
                let v = spread(&r.stage(st));
                format!("{} / {}", ms(v.map(|v| v[0])), ms(v.map(|v| v[2])))
            })
            .collect();
        s += &format!(
            "| {} | {} | {} | {} ({:.0}%) | {} / {} / {} / {} | {within}/{} | {} / {} | {} | {} |\n",
            r.planner,
            if r.recorder { "yes" } else { "no" },
            eps.len(),
            eps.iter().filter(|e| e.success()).count(),
            100.0 * eps.iter().filter(|e| e.success()).count() as f64 / eps.len().max(1) as f64,
            ms(p.map(|v| v[0])),
            ms(p.map(|v| v[1])),
            ms(p.map(|v| v[2])),
            ms(p.map(|v| v[3])),
            planning.len(),
            ms(e.map(|v| v[0])),
            ms(e.map(|v| v[2])),
            stages.join(" | "),
            r.throughput().map_or("-".into(), |t| format!("{t:.2}")),
        );
    }
    s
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
        let p50 = |r: &Row| spread(&r.end_to_end()).map(|v| v[0]);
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

/// Planning latency per run, one row each: a bar from p50 to p99, a tick at p90, a whisker to
/// the max, and the budget as a red dashed line.
struct LatencyChart<'a> {
    rows: &'a [Row],
}

impl plot::Chart for LatencyChart<'_> {
    fn size(&self) -> (u32, u32) {
        (860, 130 + 40 * self.rows.len() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> plot::DrawResult<DB> {
        let budget = self.rows.first().map_or(1000.0, |r| r.report.budget_ms as f64);
        let spreads: Vec<Option<[f64; 4]>> = self.rows.iter().map(|r| spread(&r.planning())).collect();
        // Room right of the budget line for the legend.
        let t_max = spreads.iter().flatten().map(|v| v[3]).fold(budget, f64::max) * 1.35;
        let labels: Vec<String> = self
            .rows
            .iter()
            .map(|r| format!("{}{}", r.planner, if r.recorder { "" } else { " (no recorder)" }))
            .collect();
        let n = self.rows.len();
        root.fill(&WHITE)?;
        // A segmented range's end is a segment of its own.
        let last = n.max(1) - 1;
        let mut chart = ChartBuilder::on(root)
            .caption("Planning latency through the graph", (plot::FONT, 16))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(200)
            .build_cartesian_2d(0.0..t_max, (0..last).into_segmented())?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_desc("planning time, ms")
            .x_label_formatter(&|ms| format!("{ms:.0}"))
            .y_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => labels.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .label_style((plot::FONT, 12))
            .axis_desc_style((plot::FONT, 13))
            .draw()?;
        let bar_colour = plot::colour(0);
        for (i, s) in spreads.iter().enumerate() {
            let Some([p50, p90, p99, max]) = *s else { continue };
            let (low, high) = (|| SegmentValue::Exact(i), || SegmentValue::Exact(i + 1));
            let mut bar =
                Rectangle::new([(p50, low()), (p99.max(p50), high())], bar_colour.mix(0.7).filled());
            bar.set_margin(8, 8, 0, 0);
            let bars = chart.draw_series(std::iter::once(bar))?;
            if i == 0 {
                bars.label("p50 to p99").legend(move |(x, y)| {
                    Rectangle::new([(x - 6, y - 4), (x + 6, y + 4)], bar_colour.filled())
                });
            }
            let centre = || SegmentValue::CenterOf(i);
            let ticks = chart.draw_series([
                PathElement::new(vec![(p99, centre()), (max, centre())], BLACK.mix(0.6)),
                PathElement::new(vec![(max, low()), (max, high())], BLACK.mix(0.6)),
                PathElement::new(vec![(p90, low()), (p90, high())], BLACK.stroke_width(2)),
            ])?;
            if i == 0 {
                ticks
                    .label("p90 (thick), max (thin)")
                    .legend(|(x, y)| PathElement::new(vec![(x, y - 5), (x, y + 5)], BLACK));
            }
        }
        chart
            .draw_series(DashedLineSeries::new(
                [(budget, SegmentValue::Exact(0)), (budget, SegmentValue::Exact(n))],
                6,
                4,
                RED.stroke_width(2),
            ))?
            .label(format!("budget {budget:.0} ms"))
            .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], RED.stroke_width(2)));
        plot::legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
        Ok(())
    }
}
