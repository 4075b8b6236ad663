//! Tasks: a target in the pile, a shelf level and a facing, and the sentence that asks for them.
//!
//! A pile object can be a target when it is one of the six target classes, is at least
//! [`MIN_VISIBLE`] visible from the camera, and is the only one of its class in the pile (so
//! that its name is unambiguous). The sentence names it either absolutely ("the sugar box") or
//! relatively ("the heaviest object", "the lightest object"); a relative reference is used only
//! when it is true among the pile's reorientable (target-class) objects. Every sentence is one of
//! [`TEMPLATES`] in a drawn [`Wording`] (names and phrases); the wording is stored with the task
//! so that training can hold a family of templates out.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use math::Pose;
use world::catalogue::{Catalogue, ObjectClass};
use world::shelf::{Face, Level, Shelf};
use world::{PlacedObject, WorldError};

/// A target must be at least this visible from the camera (fraction of its unoccluded pixels).
pub const MIN_VISIBLE: f32 = 0.95;

/// How the sentence refers to the target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Reference {
    /// By name: "the cracker box".
    Name,
    /// "the heaviest object": the heaviest target-class object in the pile.
    Heaviest,
    /// "the lightest object": the lightest target-class object in the pile.
    Lightest,
}

pub use world::instruction::{TEMPLATES, Wording};

/// A structured task with its sentence.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    /// The sentence.
    pub prompt: String,
    /// Index of the target in the scene's pile objects.
    pub target_index: usize,
    /// The target's class.
    pub target_class: ObjectClass,
    /// How the sentence refers to it.
    pub reference: Reference,
    /// Compartment.
    pub level: Level,
    /// Facing.
    pub face: Face,
    /// The template and words the sentence uses.
    pub wording: Wording,
    /// Where the object goes on the shelf.
    pub placement: Pose,
    /// Visible fraction of the target from the camera.
    pub visible_fraction: f32,
}

/// The nouns a relative reference is said with: "the heaviest object", "the heaviest item".
pub const RELATIVE_NOUNS: [&str; 3] = ["object", "item", "thing"];

/// Writes the sentence for a task.
pub fn phrase(
    wording: Wording,
    reference: Reference,
    class: ObjectClass,
    level: Level,
    face: Face,
) -> String {
    let object = match reference {
        Reference::Name => format!("the {}", wording.pick(class.spoken_names())),
        Reference::Heaviest => format!("the heaviest {}", wording.pick(&RELATIVE_NOUNS)),
        Reference::Lightest => format!("the lightest {}", wording.pick(&RELATIVE_NOUNS)),
    };
    world::instruction::say(wording, &object, level, face)
}

/// Every sentence the generator can say for a reference to `class` at `level` and `face`.
pub fn every_phrase(reference: Reference, class: ObjectClass, level: Level, face: Face) -> Vec<String> {
    use world::instruction::{FACING_PHRASES, LEVEL_PHRASES, MAX_NAMES};
    let mut out = Vec::new();
    for template in 0..TEMPLATES.len() {
        for name in 0..MAX_NAMES {
            for level_words in 0..LEVEL_PHRASES {
                for facing in 0..FACING_PHRASES.len() {
                    let w = Wording { template, name, level: level_words, facing };
                    out.push(phrase(w, reference, class, level, face));
                }
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

/// A sentence the generator says, with what it asks for.
#[derive(Clone, Debug, PartialEq)]
pub struct Said {
    /// The sentence.
    pub sentence: String,
    /// How it refers to the target.
    pub reference: Reference,
    /// The target's class (for a relative reference, the one it is said of).
    pub class: ObjectClass,
    /// The level asked for.
    pub level: Level,
    /// The facing asked for.
    pub face: Face,
}

/// A sample of what the generator says, template by template: every template with every
/// target class by name, the heaviest and the lightest, every level and every face, the names
/// and phrases varying among them (`TEMPLATES.len()` x 8 x 12 sentences).
pub fn sample_of_phrases() -> Vec<Said> {
    let mut asked: Vec<(Reference, ObjectClass)> =
        ObjectClass::TARGETS.into_iter().map(|c| (Reference::Name, c)).collect();
    asked.push((Reference::Heaviest, ObjectClass::TARGETS[0]));
    asked.push((Reference::Lightest, ObjectClass::TARGETS[0]));
    let mut out = Vec::new();
    for template in 0..TEMPLATES.len() {
        for (o, &(reference, class)) in asked.iter().enumerate() {
            for (l, level) in Level::ALL.into_iter().enumerate() {
                for (f, face) in Face::ALL.into_iter().enumerate() {
                    let words = Wording::nth(template + TEMPLATES.len() * (o + 3 * l + 5 * f));
                    let sentence = phrase(Wording { template, ..words }, reference, class, level, face);
                    out.push(Said { sentence, reference, class, level, face });
                }
            }
        }
    }
    out
}

/// Draws a wording: every template, name and phrase alike likely.
pub fn draw_wording(rng: &mut ChaCha8Rng) -> Wording {
    use world::instruction::{FACING_PHRASES, LEVEL_PHRASES, MAX_NAMES};
    Wording {
        template: rng.random_range(0..TEMPLATES.len()),
        name: rng.random_range(0..MAX_NAMES),
        level: rng.random_range(0..LEVEL_PHRASES),
        facing: rng.random_range(0..FACING_PHRASES.len()),
    }
}

/// Indices of the pile objects that may be targets, given each object's visible fraction.
pub fn eligible_targets(objects: &[PlacedObject], visible: &[f32]) -> Vec<usize> {
    (0..objects.len())
        .filter(|&i| {
            let class = objects[i].class;
            class.is_target()
                && visible[i] >= MIN_VISIBLE
                && objects.iter().filter(|o| o.class == class).count() == 1
        })
        .collect()
}

/// The relative references that are true of `target` in this pile.
pub fn relative_references(objects: &[PlacedObject], target: usize) -> Vec<Reference> {
    let mass = objects[target].class.mass();
    let others = || objects.iter().enumerate().filter(|&(i, o)| i != target && o.class.is_target());
    let mut refs = Vec::new();
    if others().all(|(_, o)| o.class.mass() < mass) {
        refs.push(Reference::Heaviest);
    }
    if others().all(|(_, o)| o.class.mass() > mass) {
        refs.push(Reference::Lightest);
    }
    refs
}

/// Draws one task: target, reference, level, face and template from `rng`; the placement is the
/// shelf's first free spot. Levels where the object finds no spot are redrawn.
pub fn generate_task(
    catalogue: &Catalogue,
    objects: &[PlacedObject],
    visible: &[f32],
    shelf: &Shelf,
    rng: &mut ChaCha8Rng,
) -> Result<Option<Task>, WorldError> {
    let eligible = eligible_targets(objects, visible);
    if eligible.is_empty() {
        return Ok(None);
    }
    let target_index = eligible[rng.random_range(0..eligible.len())];
    let target_class = objects[target_index].class;
    let mut references = vec![Reference::Name];
    references.extend(relative_references(objects, target_index));
    let reference = references[rng.random_range(0..references.len())];
    let face = Face::ALL[rng.random_range(0..Face::ALL.len())];
    let wording = draw_wording(rng);
    let first = rng.random_range(0..Level::ALL.len());
    for k in 0..Level::ALL.len() {
        let level = Level::ALL[(first + k) % Level::ALL.len()];
        match shelf.find_placement(catalogue, target_class, level, face) {
            Ok(placement) => {
                return Ok(Some(Task {
                    prompt: phrase(wording, reference, target_class, level, face),
                    target_index,
                    target_class,
                    reference,
                    level,
                    face,
                    wording,
                    placement,
                    visible_fraction: visible[target_index],
                }));
            }
            Err(WorldError::NoPlacement { .. }) => continue,
            Err(e) => return Err(e),
        }
    }
    Err(WorldError::NoPlacement { class: target_class, level: Level::ALL[first], face })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn placed(classes: &[ObjectClass]) -> Vec<PlacedObject> {
        classes.iter().map(|&class| PlacedObject { class, pose: Pose::IDENTITY }).collect()
    }

    #[test]
    fn sentences_read_like_the_paper() {
        let s =
            phrase(Wording::CANONICAL, Reference::Name, ObjectClass::SugarBox, Level::Middle, Face::Right);
        assert_eq!(s, "Reorient the sugar box to face right and place it on the middle shelf");
        let w = Wording { template: 15, name: 1, level: 2, facing: 3 };
        let s = phrase(w, Reference::Heaviest, ObjectClass::BleachCleanser, Level::Top, Face::Back);
        assert_eq!(s, "The heaviest item should go on the highest shelf, with its label facing back");
        let s = phrase(w, Reference::Name, ObjectClass::PowerDrill, Level::Bottom, Face::Left);
        assert_eq!(s, "The electric drill should go on the lowest shelf, with its label facing left");
    }

    #[test]
    fn targets_must_be_visible_unique_and_reorientable() {
        use ObjectClass as C;
        let objects = placed(&[C::SugarBox, C::SugarBox, C::CrackerBox, C::WoodBlock, C::PowerDrill]);
        let visible = [1.0, 1.0, 1.0, 1.0, 0.9];
        // Sugar boxes are ambiguous, the wood block is a distractor, the drill is occluded.
        assert_eq!(eligible_targets(&objects, &visible), vec![2]);
    }

    #[test]
    fn relative_references_only_when_true() {
        use ObjectClass as C;
        // Among target classes: bleach 1.131 > drill 0.895 > pitcher 0.244. The wood block (a
        // distractor) does not count.
        let objects = placed(&[C::PitcherBase, C::BleachCleanser, C::PowerDrill, C::GelatinBox]);
        assert_eq!(relative_references(&objects, 1), vec![Reference::Heaviest]);
        assert_eq!(relative_references(&objects, 0), vec![Reference::Lightest]);
        assert!(relative_references(&objects, 2).is_empty());
    }
}
