//! The timeline chart: one row per episode, one lane per stage, time since the capture on the
//! x axis, the plan's moment marked and the budget drawn across.

use plot::{Chart, DrawResult, FONT};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::Profile;
use crate::charts::{BUDGET, colour, ms_label};
use crate::stage::{Stage, ms};

/// Most episodes drawn; a longer run is cut, saying so.
pub const TIMELINE_ROWS: usize = 200;

/// The timeline ([`Chart`]): for each episode (at most [`TIMELINE_ROWS`]) the span of each
/// stage from the frame's capture, a black tick where the plan was ready, and the budget as a
/// dashed red line; each row is named by its episode and outcome.
pub struct Timeline {
    title: String,
    rows: Vec<Row>,
    x_max: f64,
    budget_ms: f64,
}

struct Row {
    label: String,
    /// Each stage's start and end, ms since the capture, by [`Stage::index`].
    spans: [Option<(f64, f64)>; 5],
    plan_ms: Option<f64>,
}

impl Timeline {
    /// The timeline of `p`.
    pub fn of(p: &Profile) -> Self {
        let episodes = &p.episodes[..p.episodes.len().min(TIMELINE_ROWS)];
        let rows: Vec<Row> = episodes
            .iter()
            .map(|e| {
                let verdict = match &e.verdict {
                    None => "no outcome".to_string(),
                    Some(v) if v.success => "success".into(),
                    Some(v) if v.failure.is_empty() => "failed".into(),
                    Some(v) => v.failure.clone(),
                };
                let since = |ns: u64| ms(ns.saturating_sub(e.capture_ns));
                Row {
                    label: format!("episode {} ({verdict})", e.episode),
                    spans: Stage::ALL
                        .map(|stage| e.span(stage).map(|s| (since(s.start_ns), since(s.end_ns)))),
                    plan_ms: e.verdict.as_ref().and_then(|v| v.planning_ms),
                }
            })
            .collect();
        let longest =
            rows.iter().flat_map(|r| r.spans.iter().flatten().map(|s| s.1)).fold(p.budget_ms, f64::max);
        let mut title = format!("{}: stages per episode, from capture", p.path.display());
        if rows.len() < p.episodes.len() {
            title.push_str(&format!(" (first {} of {} episodes)", rows.len(), p.episodes.len()));
        }
        // Room right of the longest span for the legend.
        Timeline { title, rows, x_max: longest * 1.3, budget_ms: p.budget_ms }
    }

    /// The rows' names, top to bottom.
    pub fn labels(&self) -> Vec<&str> {
        self.rows.iter().map(|r| r.label.as_str()).collect()
    }
}

impl Chart for Timeline {
    fn size(&self) -> (u32, u32) {
        (960, 110 + 44 * self.rows.len().max(1) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let n = self.rows.len().max(1);
        // Row i is centred on y = n - 1 - i, so the first episode is on top.
        let centre = |i: usize| (n - 1 - i) as f64;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 14))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(190)
            .build_cartesian_2d(0.0..self.x_max, -0.5..n as f64 - 0.5)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(n.min(50))
            .y_label_formatter(&|y| {
                let k = y.round();
                let index = n as f64 - 1.0 - k;
                match self.rows.get(index as usize) {
                    Some(r) if (y - k).abs() < 1e-6 && index >= 0.0 => r.label.clone(),
                    _ => String::new(),
                }
            })
            .x_label_formatter(&|t| ms_label(*t))
            .x_desc("time since capture")
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 12))
            .draw()?;
        let lane = 0.8 / Stage::ALL.len() as f64;
        for stage in Stage::ALL {
            let c = colour(stage);
            let k = stage.index();
            chart
                .draw_series(self.rows.iter().enumerate().filter_map(|(i, r)| {
                    let (a, b) = r.spans[k]?;
                    let top = centre(i) + 0.4 - lane * k as f64;
                    Some(Rectangle::new([(a, top), (b.max(a), top - 0.85 * lane)], c.filled()))
                }))?
                .label(stage.name())
                .legend(move |(x, y)| Rectangle::new([(x - 5, y - 5), (x + 5, y + 5)], c.filled()));
        }
        chart
            .draw_series(self.rows.iter().enumerate().filter_map(|(i, r)| {
                let t = r.plan_ms?;
                Some(PathElement::new(
                    vec![(t, centre(i) - 0.45), (t, centre(i) + 0.45)],
                    BLACK.stroke_width(2),
                ))
            }))?
            .label("plan ready")
            .legend(|(x, y)| PathElement::new(vec![(x, y - 5), (x, y + 5)], BLACK.stroke_width(2)));
        let b = self.budget_ms;
        chart
            .draw_series(DashedLineSeries::new(
                [(b, -0.5), (b, n as f64 - 0.5)],
                6,
                4,
                BUDGET.stroke_width(2),
            ))?
            .label(format!("budget {}", ms_label(b)))
            .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], BUDGET.stroke_width(2)));
        plot::legend(&mut chart, SeriesLabelPosition::UpperRight, 11)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use record::Kind;

    use crate::histogram::bin_counts;
    use crate::testing::{episode, write};
    use crate::{Histograms, Timeline, profile};

    #[test]
    fn the_charts_draw_every_episode_and_the_budget() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run <a&b>.mcap");
        let mut eps: Vec<_> = (0..4)
            .map(|i| episode(i + 1, 1_000_000_000 * (5 + i), [1.0, 100.0, 20.0, 50.0, 300.0], [0.0; 5]))
            .collect();
        eps[3].stages[4] = None;
        write(&path, Kind::Run, &eps);
        let p = profile(&record::read(&path).unwrap(), 250.0).unwrap();
        let timeline = Timeline::of(&p);
        assert_eq!(timeline.labels().len(), 4);
        assert!(timeline.labels()[3].contains("no outcome"), "{:?}", timeline.labels());
        let svg = plot::svg(&timeline).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("budget 250 ms") && svg.contains("plan ready") && svg.contains("perception"));
        assert!(svg.contains("episode 1 (success)"), "rows are named");
        let png = plot::png(&timeline).unwrap();
        assert_eq!(&png[1..4], b"PNG");

        let histograms = Histograms::of(&p);
        let captions = histograms.captions();
        assert!(captions.iter().any(|c| c.starts_with("perception: n 4")), "{captions:?}");
        assert!(captions.iter().any(|c| c.starts_with("planning (capture -> plan): n 3")), "{captions:?}");
        let svg = plot::svg(&histograms).unwrap();
        assert!(svg.contains("perception: n 4") && svg.contains("budget 250 ms"));
        // Every bin together holds every value, the extremes included.
        let values = [1.0, 2.0, 2.5, 9.0, 10.0];
        assert_eq!(bin_counts(&values, 1.0, 10.0, 5).iter().sum::<usize>(), values.len());
    }
}
