//! `bench.json`, the summary `reorient bench` writes of each graph run and `reorient compare`
//! reads back. Fields are in alphabetical order, as the files written before these types.

use std::collections::BTreeMap;

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

/// p50, p90, p99 and max of a latency, ms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Largest.
    pub max: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
}

impl Spread {
    /// Of `values` (any order); none for no values.
    pub fn of(values: &[f64]) -> Option<Spread> {
        crate::Distribution::of(values).map(|d| Spread { max: d.max, p50: d.p50, p90: d.p90, p99: d.p99 })
    }
}

/// One graph run of the bench: a planner, with or without the recorder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchRun {
    /// The planning budget, ms.
    pub budget_ms: f64,
    /// Capture to outcome, of the episodes with one.
    pub end_to_end_ms: Option<Spread>,
    /// Episodes published.
    pub episodes: usize,
    /// Episodes with an outcome.
    pub outcomes: usize,
    /// Episodes with a plan.
    pub planned: usize,
    /// The planner benchmarked.
    pub planner: String,
    /// Frame captured to first executable plan, of the planned episodes.
    pub planning_ms: Option<Spread>,
    /// Whether the recorder ran in the graph.
    pub recorder: bool,
    /// Processes restarted during the run.
    pub restarts: usize,
    /// Per stage (perception, grasps, sampling, executor).
    pub stages_ms: BTreeMap<String, Option<Spread>>,
    /// Successful episodes.
    pub success: usize,
    /// Episodes per second from the first capture to the last outcome.
    pub throughput_per_s: Option<f64>,
    /// Planned within the budget.
    pub within_budget: usize,
}

/// `bench.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    /// Passes over the scene set.
    pub repeat: usize,
    /// Each planner's run, with and without the recorder where asked.
    pub runs: Vec<BenchRun>,
    /// The scene set benchmarked.
    pub scenes: String,
}

fn ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.0}"))
}

/// The stages of [`BenchRun::stages_ms`], in pipeline order.
pub const STAGES: [&str; 4] = ["perception", "grasps", "sampling", "executor"];

/// `bench.md`'s table: one row per run.
pub fn markdown(runs: &[BenchRun]) -> String {
    let budget = runs.first().map_or(1000.0, |r| r.budget_ms);
    let mut s = format!(
        "| planner | recorder | episodes | success | planning p50 / p90 / p99 / max ms | within {budget} ms | end to end p50 / p99 ms | {} | throughput /s |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        STAGES.map(|s| format!("{s} p50 / p99")).join(" | ")
    );
    for r in runs {
        let (p, e) = (r.planning_ms, r.end_to_end_ms);
        let stages: Vec<String> = STAGES
            .iter()
            .map(|st| {
                let v = r.stages_ms.get(*st).copied().flatten();
                format!("{} / {}", ms(v.map(|v| v.p50)), ms(v.map(|v| v.p99)))
            })
            .collect();
        s += &format!(
            "| {} | {} | {} | {} ({:.0}%) | {} / {} / {} / {} | {}/{} | {} / {} | {} | {} |\n",
            r.planner,
            if r.recorder { "yes" } else { "no" },
            r.episodes,
            r.success,
            100.0 * r.success as f64 / r.episodes.max(1) as f64,
            ms(p.map(|v| v.p50)),
            ms(p.map(|v| v.p90)),
            ms(p.map(|v| v.p99)),
            ms(p.map(|v| v.max)),
            r.within_budget,
            r.planned,
            ms(e.map(|v| v.p50)),
            ms(e.map(|v| v.p99)),
            stages.join(" | "),
            r.throughput_per_s.map_or("-".into(), |t| format!("{t:.2}")),
        );
    }
    s
}

/// Planning latency per run, one row each: a bar from p50 to p99, a tick at p90, a whisker to
/// the max, and the budget as a red dashed line.
pub struct LatencyChart<'a> {
    /// The runs, one row each.
    pub runs: &'a [BenchRun],
}

impl plot::Chart for LatencyChart<'_> {
    fn size(&self) -> (u32, u32) {
        (860, 130 + 40 * self.runs.len() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> plot::DrawResult<DB> {
        let budget = self.runs.first().map_or(1000.0, |r| r.budget_ms);
        let spreads: Vec<Option<[f64; 4]>> =
            self.runs.iter().map(|r| r.planning_ms.map(|v| [v.p50, v.p90, v.p99, v.max])).collect();
        // Room right of the budget line for the legend.
        let t_max = spreads.iter().flatten().map(|v| v[3]).fold(budget, f64::max) * 1.35;
        let labels: Vec<String> = self
            .runs
            .iter()
            .map(|r| format!("{}{}", r.planner, if r.recorder { "" } else { " (no recorder)" }))
            .collect();
        let n = self.runs.len();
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
