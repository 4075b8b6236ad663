//! Colour without shading: chromaticity, and which of a model's colours a pixel shows.
//!
//! The renderer shades every colour by a Lambertian factor, so one face spans a range of
//! brightness; `rgb / (r + g + b)` does not change with it.

use world::ObjectModel;
use world::catalogue::FRONT;

/// Below this channel sum a colour is too dark for its chromaticity to mean much.
const DARK: u32 = 24;
/// Chromaticity (L1) within which a pixel shows a model colour.
pub(crate) const MATCH: f32 = 0.15;
/// Brightness ratio beyond which an observed and a rendered colour differ.
const BRIGHTNESS: f32 = 0.75;
/// A surface normal within ~25 deg of the front direction shows the label colour (as the
/// world's renderer draws it).
pub(crate) const LABEL_COS: f32 = 0.9;

/// Which of the model's colours an observed pixel shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ColourClass {
    /// A body colour, not the label's.
    Body,
    /// The label colour.
    Label,
    /// Too dark, in between, or the label and body colours look alike.
    Unknown,
}

/// `rgb / (r + g + b)`; `None` for colours too dark to tell.
pub(crate) fn chroma(c: &[u8]) -> Option<[f32; 3]> {
    let sum = c[0] as u32 + c[1] as u32 + c[2] as u32;
    (sum >= DARK).then(|| {
        let s = 1.0 / sum as f32;
        [c[0] as f32 * s, c[1] as f32 * s, c[2] as f32 * s]
    })
}

pub(crate) fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] - b[0]).abs() + (a[1] - b[1]).abs() + (a[2] - b[2]).abs()
}

/// Whether an observed and a rendered colour differ: in chromaticity, or in brightness by more
/// than [`BRIGHTNESS`] (the render shades a candidate's faces as the observation's, so at the
/// right pose brightness agrees too; this tells a label from a body of the same hue). Dark
/// colours never differ.
pub(crate) fn colours_differ(a: &[u8], b: &[u8]) -> bool {
    let sum = |c: &[u8]| (c[0] as u32 + c[1] as u32 + c[2] as u32) as f32;
    match (chroma(a), chroma(b)) {
        (Some(x), Some(y)) => {
            let ratio = sum(a) / sum(b);
            distance(x, y) > MATCH || !(BRIGHTNESS..=1.0 / BRIGHTNESS).contains(&ratio)
        }
        _ => false,
    }
}

/// Whether a surface point of `model` with object-frame normal `normal` on a labelled part
/// shows the label colour.
pub(crate) fn shows_label(labelled: bool, normal: math::Vector) -> bool {
    labelled && normal.dot(FRONT) > LABEL_COS
}

/// Classifies pixels by the nearest of a model's colours.
pub(crate) struct Palette {
    label: Option<[f32; 3]>,
    body: Vec<[f32; 3]>,
}

impl Palette {
    pub(crate) fn new(model: &ObjectModel) -> Self {
        let label = chroma(&model.label_colour);
        let body = model.parts.iter().filter_map(|p| chroma(&p.colour)).collect();
        Self { label, body }
    }

    /// The class of pixel colour `c`: a match to one side that is clearly nearer than the other.
    pub(crate) fn classify(&self, c: &[u8]) -> ColourClass {
        let (Some(c), Some(label)) = (chroma(c), self.label) else { return ColourClass::Unknown };
        let to_label = distance(c, label);
        let to_body = self.body.iter().map(|&b| distance(c, b)).fold(f32::INFINITY, f32::min);
        if to_label < MATCH && to_label < 0.5 * to_body {
            ColourClass::Label
        } else if to_body < MATCH && to_body < 0.5 * to_label {
            ColourClass::Body
        } else {
            ColourClass::Unknown
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::{Catalogue, ObjectClass};

    #[test]
    fn shaded_colours_keep_their_class() {
        let cat = Catalogue::builtin();
        let model = cat.model(ObjectClass::CrackerBox);
        let palette = Palette::new(model);
        for shade in [0.35f32, 0.6, 1.0] {
            let dim = |c: [u8; 3]| c.map(|x| (x as f32 * shade).round() as u8);
            assert_eq!(palette.classify(&dim(model.label_colour)), ColourClass::Label);
            assert_eq!(palette.classify(&dim(model.parts[0].colour)), ColourClass::Body);
        }
        assert_eq!(palette.classify(&[5, 5, 5]), ColourClass::Unknown);
        assert!(colours_differ(&model.label_colour, &model.parts[0].colour));
        assert!(!colours_differ(&[100, 50, 25], &[110, 55, 27]));
        // Same hue, different brightness: the wood block's label.
        assert!(colours_differ(&[100, 50, 25], &[200, 100, 50]));
    }
}
