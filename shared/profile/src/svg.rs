//! A small hand-written SVG writer (rectangles, lines, text, all escaped), axis ticks and the
//! stages' colours, shared by the timeline, the histogram and `reorient bench`'s chart.

use std::fmt::Write;

use crate::stage::Stage;

/// An SVG document being written.
pub struct Svg {
    out: String,
}

impl Svg {
    /// A `width` x `height` px document on a white background.
    pub fn new(width: f64, height: f64) -> Svg {
        let mut out = String::new();
        let _ = writeln!(
            out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"#
        );
        let _ =
            writeln!(out, r##"<rect x="0" y="0" width="{width:.0}" height="{height:.0}" fill="#ffffff"/>"##);
        Svg { out }
    }

    /// A filled rectangle, with a hover title.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, title: Option<&str>) {
        let _ =
            write!(self.out, r#"<rect x="{x:.2}" y="{y:.2}" width="{w:.2}" height="{h:.2}" fill="{fill}""#);
        match title {
            Some(t) => {
                let _ = writeln!(self.out, "><title>{}</title></rect>", escape(t));
            }
            None => self.out.push_str("/>\n"),
        }
    }

    /// A line, solid or dashed.
    pub fn line(&mut self, (x1, y1): (f64, f64), (x2, y2): (f64, f64), stroke: &str, dashed: bool) {
        let dash = if dashed { r#" stroke-dasharray="4 3""# } else { "" };
        let _ = writeln!(
            self.out,
            r#"<line x1="{x1:.2}" y1="{y1:.2}" x2="{x2:.2}" y2="{y2:.2}" stroke="{stroke}" stroke-width="1"{dash}/>"#
        );
    }

    /// Text at (x, y) of `size` px; `anchor` is `start`, `middle` or `end`.
    pub fn text(&mut self, (x, y): (f64, f64), size: f64, anchor: &str, fill: &str, text: &str) {
        let _ = writeln!(
            self.out,
            r#"<text x="{x:.2}" y="{y:.2}" font-size="{size:.0}" text-anchor="{anchor}" fill="{fill}">{}</text>"#,
            escape(text)
        );
    }

    /// The finished document.
    pub fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

/// `text` with XML's special characters escaped.
pub(crate) fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// About `target` round tick values (1, 2 or 5 times a power of ten apart) within `lo..=hi`.
pub fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let range = hi - lo;
    if !(range.is_finite() && range > 0.0) {
        return vec![lo];
    }
    let rough = range / target.max(1) as f64;
    let power = 10f64.powf(rough.log10().floor());
    let step =
        [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * power).find(|s| *s >= rough).unwrap_or(10.0 * power);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label: `250 ms`, `1.5 ms`, `0.02 ms`.
pub fn ms_label(ms: f64) -> String {
    if ms.abs() >= 10.0 || ms == 0.0 {
        format!("{ms:.0} ms")
    } else if ms.abs() >= 1.0 {
        format!("{ms:.1} ms")
    } else {
        format!("{ms:.2} ms")
    }
}

/// The colour a stage is drawn in.
pub(crate) fn color(stage: Stage) -> &'static str {
    match stage {
        Stage::Camera => "#7f7f7f",
        Stage::Perception => "#1f77b4",
        Stage::Grasp => "#2ca02c",
        Stage::Sampler => "#9467bd",
        Stage::Executor => "#ff7f0e",
    }
}

/// The budget line's colour.
pub const BUDGET: &str = "#d62728";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        // Table: range and about 5 ticks -> the ticks.
        for (lo, hi, want) in [
            (0.0, 1000.0, vec![0.0, 200.0, 400.0, 600.0, 800.0, 1000.0]),
            (0.0, 9.0, vec![0.0, 2.0, 4.0, 6.0, 8.0]),
            (12.0, 13.0, vec![12.0, 12.2, 12.4, 12.6, 12.8, 13.0]),
            (5.0, 5.0, vec![5.0]),
        ] {
            let got = ticks(lo, hi, 5);
            assert_eq!(got.len(), want.len(), "{lo}..{hi}: {got:?}");
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-9, "{lo}..{hi}: {got:?}");
            }
        }
    }

    #[test]
    fn text_is_escaped() {
        let mut svg = Svg::new(10.0, 10.0);
        svg.text((1.0, 2.0), 10.0, "start", "#000", "a<b & \"c\"");
        let doc = svg.finish();
        assert!(doc.contains("a&lt;b &amp; &quot;c&quot;"), "{doc}");
        assert!(doc.starts_with("<svg ") && doc.ends_with("</svg>\n"));
        assert_eq!(ms_label(250.0), "250 ms");
        assert_eq!(ms_label(1.5), "1.5 ms");
    }
}
