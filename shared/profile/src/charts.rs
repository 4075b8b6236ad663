//! The stages' colours and the charts' shared pieces.

use plotters::style::RGBColor;

use crate::stage::Stage;

/// The colour a stage is drawn in.
pub(crate) fn colour(stage: Stage) -> RGBColor {
    match stage {
        Stage::Camera => RGBColor(0x7f, 0x7f, 0x7f),
        Stage::Perception => RGBColor(0x1f, 0x77, 0xb4),
        Stage::Grasp => RGBColor(0x2c, 0xa0, 0x2c),
        Stage::Sampler => RGBColor(0x94, 0x67, 0xbd),
        Stage::Executor => RGBColor(0xff, 0x7f, 0x0e),
    }
}

/// The budget line's colour.
pub const BUDGET: RGBColor = RGBColor(0xd6, 0x27, 0x28);

/// A duration for an axis or a caption: whole ms from 10 ms, finer below.
pub fn ms_label(ms: f64) -> String {
    if ms.abs() >= 10.0 || ms == 0.0 {
        format!("{ms:.0} ms")
    } else if ms.abs() >= 1.0 {
        format!("{ms:.1} ms")
    } else {
        format!("{ms:.2} ms")
    }
}
