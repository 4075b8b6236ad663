//! Perception: an RGB-D frame and a sentence -> the target, its mask, the placement, Phi.
//!
//! Only what a real robot has goes in: the camera frame, the prompt, and the shelf map (the
//! shelf is a mapped fixture outside the camera's view; where an object fits on it comes from
//! the map, not from the image). The scene-task network picks the target; it always outputs
//! some class, so its answer is accepted only when
//! - the prompt is not empty and names a catalogue object or a relative reference
//!   ("heaviest", "lightest"),
//! - an object the prompt names is the class the network picked,
//! - the class probability is at least [`MIN_CONFIDENCE`], and
//! - the predicted mask has at least [`MIN_MASK_PIXELS`] pixels.
//!
//! Otherwise the result is "no target" with the reason.

use models::{ModelError, SceneTask, TextEncoder};
use vision::{CameraModel, HeightmapGrid, heightmap_from_depth};
use world::{Catalogue, Face, Level, ObjectClass, Shelf};

use crate::PlannerError;

/// Lowest softmax probability of the chosen class.
pub const MIN_CONFIDENCE: f32 = 0.5;
/// Fewest predicted target pixels (the smallest target, seen end-on, covers ~300).
pub const MIN_MASK_PIXELS: usize = 50;

/// Perception's answer.
#[derive(Debug, Clone)]
pub struct Perceived {
    /// The target's class, or None with `reason` set.
    pub target: Option<ObjectClass>,
    /// Softmax probability of the predicted class.
    pub confidence: f32,
    /// The predicted class even when rejected (for reports).
    pub predicted: ObjectClass,
    pub level: Level,
    pub face: Face,
    /// Predicted target pixels: logit above [`Perceived::mask_threshold`].
    pub mask: Vec<bool>,
    pub mask_pixels: usize,
    /// The network's per-pixel mask logits (row-major, the camera's image).
    pub mask_logits: Vec<f32>,
    /// The logit above which a pixel is in `mask`: 0 (the network's decision boundary) unless
    /// the pose estimate needed another threshold ([`crate::estimate_target`]).
    pub mask_threshold: f32,
    /// Phi, [301 x 64].
    pub phi: Vec<f32>,
    /// 128 x 128 heightmap (m above the table, NaN unobserved).
    pub heightmap: Vec<f32>,
    /// The placement pose on the shelf (target class, level and face, the first free spot of
    /// the shelf map); None when there is no target or no free spot.
    pub placement: Option<math::Pose>,
    /// Why there is no target.
    pub reason: Option<String>,
}

/// The text encoder and the scene-task network.
pub struct Perceiver {
    pub text: TextEncoder,
    pub scene_task: SceneTask,
}

fn softmax_argmax(logits: &[f32]) -> (usize, f32) {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let exp: Vec<f32> = logits.iter().map(|l| (l - max).exp()).collect();
    let sum: f32 = exp.iter().sum();
    let (i, e) =
        exp.iter().enumerate().fold((0, f32::NEG_INFINITY), |b, (i, &e)| if e > b.1 { (i, e) } else { b });
    (i, e / sum)
}

/// Catalogue objects the sentence names (spoken names and ids, e.g. "sugar box", "004_sugar_box").
pub fn named_classes(prompt: &str) -> Vec<ObjectClass> {
    let text = prompt.to_ascii_lowercase().replace('_', " ");
    ObjectClass::ALL
        .into_iter()
        .filter(|c| {
            let spoken = c.spoken_name().to_ascii_lowercase();
            let id = c.ycb_id()[4..].replace('_', " ");
            text.contains(&spoken) || text.contains(&id)
        })
        .collect()
}

/// A relative reference in a prompt ("the heaviest object"), and the span it covers.
#[derive(Clone, Debug, PartialEq)]
pub struct RelativeReference {
    /// "lightest" rather than "heaviest".
    pub lightest: bool,
    /// The words as written ("heaviest object").
    pub phrase: String,
    /// Byte range of `phrase` in the prompt.
    span: std::ops::Range<usize>,
}

impl RelativeReference {
    /// Nouns a reference may end in ("the heaviest object", "the lightest one").
    const NOUNS: [&'static str; 4] = ["object", "one", "item", "thing"];

    /// The first "heaviest" or "lightest" in `prompt`, with the noun after it if there is one.
    pub fn in_prompt(prompt: &str) -> Option<Self> {
        let lower = prompt.to_ascii_lowercase();
        let (start, lightest) = [("heaviest", false), ("lightest", true)]
            .into_iter()
            .filter_map(|(word, lightest)| lower.find(word).map(|i| (i, lightest)))
            .min()?;
        let mut end = start + "heaviest".len();
        let rest = &lower[end..];
        let trimmed = rest.trim_start();
        if let Some(noun) = Self::NOUNS.into_iter().find(|n| {
            trimmed.starts_with(n) && !trimmed[n.len()..].starts_with(|c: char| c.is_ascii_alphanumeric())
        }) {
            end += rest.len() - trimmed.len() + noun.len();
        }
        Some(RelativeReference { lightest, phrase: prompt[start..end].to_string(), span: start..end })
    }

    /// `prompt` with the reference replaced by `class`'s spoken name ("the sugar box").
    pub fn naming(&self, prompt: &str, class: ObjectClass) -> String {
        format!("{}{}{}", &prompt[..self.span.start], class.spoken_name(), &prompt[self.span.end..])
    }
}

fn has_relative_reference(prompt: &str) -> bool {
    RelativeReference::in_prompt(prompt).is_some()
}

/// The pixels whose logit is above `threshold`, and their count.
pub fn mask_above(logits: &[f32], threshold: f32) -> (Vec<bool>, usize) {
    let mask: Vec<bool> = logits.iter().map(|&l| l > threshold).collect();
    let pixels = mask.iter().filter(|&&m| m).count();
    (mask, pixels)
}

/// The pile's heightmap seen in a depth image (m above the table, NaN unobserved).
fn pile_heightmap(depth: &[f32], camera: &CameraModel) -> Result<Vec<f32>, PlannerError> {
    Ok(heightmap_from_depth(depth, camera, &HeightmapGrid::pile())
        .map_err(|e| PlannerError::Input(format!("heightmap: {e}")))?
        .heights)
}

impl Perceiver {
    pub fn new(text: TextEncoder, scene_task: SceneTask) -> Self {
        Perceiver { text, scene_task }
    }

    pub fn perceive(
        &mut self,
        rgb: &[u8],
        depth: &[f32],
        camera: &CameraModel,
        prompt: &str,
        shelf: &Shelf,
        catalogue: &Catalogue,
    ) -> Result<Perceived, PlannerError> {
        let heightmap = pile_heightmap(depth, camera)?;
        self.perceive_on(heightmap, rgb, depth, prompt, shelf, catalogue)
    }

    /// [`Perceiver::perceive`] for each of `prompts` on one frame (its heightmap made once).
    pub fn perceive_each(
        &mut self,
        rgb: &[u8],
        depth: &[f32],
        camera: &CameraModel,
        prompts: &[String],
        shelf: &Shelf,
        catalogue: &Catalogue,
    ) -> Result<Vec<Perceived>, PlannerError> {
        let heightmap = pile_heightmap(depth, camera)?;
        prompts.iter().map(|p| self.perceive_on(heightmap.clone(), rgb, depth, p, shelf, catalogue)).collect()
    }

    fn perceive_on(
        &mut self,
        heightmap: Vec<f32>,
        rgb: &[u8],
        depth: &[f32],
        prompt: &str,
        shelf: &Shelf,
        catalogue: &Catalogue,
    ) -> Result<Perceived, PlannerError> {
        let embedding = self.text.embed(prompt)?;
        let out = self.scene_task.run(rgb, depth, &embedding)?;
        let (ci, confidence) = softmax_argmax(&out.class_logits);
        let predicted = *ObjectClass::ALL.get(ci).ok_or_else(|| {
            PlannerError::Model(ModelError::Input(format!(
                "scene-task class index {ci} outside the catalogue"
            )))
        })?;
        let level = Level::ALL[softmax_argmax(&out.level_logits).0.min(2)];
        let face = Face::ALL[softmax_argmax(&out.face_logits).0.min(3)];
        let (mask, mask_pixels) = mask_above(&out.mask_logits, 0.0);
        let named = named_classes(prompt);
        let reason = if prompt.trim().is_empty() {
            Some("the prompt is empty".to_string())
        } else if named.is_empty() && !has_relative_reference(prompt) {
            Some(format!(
                "the prompt {prompt:?} names no known object (and no heaviest / lightest reference)"
            ))
        } else if !named.is_empty() && !named.contains(&predicted) {
            let names: Vec<&str> = named.iter().map(|c| c.ycb_id()).collect();
            Some(format!(
                "the prompt names {} but the scene-task network found {} (p = {confidence:.2}): not in view",
                names.join(", "),
                predicted.ycb_id()
            ))
        } else if confidence < MIN_CONFIDENCE {
            Some(format!(
                "uncertain target: {} with p = {confidence:.2} < {MIN_CONFIDENCE}",
                predicted.ycb_id()
            ))
        } else if mask_pixels < MIN_MASK_PIXELS {
            Some(format!("no visible target: {mask_pixels} mask pixels < {MIN_MASK_PIXELS}"))
        } else {
            None
        };
        // The placement is looked up only for an accepted target; without a free spot there is
        // nothing to plan for either.
        let placement = match reason {
            None => shelf.find_placement(catalogue, predicted, level, face).ok(),
            Some(_) => None,
        };
        let reason = reason.or_else(|| {
            placement.is_none().then(|| {
                format!(
                    "no free spot for {} on the {} shelf facing {}",
                    predicted.ycb_id(),
                    level.name(),
                    face.name()
                )
            })
        });
        let target = reason.is_none().then_some(predicted);
        Ok(Perceived {
            target,
            confidence,
            predicted,
            level,
            face,
            mask,
            mask_pixels,
            mask_logits: out.mask_logits,
            mask_threshold: 0.0,
            phi: out.phi,
            heightmap,
            placement,
            reason,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_in_prompts() {
        assert_eq!(named_classes("Reorient the sugar box to face right"), vec![ObjectClass::SugarBox]);
        assert!(named_classes("place the banana on the top shelf").is_empty());
        assert!(has_relative_reference("the HEAVIEST object"));
    }

    #[test]
    fn a_relative_reference_is_replaced_by_a_name() {
        let prompt = "Turn the Heaviest object to face left, then put it on the middle shelf";
        let r = RelativeReference::in_prompt(prompt).unwrap();
        assert!(!r.lightest);
        assert_eq!(r.phrase, "Heaviest object");
        assert_eq!(
            r.naming(prompt, ObjectClass::SugarBox),
            "Turn the sugar box to face left, then put it on the middle shelf"
        );
        let prompt = "put the lightest one on the top shelf";
        let r = RelativeReference::in_prompt(prompt).unwrap();
        assert!(r.lightest);
        assert_eq!(r.naming(prompt, ObjectClass::PitcherBase), "put the pitcher on the top shelf");
        // A word that only begins like a noun is not taken with it.
        let prompt = "the lightest onesie";
        assert_eq!(RelativeReference::in_prompt(prompt).unwrap().phrase, "lightest");
        assert!(RelativeReference::in_prompt("the sugar box").is_none());
    }

    #[test]
    fn softmax_picks_the_largest() {
        let (i, p) = softmax_argmax(&[0.0, 2.0, 1.0]);
        assert_eq!(i, 1);
        assert!((p - 0.665).abs() < 1e-3);
    }
}
