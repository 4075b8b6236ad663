//! The sentences tasks are asked in: the data generator's templates, which the scene-task
//! network is trained on, and the one the robot restates any instruction in once it has read
//! what the instruction asks for (`planner::grounding`).
//!
//! A sentence is a [`Template`] filled in with a [`Wording`]: which template, which of the
//! object's names, which way of saying the level ([`level_phrase`]) and the facing
//! ([`FACING_PHRASES`]). Templates come in families of one sentence shape. The generator asks
//! scenes in every family; training leaves out the scenes asked in [`Family::HELD_OUT`], so
//! their validation figures say how the network reads a sentence shape it never saw.

use crate::shelf::{Face, Level};

/// The shape a template's sentences have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Family {
    /// A verb first: "place the sugar box on the top shelf facing left".
    Imperative,
    /// The level first: "on the top shelf, place the sugar box facing left".
    LevelFirst,
    /// A request: "could you put the sugar box on the top shelf, facing left?".
    Request,
    /// The object as the subject: "the sugar box should go on the top shelf, facing left".
    Statement,
    /// No verb: "the sugar box to the top shelf, facing left".
    Terse,
}

impl Family {
    /// The family no training scene is asked in.
    pub const HELD_OUT: Family = Family::Terse;

    /// As reports name it.
    pub fn name(self) -> &'static str {
        match self {
            Family::Imperative => "imperative",
            Family::LevelFirst => "level-first",
            Family::Request => "request",
            Family::Statement => "statement",
            Family::Terse => "terse",
        }
    }
}

/// A sentence template: `{obj}` is the object's noun phrase, `{level}` a level's noun phrase
/// ("the top shelf"), `{facing}` a facing phrase ("facing left"), `{face}` the bare facing word.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Template {
    /// Its sentence shape.
    pub family: Family,
    /// The text with its slots.
    pub text: &'static str,
}

const fn t(family: Family, text: &'static str) -> Template {
    Template { family, text }
}

/// The data generator's templates; the first is the canonical one.
pub const TEMPLATES: [Template; 22] = {
    use Family::*;
    [
        t(Imperative, "reorient {obj} to face {face} and place it on {level}"),
        t(Imperative, "place {obj} on {level} {facing}"),
        t(Imperative, "put {obj} on {level} so that it faces {face}"),
        t(Imperative, "move {obj} to {level}, {facing}"),
        t(Imperative, "rotate {obj} to face {face}, then place it on {level}"),
        t(Imperative, "take {obj} and set it on {level} {facing}"),
        t(Imperative, "turn {obj} to face {face}, then put it on {level}"),
        t(Imperative, "shelve {obj} on {level} {facing}"),
        t(LevelFirst, "on {level}, place {obj} {facing}"),
        t(LevelFirst, "onto {level} goes {obj}, {facing}"),
        t(LevelFirst, "for {level}, take {obj} and turn it to face {face}"),
        t(Request, "please put {obj} on {level} {facing}"),
        t(Request, "could you place {obj} on {level}, {facing}?"),
        t(Request, "can you move {obj} onto {level} and turn it to face {face}"),
        t(Request, "i want {obj} on {level}, {facing}"),
        t(Statement, "{obj} should go on {level}, {facing}"),
        t(Statement, "{obj} belongs on {level} {facing}"),
        t(Statement, "{obj} needs to be on {level}, turned to face {face}"),
        t(Terse, "{obj} to {level}, {facing}"),
        t(Terse, "{obj} onto {level} {facing}, please"),
        t(Terse, "{level} for {obj}, {facing}"),
        t(Terse, "{obj}, {level}, {facing}"),
    ]
};

/// Ways of saying a level, the first is the canonical one. All levels have as many.
pub fn level_phrase(level: Level, variant: usize) -> &'static str {
    let phrases = match level {
        Level::Top => [
            "the top shelf",
            "the top of the shelf",
            "the highest shelf",
            "the top level",
            "the shelf at the top",
        ],
        Level::Middle => [
            "the middle shelf",
            "the middle of the shelf",
            "the central shelf",
            "the middle level",
            "the shelf in the middle",
        ],
        Level::Bottom => [
            "the bottom shelf",
            "the bottom of the shelf",
            "the lowest shelf",
            "the bottom level",
            "the shelf at the bottom",
        ],
    };
    phrases[variant % phrases.len()]
}

/// How many ways [`level_phrase`] has of saying a level.
pub const LEVEL_PHRASES: usize = 5;

/// Ways of saying a facing (`{face}` is the facing word), the first is the canonical one.
pub const FACING_PHRASES: [&str; 6] = [
    "facing {face}",
    "facing to the {face}",
    "turned to face {face}",
    "with its label facing {face}",
    "with the label toward the {face}",
    "with its label to the {face}",
];

/// Most names an object has (`ObjectClass::spoken_names`) or relative nouns a reference has.
pub const MAX_NAMES: usize = 3;

/// Which template and which words a sentence uses; every index is taken modulo its choices.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Wording {
    /// Index into [`TEMPLATES`].
    pub template: usize,
    /// Which of the object's names (or of a relative reference's nouns).
    pub name: usize,
    /// Which [`level_phrase`].
    pub level: usize,
    /// Which of [`FACING_PHRASES`].
    pub facing: usize,
}

impl Wording {
    /// The first template, names and phrases.
    pub const CANONICAL: Wording = Wording { template: 0, name: 0, level: 0, facing: 0 };

    /// The `i`th of an enumeration that varies the template fastest and reaches every
    /// combination of template, level phrase and facing phrase (names vary with the level).
    pub fn nth(i: usize) -> Wording {
        let (t, l, f) = (TEMPLATES.len(), LEVEL_PHRASES, FACING_PHRASES.len());
        Wording { template: i % t, name: (i / t) % MAX_NAMES, level: (i / t) % l, facing: (i / (t * l)) % f }
    }

    /// The template it uses.
    pub fn template(self) -> Template {
        TEMPLATES[self.template % TEMPLATES.len()]
    }

    /// Whether the sentence is in the family training never sees.
    pub fn held_out(self) -> bool {
        self.template().family == Family::HELD_OUT
    }

    /// Picks the name among `names` (at least one).
    pub fn pick<'a>(self, names: &[&'a str]) -> &'a str {
        names[self.name % names.len()]
    }
}

/// Indices of the templates of [`Family::HELD_OUT`].
pub fn held_out_templates() -> Vec<usize> {
    (0..TEMPLATES.len()).filter(|&i| TEMPLATES[i].family == Family::HELD_OUT).collect()
}

/// The sentence for `wording`, its first letter capitalised. `object` is the noun phrase as
/// said: "the sugar box", "the heaviest object".
pub fn say(wording: Wording, object: &str, level: Level, face: Face) -> String {
    let facing = FACING_PHRASES[wording.facing % FACING_PHRASES.len()].replace("{face}", face.name());
    let text = wording
        .template()
        .text
        .replace("{obj}", object)
        .replace("{level}", level_phrase(level, wording.level))
        .replace("{facing}", &facing)
        .replace("{face}", face.name());
    let mut chars = text.chars();
    chars.next().map(|c| c.to_uppercase().chain(chars).collect()).unwrap_or_default()
}

/// The sentence an instruction is restated in: the canonical wording.
pub fn canonical(object: &str, level: Level, face: Face) -> String {
    say(Wording::CANONICAL, object, level, face)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn templates_fill_in_and_capitalise() {
        assert_eq!(
            canonical("the sugar box", Level::Middle, Face::Right),
            "Reorient the sugar box to face right and place it on the middle shelf"
        );
        let w = Wording { template: 22 + 1, name: 0, level: 1, facing: 4 };
        assert_eq!(
            say(w, "the heaviest object", Level::Top, Face::Back),
            "Place the heaviest object on the top of the shelf with the label toward the back"
        );
    }

    #[test]
    fn every_template_fills_every_slot_and_says_the_level_and_face() {
        for i in 0..TEMPLATES.len() * LEVEL_PHRASES * FACING_PHRASES.len() {
            let w = Wording::nth(i);
            for level in Level::ALL {
                for face in Face::ALL {
                    let s = say(w, "the drill", level, face).to_lowercase();
                    assert!(!s.contains('{'), "{s}");
                    assert!(s.contains(face.name()) && s.contains("the drill"), "{s}");
                    assert!(s.contains(level_phrase(level, w.level)), "{s}");
                }
            }
        }
    }

    #[test]
    fn the_enumeration_reaches_every_template_and_phrase() {
        let n = TEMPLATES.len() * LEVEL_PHRASES * FACING_PHRASES.len();
        let all: std::collections::HashSet<_> =
            (0..n).map(Wording::nth).map(|w| (w.template, w.level, w.facing)).collect();
        assert_eq!(all.len(), n);
    }

    #[test]
    fn one_family_is_held_out_and_the_others_train() {
        let held = held_out_templates();
        assert!(held.len() >= 3 && held.len() < TEMPLATES.len() / 4, "{held:?}");
        assert!(!Wording::CANONICAL.held_out());
        assert!(held.iter().all(|&i| Wording { template: i, ..Wording::CANONICAL }.held_out()));
    }
}
