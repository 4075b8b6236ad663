//! The latency histograms: one panel per stage, then end to end and capture to plan.

use plot::{Chart, DrawResult, FONT};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::Profile;
use crate::charts::{BUDGET, colour, ms_label};
use crate::stage::{Stage, ms};
use crate::stats::Distribution;

/// The histograms ([`Chart`]): for each stage its span, then capture to outcome and capture to
/// plan, each over its own range (the last two reaching to the budget, drawn as a dashed red
/// line). `2 sqrt(n)` bins, between 5 and 40; each panel's caption gives n, p50, p99 and max.
pub struct Histograms {
    panels: Vec<Panel>,
    budget_ms: f64,
}

struct Panel {
    name: String,
    colour: RGBColor,
    values: Vec<f64>,
    with_budget: bool,
}

impl Histograms {
    /// The histograms of `p`.
    pub fn of(p: &Profile) -> Self {
        let mut panels: Vec<Panel> = Stage::ALL
            .into_iter()
            .map(|stage| Panel {
                name: stage.name().to_string(),
                colour: colour(stage),
                values: p.episodes.iter().filter_map(|e| e.span(stage)).map(|s| s.ms()).collect(),
                with_budget: false,
            })
            .collect();
        panels.push(Panel {
            name: "end to end (capture -> outcome)".into(),
            colour: RGBColor(0x55, 0x55, 0x55),
            values: p.episodes.iter().filter_map(|e| e.end_to_end_ns()).map(ms).collect(),
            with_budget: true,
        });
        panels.push(Panel {
            name: "planning (capture -> plan)".into(),
            colour: RGBColor(0x22, 0x22, 0x22),
            values: p
                .episodes
                .iter()
                .filter_map(|e| e.verdict.as_ref().and_then(|v| v.planning_ms))
                .collect(),
            with_budget: true,
        });
        Histograms { panels, budget_ms: p.budget_ms }
    }

    /// Each panel's caption: its name and distribution.
    pub fn captions(&self) -> Vec<String> {
        self.panels.iter().map(caption).collect()
    }
}

fn caption(panel: &Panel) -> String {
    match Distribution::of(&panel.values) {
        Some(d) => format!(
            "{}: n {}, p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
            panel.name, d.n, d.p50, d.p99, d.max
        ),
        None => format!("{}: no episodes", panel.name),
    }
}

/// Bin counts of `values` over `lo..hi` in `bins` bins.
pub(crate) fn bin_counts(values: &[f64], lo: f64, hi: f64, bins: usize) -> Vec<usize> {
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for v in values.iter().filter(|v| v.is_finite()) {
        counts[(((v - lo) / width).max(0.0) as usize).min(bins - 1)] += 1;
    }
    counts
}

impl Chart for Histograms {
    fn size(&self) -> (u32, u32) {
        (960, 160 * self.panels.len() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        for (panel, area) in self.panels.iter().zip(root.split_evenly((self.panels.len(), 1))) {
            draw_panel(panel, &area, panel.with_budget.then_some(self.budget_ms))?;
        }
        Ok(())
    }
}

fn draw_panel<DB: DrawingBackend>(
    panel: &Panel,
    area: &DrawingArea<DB, Shift>,
    budget_ms: Option<f64>,
) -> DrawResult<DB> {
    let Some(d) = Distribution::of(&panel.values) else {
        area.draw(&Text::new(caption(panel), (60, 10), (FONT, 13)))?;
        return Ok(());
    };
    let (mut lo, mut hi) = (d.min, d.max);
    if let Some(b) = budget_ms {
        (lo, hi) = (lo.min(b), hi.max(b));
    }
    if hi - lo < 1e-6 {
        (lo, hi) = ((lo - 0.5).max(0.0), lo + 0.5);
    }
    let pad = (hi - lo) * 0.03;
    let (lo, hi) = ((lo - pad).max(0.0), hi + pad);
    let bins = ((2.0 * (d.n as f64).sqrt()).ceil() as usize).clamp(5, 40);
    let counts = bin_counts(&panel.values, lo, hi, bins);
    let most = counts.iter().copied().max().unwrap_or(1).max(1);
    let width = (hi - lo) / bins as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(caption(panel), (FONT, 13))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(48)
        .build_cartesian_2d(lo..hi, 0usize..most + most.div_ceil(10))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_label_formatter(&|t| ms_label(*t))
        .y_desc("episodes")
        .label_style((FONT, 11))
        .axis_desc_style((FONT, 11))
        .draw()?;
    chart.draw_series(counts.iter().enumerate().filter(|(_, n)| **n > 0).map(|(b, &n)| {
        let a = lo + width * b as f64;
        let mut bar = Rectangle::new([(a, 0), (a + width, n)], panel.colour.filled());
        bar.set_margin(0, 0, 1, 1);
        bar
    }))?;
    if let Some(b) = budget_ms {
        chart
            .draw_series(DashedLineSeries::new([(b, 0), (b, most)], 6, 4, BUDGET.stroke_width(2)))?
            .label(format!("budget {}", ms_label(b)))
            .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], BUDGET.stroke_width(2)));
        plot::legend(&mut chart, SeriesLabelPosition::UpperRight, 11)?;
    }
    Ok(())
}
