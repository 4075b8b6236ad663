//! The sentences tasks are asked in: the data generator's templates, which the scene-task
//! network was trained on, and the one the robot restates any instruction in once it has read
//! what the instruction asks for (`planner::grounding`).

use crate::shelf::{Face, Level};

/// Sentence templates: `{obj}`, `{face}` and `{level}` are filled in.
pub const TEMPLATES: [&str; 8] = [
    "reorient {obj} to face {face} and place it on the {level} shelf",
    "place {obj} on the {level} shelf facing {face}",
    "put {obj} on the {level} shelf so that it faces {face}",
    "move {obj} to the {level} shelf, facing {face}",
    "reorient {obj} to face {face} and place it on the {level} of the shelf",
    "pick up {obj} and set it on the {level} shelf facing {face}",
    "i want {obj} on the {level} shelf, turned to face {face}",
    "turn {obj} to face {face}, then put it on the {level} shelf",
];

/// Template `template` (modulo their number) filled in, its first letter capitalised.
/// `object` is the noun phrase as said: "the sugar box", "the heaviest object".
pub fn fill(template: usize, object: &str, level: Level, face: Face) -> String {
    let text = TEMPLATES[template % TEMPLATES.len()]
        .replace("{obj}", object)
        .replace("{face}", face.name())
        .replace("{level}", level.name());
    let mut chars = text.chars();
    chars.next().map(|c| c.to_uppercase().chain(chars).collect()).unwrap_or_default()
}

/// The sentence an instruction is restated in: the first template.
pub fn canonical(object: &str, level: Level, face: Face) -> String {
    fill(0, object, level, face)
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
        assert_eq!(
            fill(12, "the heaviest object", Level::Top, Face::Back),
            "Reorient the heaviest object to face back and place it on the top of the shelf"
        );
    }
}
