//! Charts drawn once with [plotters] and written as SVG ([`svg`]) and PNG ([`png`]) from the same
//! drawing code. Text is set in DejaVu Sans, bundled through the `dejavu` crate and registered
//! with plotters on first use, so a chart looks the same on every machine and needs no system
//! fonts.
//!
//! A chart implements [`Chart`]: its size in pixels and a `draw` generic over the backend.
//!
//! ```
//! use plot::{Chart, DrawResult, FONT};
//! use plotters::coord::{CoordTranslate, Shift};
//! use plotters::prelude::*;
//!
//! struct Line;
//! impl Chart for Line {
//!     fn size(&self) -> (u32, u32) {
//!         (320, 200)
//!     }
//!     fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
//!         root.fill(&WHITE)?;
//!         let mut chart = ChartBuilder::on(root)
//!             .caption("y = x", (FONT, 14))
//!             .x_label_area_size(30)
//!             .y_label_area_size(30)
//!             .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
//!         chart.configure_mesh().draw()?;
//!         chart.draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], &BLUE))?;
//!         Ok(())
//!     }
//! }
//! let svg = plot::svg(&Line).unwrap();
//! assert!(svg.starts_with("<svg"));
//! let png = plot::png(&Line).unwrap();
//! assert_eq!(&png[1..4], b"PNG");
//! ```

use std::sync::OnceLock;

use plotters::coord::{CoordTranslate, Shift};
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

/// The font family every chart's text names; it is the bundled DejaVu Sans.
pub const FONT: &str = "sans-serif";

/// The categorical palette (matplotlib's tab10 order), for one colour per series.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x8c, 0x56, 0x4b),
    RGBColor(0xe3, 0x77, 0xc2),
    RGBColor(0x7f, 0x7f, 0x7f),
];

/// The colour of series `i`.
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// What a chart's drawing returns.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A chart: its size and its drawing onto any plotters backend.
pub trait Chart {
    /// Width and height, pixels.
    fn size(&self) -> (u32, u32);
    /// Draws the whole chart onto `root` (it fills the background itself).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Draws `chart`'s legend at `position`, text `size` px, on a white box with a black border:
/// every chart's legend looks alike.
pub fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    size: u32,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .label_font((FONT, size))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(position)
        .draw()
}

/// Why a chart could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("drawing the chart: {0}")]
    Draw(String),
    #[error("the bundled font: {0}")]
    Font(String),
    #[error("encoding the PNG: {0}")]
    Png(#[from] png::EncodingError),
}

/// Registers the bundled font once per process.
fn font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| "DejaVu Sans is not a font plotters can read".to_string())
        })
        .clone()
        .map_err(PlotError::Font)
}

/// The chart as an SVG document.
pub fn svg(chart: &impl Chart) -> Result<String, PlotError> {
    font()?;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, chart.size()).into_drawing_area();
        chart.draw(&root).map_err(|e| PlotError::Draw(e.to_string()))?;
        root.present().map_err(|e| PlotError::Draw(e.to_string()))?;
    }
    Ok(out)
}

/// The chart as PNG bytes (8-bit RGB).
pub fn png(chart: &impl Chart) -> Result<Vec<u8>, PlotError> {
    font()?;
    let (w, h) = chart.size();
    let mut rgb = vec![0u8; 3 * w as usize * h as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        chart.draw(&root).map_err(|e| PlotError::Draw(e.to_string()))?;
        root.present().map_err(|e| PlotError::Draw(e.to_string()))?;
    }
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.write_header()?.write_image_data(&rgb)?;
    }
    Ok(out)
}
