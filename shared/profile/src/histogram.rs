//! The latency histograms: one panel per stage, then end to end and capture to plan.

use crate::Profile;
use crate::stage::{Stage, ms};
use crate::stats::Distribution;
use crate::svg::{BUDGET, Svg, color, ms_label, ticks};

const WIDTH: f64 = 960.0;
const LEFT: f64 = 60.0;
const RIGHT: f64 = 30.0;
const TOP: f64 = 34.0;
const PANEL: f64 = 120.0;
const GAP: f64 = 38.0;

/// The histograms as an SVG document: for each stage its span, then capture to outcome and
/// capture to plan, each over its own range (the last two reaching to the budget, drawn as a
/// dashed red line). `2 sqrt(n)` bins, between 5 and 40.
pub fn histogram_svg(p: &Profile) -> String {
    let mut panels: Vec<(String, &str, Vec<f64>, bool)> = Stage::ALL
        .into_iter()
        .map(|stage| {
            let values = p.episodes.iter().filter_map(|e| e.span(stage)).map(|s| s.ms()).collect();
            (stage.name().to_string(), color(stage), values, false)
        })
        .collect();
    let end_to_end = p.episodes.iter().filter_map(|e| e.end_to_end_ns()).map(ms).collect();
    panels.push(("end to end (capture -> outcome)".into(), "#555555", end_to_end, true));
    let planning = p.episodes.iter().filter_map(|e| e.verdict.as_ref().and_then(|v| v.planning_ms)).collect();
    panels.push(("planning (capture -> plan)".into(), "#222222", planning, true));

    let height = TOP + (PANEL + GAP) * panels.len() as f64;
    let mut svg = Svg::new(WIDTH, height);
    svg.text((10.0, 18.0), 13.0, "start", "#000", &format!("{}: latency histograms", p.path.display()));
    for (i, (name, fill, values, with_budget)) in panels.iter().enumerate() {
        let y0 = TOP + (PANEL + GAP) * i as f64;
        panel(&mut svg, y0, name, fill, values, with_budget.then_some(p.budget_ms));
    }
    svg.finish()
}

fn panel(svg: &mut Svg, y0: f64, name: &str, fill: &str, values: &[f64], budget_ms: Option<f64>) {
    let plot = WIDTH - LEFT - RIGHT;
    let (top, bottom) = (y0 + 24.0, y0 + PANEL);
    let Some(d) = Distribution::of(values) else {
        svg.text((LEFT, y0 + 8.0), 12.0, "start", "#000", &format!("{name}: no episodes"));
        return;
    };
    svg.text(
        (LEFT, y0 + 8.0),
        12.0,
        "start",
        "#000",
        &format!("{name}: n {}, p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms", d.n, d.p50, d.p99, d.max),
    );
    let mut lo = d.min;
    let mut hi = d.max;
    if let Some(b) = budget_ms {
        lo = lo.min(b);
        hi = hi.max(b);
    }
    if hi - lo < 1e-6 {
        (lo, hi) = ((lo - 0.5).max(0.0), lo + 0.5);
    }
    let pad = (hi - lo) * 0.03;
    let (lo, hi) = ((lo - pad).max(0.0), hi + pad);
    let x = |v: f64| LEFT + plot * ((v - lo) / (hi - lo)).clamp(0.0, 1.0);
    let bins = ((2.0 * (d.n as f64).sqrt()).ceil() as usize).clamp(5, 40);
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for v in values.iter().filter(|v| v.is_finite()) {
        counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
    }
    let most = counts.iter().copied().max().unwrap_or(1).max(1);
    for (b, &n) in counts.iter().enumerate().filter(|(_, n)| **n > 0) {
        let (a, z) = (lo + width * b as f64, lo + width * (b + 1) as f64);
        let h = (bottom - top) * n as f64 / most as f64;
        let tip = format!("{n} episode(s) in {a:.1}..{z:.1} ms");
        svg.rect(x(a) + 0.5, bottom - h, (x(z) - x(a) - 1.0).max(0.8), h, fill, Some(&tip));
    }
    svg.line((LEFT, bottom), (WIDTH - RIGHT, bottom), "#000", false);
    svg.line((LEFT, top), (LEFT, bottom), "#000", false);
    svg.text((LEFT - 6.0, top + 8.0), 10.0, "end", "#444", &most.to_string());
    svg.text((LEFT - 6.0, bottom), 10.0, "end", "#444", "0");
    for t in ticks(lo, hi, 8) {
        svg.line((x(t), bottom), (x(t), bottom + 4.0), "#000", false);
        svg.text((x(t), bottom + 15.0), 10.0, "middle", "#444", &ms_label(t));
    }
    if let Some(b) = budget_ms {
        svg.line((x(b), top - 4.0), (x(b), bottom), BUDGET, true);
        svg.text((x(b) + 3.0, top - 3.0), 10.0, "start", BUDGET, &format!("budget {}", ms_label(b)));
    }
}
