//! Perception: an RGB-D frame and a sentence -> the target, its mask, the placement, Phi.
//!
//! Only what a real robot has goes in: the camera frame, the prompt, and the shelf map (the
//! shelf is a mapped fixture outside the camera's view; where an object fits on it comes from
//! the map, not from the image). The sentence is first read by the text encoder
//! ([`crate::grounding`]: which object, or which relative reference, which level and face) and
//! restated as the template sentence the scene-task network was trained on; the network,
//! asked that sentence, picks the target. It always outputs some class, so its answer is
//! accepted only when
//! - the sentence names a catalogue object the robot reorients, or a relative reference,
//! - the network picked the class the sentence names,
//! - the class probability is at least [`MIN_CONFIDENCE`], and
//! - the predicted mask has at least [`MIN_MASK_PIXELS`] pixels.
//!
//! Otherwise the result is "no target" with the reason. Whether a named object is really in
//! the pile is the pose estimate's to say ([`crate::Sight`]).

use models::{Manifest, ModelError, SceneTask, SceneTaskOutput, TextEncoder, Warming};

use crate::grounding::{Extreme, Grounder, MIN_OBJECT_SIMILARITY, Reading, Referent, restatements};
use vision::{CameraModel, HeightmapGrid, heightmap_from_depth};
use world::{Catalogue, Face, Level, ObjectClass, Shelf};

use crate::{Laps, PlannerError};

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
    /// What the sentence was read as asking.
    pub reading: Reading,
    /// The sentence the scene-task network was asked (the reading restated, or the prompt as
    /// given when it names nothing the network knows).
    pub asked: String,
}

/// The text encoder, the grounding's lexicon and the scene-task network.
pub struct Perceiver {
    pub text: TextEncoder,
    pub grounder: Grounder,
    pub scene_task: SceneTask,
    /// A second copy of the network, for the second core: a relative reference asks it once
    /// per object ([`Perceiver::with_twin`]).
    twin: Option<SceneTask>,
    /// The sentences a reading is restated as, being embedded on another thread.
    warming: Option<Warming>,
    /// Where the calls since the caller last cleared it spent their time.
    pub laps: Laps,
}

/// What the network is asked, and why the answer cannot count, if it cannot.
struct Question {
    asked: String,
    named: Option<ObjectClass>,
    unanswerable: Option<String>,
    embedding: Vec<f32>,
}

fn softmax_argmax(logits: &[f32]) -> (usize, f32) {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let exp: Vec<f32> = logits.iter().map(|l| (l - max).exp()).collect();
    let sum: f32 = exp.iter().sum();
    let (i, e) =
        exp.iter().enumerate().fold((0, f32::NEG_INFINITY), |b, (i, &e)| if e > b.1 { (i, e) } else { b });
    (i, e / sum)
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
    pub fn new(mut text: TextEncoder, scene_task: SceneTask) -> Result<Self, PlannerError> {
        let grounder = Grounder::new(&mut text)?;
        Ok(Perceiver { text, grounder, scene_task, twin: None, warming: None, laps: Laps::default() })
    }

    /// `twin`, a second copy of the scene-task network, asks a relative reference's objects
    /// on the second core.
    pub fn with_twin(mut self, twin: SceneTask) -> Self {
        self.twin = Some(twin);
        self
    }

    /// Embeds, on another thread, every sentence a reading can be restated as
    /// ([`crate::grounding::restatements`]), so that asking the network costs no encoder call
    /// once [`Perceiver::finish_warm_up`] has waited for them (the rest of the opening goes on
    /// meanwhile).
    pub fn with_warm_up(mut self, manifest: &Manifest, threads: usize) -> Self {
        self.warming = Some(self.text.warm_up(manifest, threads, restatements()));
        self
    }

    /// Waits for [`Perceiver::with_warm_up`]'s sentences: a perceiver that is ready is warm,
    /// and the first frames are timed as the later ones.
    pub fn finish_warm_up(&mut self) {
        if let Some(warming) = self.warming.take() {
            self.text.finish_warm(warming);
        }
    }

    /// What `prompt` asks for.
    pub fn read(&mut self, prompt: &str) -> Result<Reading, PlannerError> {
        Ok(self.laps.time("read the sentence", || self.grounder.read(&mut self.text, prompt))?)
    }

    /// The prompt read, restated and asked of the network.
    pub fn perceive(
        &mut self,
        rgb: &[u8],
        depth: &[f32],
        camera: &CameraModel,
        prompt: &str,
        shelf: &Shelf,
        catalogue: &Catalogue,
    ) -> Result<Perceived, PlannerError> {
        let reading = self.read(prompt)?;
        self.perceive_read(rgb, depth, camera, prompt, &reading, shelf, catalogue)
    }

    /// [`Perceiver::perceive`] of a prompt already read as `reading`.
    #[allow(clippy::too_many_arguments)]
    pub fn perceive_read(
        &mut self,
        rgb: &[u8],
        depth: &[f32],
        camera: &CameraModel,
        prompt: &str,
        reading: &Reading,
        shelf: &Shelf,
        catalogue: &Catalogue,
    ) -> Result<Perceived, PlannerError> {
        let heightmap = self.laps.time("heightmap", || pile_heightmap(depth, camera))?;
        self.perceive_on(heightmap, rgb, depth, prompt, reading, None, shelf, catalogue)
    }

    /// [`Perceiver::perceive`] of `reading` restated for each of `classes` in turn (a relative
    /// reference tried as each object), on one frame (its heightmap made once); each answer's
    /// placement is looked up when it is [`Unplaced::placed`].
    #[allow(clippy::too_many_arguments)]
    pub fn perceive_as_each(
        &mut self,
        rgb: &[u8],
        depth: &[f32],
        camera: &CameraModel,
        prompt: &str,
        reading: &Reading,
        classes: &[ObjectClass],
    ) -> Result<Vec<Unplaced>, PlannerError> {
        let heightmap = self.laps.time("heightmap", || pile_heightmap(depth, camera))?;
        let questions: Vec<Question> =
            classes.iter().map(|&c| self.question(prompt, reading, Some(c))).collect::<Result<_, _>>()?;
        // One network per core, each on its half of the questions (the same weights and kernels,
        // so the answers are those of one network asked in turn).
        let (scene_task, twin) = (&mut self.scene_task, &mut self.twin);
        let outs: Vec<SceneTaskOutput> = self.laps.time("scene-task network", || match twin {
            Some(twin) if questions.len() > 1 => {
                let (first, second) = questions.split_at(questions.len().div_ceil(2));
                let ask =
                    |net: &mut SceneTask, qs: &[Question]| -> Result<Vec<SceneTaskOutput>, ModelError> {
                        qs.iter().map(|q| net.run(rgb, depth, &q.embedding)).collect()
                    };
                let (a, b) = std::thread::scope(|s| {
                    let b = s.spawn(|| ask(twin, second));
                    (ask(scene_task, first), b.join())
                });
                let b = b.map_err(|_| {
                    ModelError::Input("the second scene-task network's thread panicked".into())
                })?;
                Ok::<_, ModelError>(a?.into_iter().chain(b?).collect())
            }
            _ => questions.iter().map(|q| scene_task.run(rgb, depth, &q.embedding)).collect(),
        })?;
        questions
            .into_iter()
            .zip(outs)
            .map(|(q, out)| self.judged(q, out, heightmap.clone(), reading))
            .collect()
    }

    /// Why `reading` of `prompt` leaves nothing to ask the network about, if it does.
    fn unanswerable(prompt: &str, reading: &Reading, as_class: Option<ObjectClass>) -> Option<String> {
        if prompt.trim().is_empty() {
            return Some("the prompt is empty".to_string());
        }
        match (reading.referent, as_class) {
            (_, Some(_)) => None,
            (None, None) => Some(format!(
                "the prompt {prompt:?} names no known object (its nearest words, {:?}, are {:.2} like a \
                 catalogue object or a relative reference, below {MIN_OBJECT_SIMILARITY})",
                reading.object_words, reading.object_similarity
            )),
            (Some(Referent::Named(c)), None) if !c.is_target() => {
                Some(format!("{} is not one of the objects the robot reorients", c.ycb_id()))
            }
            (Some(Referent::Extreme(e @ (Extreme::Largest | Extreme::Smallest))), None) => Some(format!(
                "\"{}\" compares the objects' {}: it is resolved with each object's pose estimate (the perception process), not by the network alone",
                e.name(),
                e.property().name()
            )),
            (Some(_), None) => None,
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn perceive_on(
        &mut self,
        heightmap: Vec<f32>,
        rgb: &[u8],
        depth: &[f32],
        prompt: &str,
        reading: &Reading,
        as_class: Option<ObjectClass>,
        shelf: &Shelf,
        catalogue: &Catalogue,
    ) -> Result<Perceived, PlannerError> {
        let q = self.question(prompt, reading, as_class)?;
        let out = self.laps.time("scene-task network", || self.scene_task.run(rgb, depth, &q.embedding))?;
        let unplaced = self.judged(q, out, heightmap, reading)?;
        Ok(self.laps.time("placement", || unplaced.placed(shelf, catalogue)))
    }

    /// What the network is asked for `reading` of `prompt` (as `as_class`, if given).
    fn question(
        &mut self,
        prompt: &str,
        reading: &Reading,
        as_class: Option<ObjectClass>,
    ) -> Result<Question, PlannerError> {
        let unanswerable = Self::unanswerable(prompt, reading, as_class);
        let asked = match (unanswerable.is_some(), as_class) {
            (false, Some(c)) => reading.restated_for(c),
            (false, None) => reading.restated().unwrap_or_else(|| prompt.to_string()),
            (true, _) => prompt.to_string(),
        };
        let named = as_class.or(match reading.referent {
            Some(Referent::Named(c)) => Some(c),
            _ => None,
        });
        if let Some(warming) = self.warming.take() {
            self.warming = self.text.take_warm(warming);
        }
        let embedding = self.laps.time("text encoder: the sentence asked", || self.text.embed(&asked))?;
        Ok(Question { asked, named, unanswerable, embedding })
    }

    /// The network's answer `out` to `q`, accepted or refused with the reason, before its
    /// placement is looked up.
    fn judged(
        &self,
        q: Question,
        out: SceneTaskOutput,
        heightmap: Vec<f32>,
        reading: &Reading,
    ) -> Result<Unplaced, PlannerError> {
        let Question { asked, named, unanswerable, .. } = q;
        let (ci, confidence) = softmax_argmax(&out.class_logits);
        let predicted = *ObjectClass::ALL.get(ci).ok_or_else(|| {
            PlannerError::Model(ModelError::Input(format!(
                "scene-task class index {ci} outside the catalogue"
            )))
        })?;
        let level = Level::ALL[softmax_argmax(&out.level_logits).0.min(2)];
        let face = Face::ALL[softmax_argmax(&out.face_logits).0.min(3)];
        let (mask, mask_pixels) = mask_above(&out.mask_logits, 0.0);
        let reason = if let Some(why) = unanswerable {
            Some(why)
        } else if named.is_some_and(|c| c != predicted) {
            Some(format!(
                "the prompt names {} but the scene-task network found {} (p = {confidence:.2}): not in view",
                named.map_or("", |c| c.ycb_id()),
                predicted.ycb_id()
            ))
        } else if confidence < MIN_CONFIDENCE {
            Some(format!(
                "uncertain target: {} with p = {confidence:.2} < {MIN_CONFIDENCE}",
                predicted.ycb_id()
            ))
        } else if mask_pixels < MIN_MASK_PIXELS {
            Some(format!(
                "no visible target: {} has {mask_pixels} mask pixels < {MIN_MASK_PIXELS}",
                predicted.ycb_id()
            ))
        } else {
            None
        };
        let target = reason.is_none().then_some(predicted);
        Ok(Unplaced(Perceived {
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
            placement: None,
            reason,
            reading: reading.clone(),
            asked,
        }))
    }
}

/// A perception whose placement is not looked up yet ([`Perceiver::perceive_as_each`]): the
/// search for a free, reachable spot on the shelf costs as much as a network call, and a
/// relative reference needs it only for the objects its choice asks about.
#[derive(Debug, Clone)]
pub struct Unplaced(Perceived);

impl Unplaced {
    /// The network's per-pixel mask logits.
    pub fn mask_logits(&self) -> &[f32] {
        &self.0.mask_logits
    }

    /// The perception with its placement: for an accepted target the first free spot of the
    /// shelf map for its class, level and face; without one the target is refused.
    pub fn placed(self, shelf: &Shelf, catalogue: &Catalogue) -> Perceived {
        let mut p = self.0;
        let Some(class) = p.target else { return p };
        p.placement = shelf.find_placement(catalogue, class, p.level, p.face).ok();
        if p.placement.is_none() {
            p.reason = Some(format!(
                "no free spot for {} on the {} shelf facing {}",
                class.ycb_id(),
                p.level.name(),
                p.face.name()
            ));
            p.target = None;
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(referent: Option<Referent>) -> Reading {
        Reading {
            referent,
            level: Level::Top,
            face: Face::Left,
            object_similarity: 0.4,
            object_words: "pear".into(),
        }
    }

    #[test]
    fn sentences_the_network_cannot_answer_are_refused_with_the_reason() {
        let why = |prompt: &str, r: Option<Referent>| Perceiver::unanswerable(prompt, &reading(r), None);
        assert_eq!(why("  ", Some(Referent::Named(ObjectClass::SugarBox))).unwrap(), "the prompt is empty");
        let unknown = why("the pear up high", None).unwrap();
        assert!(unknown.contains("names no known object") && unknown.contains("\"pear\""), "{unknown}");
        let fixed = why("the tuna can up high", Some(Referent::Named(ObjectClass::TunaFishCan))).unwrap();
        assert!(fixed.contains("007_tuna_fish_can") && fixed.contains("not one of the objects"), "{fixed}");
        let size = why("the biggest one", Some(Referent::Extreme(Extreme::Largest))).unwrap();
        assert!(size.contains("size") && size.contains("pose"), "{size}");
        assert!(why("the sugar box", Some(Referent::Named(ObjectClass::SugarBox))).is_none());
        assert!(why("the heaviest one", Some(Referent::Extreme(Extreme::Heaviest))).is_none());
        // Tried as a named class, a size reference is a question the network can answer.
        let r = reading(Some(Referent::Extreme(Extreme::Largest)));
        assert!(Perceiver::unanswerable("the biggest one", &r, Some(ObjectClass::PitcherBase)).is_none());
    }

    #[test]
    fn softmax_picks_the_largest() {
        let (i, p) = softmax_argmax(&[0.0, 2.0, 1.0]);
        assert_eq!(i, 1);
        assert!((p - 0.665).abs() < 1e-3);
    }
}
