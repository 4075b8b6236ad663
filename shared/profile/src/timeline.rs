//! The timeline chart: one row per episode, one lane per stage, time since the capture on the
//! x axis, the plan's moment marked and the budget drawn across.

use crate::Profile;
use crate::stage::{Stage, ms};
use crate::svg::{BUDGET, Svg, color, ms_label, ticks};

/// Most episodes drawn; a longer run is cut, saying so.
pub const TIMELINE_ROWS: usize = 200;

const WIDTH: f64 = 960.0;
const LEFT: f64 = 130.0;
const RIGHT: f64 = 30.0;
const TOP: f64 = 64.0;
const LANE: f64 = 8.0;
const ROW: f64 = 5.0 * LANE + 14.0;
const BOTTOM: f64 = 40.0;

/// The timeline as an SVG document: for each episode (at most [`TIMELINE_ROWS`]) the span of
/// each stage, from the frame's capture, a black tick where the plan was ready and the budget
/// as a dashed red line. Hovering a bar shows its stage, episode and time.
pub fn timeline_svg(p: &Profile) -> String {
    let rows = &p.episodes[..p.episodes.len().min(TIMELINE_ROWS)];
    let longest = rows
        .iter()
        .flat_map(|e| e.spans.iter().flatten().map(move |s| ms(s.end_ns.saturating_sub(e.capture_ns))))
        .fold(p.budget_ms, f64::max);
    let x_max = longest * 1.05;
    let plot = WIDTH - LEFT - RIGHT;
    let x = |t_ms: f64| LEFT + plot * (t_ms / x_max).clamp(0.0, 1.0);
    let height = TOP + ROW * rows.len().max(1) as f64 + BOTTOM;
    let bottom = height - BOTTOM;
    let mut svg = Svg::new(WIDTH, height);

    let mut title = format!("{}: stages per episode, from capture", p.path.display());
    if rows.len() < p.episodes.len() {
        title.push_str(&format!(" (first {} of {} episodes)", rows.len(), p.episodes.len()));
    }
    svg.text((10.0, 18.0), 13.0, "start", "#000", &title);
    let mut lx = LEFT;
    for stage in Stage::ALL {
        svg.rect(lx, 30.0, 10.0, 10.0, color(stage), None);
        svg.text((lx + 14.0, 39.0), 11.0, "start", "#000", stage.name());
        lx += 90.0;
    }
    svg.line((lx, 29.0), (lx, 41.0), "#000", false);
    svg.text((lx + 5.0, 39.0), 11.0, "start", "#000", "plan ready");
    svg.line((lx + 90.0, 29.0), (lx + 90.0, 41.0), BUDGET, true);
    svg.text((lx + 95.0, 39.0), 11.0, "start", BUDGET, &format!("budget {}", ms_label(p.budget_ms)));

    for t in ticks(0.0, x_max, 8) {
        svg.line((x(t), TOP - 6.0), (x(t), bottom), "#e0e0e0", false);
        svg.text((x(t), bottom + 16.0), 10.0, "middle", "#444", &ms_label(t));
    }
    svg.text((LEFT + plot / 2.0, bottom + 32.0), 11.0, "middle", "#000", "time since capture");

    for (row, e) in rows.iter().enumerate() {
        let y0 = TOP + ROW * row as f64;
        let verdict = match &e.verdict {
            None => "no outcome".to_string(),
            Some(v) if v.success => "success".into(),
            Some(v) if v.failure.is_empty() => "failed".into(),
            Some(v) => v.failure.clone(),
        };
        svg.text((LEFT - 8.0, y0 + 16.0), 11.0, "end", "#000", &format!("episode {}", e.episode));
        svg.text((LEFT - 8.0, y0 + 29.0), 9.0, "end", "#666", &verdict);
        for stage in Stage::ALL {
            let Some(span) = e.span(stage) else { continue };
            let (a, b) = (
                x(ms(span.start_ns.saturating_sub(e.capture_ns))),
                x(ms(span.end_ns.saturating_sub(e.capture_ns))),
            );
            let y = y0 + LANE * stage.index() as f64;
            let tip = format!("{stage}, episode {}: {:.1} ms", e.episode, span.ms());
            svg.rect(a, y + 1.0, (b - a).max(0.8), LANE - 2.0, color(stage), Some(&tip));
        }
        if let Some(planning) = e.verdict.as_ref().and_then(|v| v.planning_ms) {
            svg.line((x(planning), y0 - 1.0), (x(planning), y0 + 5.0 * LANE + 1.0), "#000", false);
        }
        svg.line((LEFT, y0 + ROW - 5.0), (WIDTH - RIGHT, y0 + ROW - 5.0), "#f0f0f0", false);
    }
    svg.line((x(p.budget_ms), TOP - 6.0), (x(p.budget_ms), bottom), BUDGET, true);
    svg.line((LEFT, bottom), (WIDTH - RIGHT, bottom), "#000", false);
    svg.finish()
}

#[cfg(test)]
mod tests {
    use record::Kind;

    use crate::testing::{episode, write};
    use crate::{histogram_svg, profile};

    #[test]
    fn the_charts_draw_every_span_and_the_budget() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run <a&b>.mcap");
        let mut eps: Vec<_> = (0..4)
            .map(|i| episode(i + 1, 1_000_000_000 * (5 + i), [1.0, 100.0, 20.0, 50.0, 300.0], [0.0; 5]))
            .collect();
        eps[3].stages[4] = None;
        write(&path, Kind::Run, &eps);
        let p = profile(&record::read(&path).unwrap(), 250.0).unwrap();
        let timeline = super::timeline_svg(&p);
        assert!(timeline.starts_with("<svg ") && timeline.ends_with("</svg>\n"));
        // One bar with a hover title per span, and the path escaped.
        assert_eq!(timeline.matches("<title>").count(), 19);
        assert!(timeline.contains("run &lt;a&amp;b&gt;.mcap") && timeline.contains("budget 250 ms"));
        assert!(timeline.contains("no outcome"));
        let histogram = histogram_svg(&p);
        assert!(histogram.ends_with("</svg>\n") && histogram.contains("perception: n 4"));
        assert!(histogram.contains("planning (capture -&gt; plan): n 3"));
        // Every bar of a panel together holds every episode.
        let bars: usize = histogram
            .split("<title>")
            .skip(1)
            .filter_map(|t| t.split(' ').next()?.parse::<usize>().ok())
            .sum();
        assert_eq!(bars, 5 * 4 - 1 + 3 + 3);
    }
}
