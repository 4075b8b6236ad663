//! Files of instructions with their expected answers (`benches/phrasings/*.toml`), read by
//! the language benchmark and by an evaluation asked in hand-written sentences.
//!
//! Each `[[sentence]]` has a `text` and either `class` (a target object's YCB id or name, or
//! `"absent"` for a sentence that names nothing in the catalogue) or `refers` (`heaviest`,
//! `lightest`, `largest`, `smallest`), and, unless it is about nothing, a `level` and a `face`.

use std::path::Path;

use ::scene::{Reference, Scene, Task};
use planner::grounding::Extreme;
use serde::Deserialize;
use world::{Catalogue, Face, Level, ObjectClass};

/// One sentence of the file, as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSentence {
    text: String,
    class: Option<String>,
    refers: Option<String>,
    level: Option<String>,
    face: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    sentence: Vec<RawSentence>,
}

/// Whom a sentence asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Wanted {
    Named(ObjectClass),
    /// The pile's target object with the most (least) of a property.
    Extreme(Extreme),
    /// Nothing in the catalogue.
    Unknown,
}

/// A sentence with its expected answer.
pub struct Sentence {
    pub text: String,
    pub wanted: Wanted,
    /// Level and face (none for `Unknown`).
    pub goal: Option<(Level, Face)>,
}

/// A phrasings file that cannot be read, or a sentence in it that is not well formed: the
/// message names the file, the sentence, the field and the value.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PhrasingError(String);

macro_rules! bail {
    ($($arg:tt)*) => { return Err(PhrasingError(format!($($arg)*))) };
}

/// The sentences of `path`; the error names the file, the sentence, the field and the value.
pub fn parse(path: &Path) -> Result<Vec<Sentence>, PhrasingError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| PhrasingError(format!("reading {}: {e}", path.display())))?;
    let raw: RawFile =
        toml::from_str(&text).map_err(|e| PhrasingError(format!("{}: {}", path.display(), e)))?;
    if raw.sentence.is_empty() {
        bail!("{}: no [[sentence]] entries", path.display());
    }
    raw.sentence
        .into_iter()
        .enumerate()
        .map(|(i, s)| {
            let at = || format!("{}: sentence {} ({:?})", path.display(), i + 1, s.text);
            if s.text.trim().is_empty() {
                bail!("{}: text is empty", at());
            }
            let wanted = match (s.class.as_deref(), s.refers.as_deref()) {
                (Some("absent"), None) => Wanted::Unknown,
                (Some(c), None) => {
                    let class: ObjectClass =
                        c.parse().map_err(|e| PhrasingError(format!("{}: class: {e}", at())))?;
                    if !class.is_target() {
                        bail!("{}: class {c:?} is not one of the target objects", at());
                    }
                    Wanted::Named(class)
                }
                (None, Some(r)) => match Extreme::ALL.into_iter().find(|e| e.name() == r) {
                    Some(e) => Wanted::Extreme(e),
                    None => bail!(
                        "{}: refers {r:?}: expected one of {}",
                        at(),
                        Extreme::ALL.map(|e| format!("{:?}", e.name())).join(", ")
                    ),
                },
                (Some(_), Some(_)) => bail!("{}: give class or refers, not both", at()),
                (None, None) => bail!("{}: give class (a YCB id, or \"absent\") or refers", at()),
            };
            let goal = match (wanted, s.level.as_deref(), s.face.as_deref()) {
                (Wanted::Unknown, None, None) => None,
                (Wanted::Unknown, _, _) => bail!("{}: a sentence about nothing has no level or face", at()),
                (_, Some(l), Some(f)) => Some((
                    l.parse::<Level>().map_err(|e| PhrasingError(format!("{}: level: {e}", at())))?,
                    f.parse::<Face>().map_err(|e| PhrasingError(format!("{}: face: {e}", at())))?,
                )),
                _ => bail!("{}: level and face are both needed", at()),
            };
            Ok(Sentence { text: s.text, wanted, goal })
        })
        .collect()
}

/// The pile's possible target (in the pile, alone of its class, visible) with the most (least)
/// of `extreme`'s property among the pile's target-class objects, if there is one.
pub fn target_by(scene: &Scene, extreme: Extreme, catalogue: &Catalogue) -> Option<usize> {
    let order = planner::by_property(extreme, catalogue);
    let rank = |c: ObjectClass| order.iter().position(|&o| o == c);
    let first = scene.objects.iter().filter_map(|o| rank(o.class)).min()?;
    ::scene::task::eligible_targets(&scene.objects, &scene.visible).into_iter().find(|&i| {
        rank(scene.objects[i].class) == Some(first)
            && scene.objects.iter().filter(|o| rank(o.class) == Some(first)).count() == 1
    })
}

/// A sentence of `sentences` that asks what `task` asks: the task's target, level and face,
/// by the same kind of reference when the file has one (a "heaviest" sentence for a
/// heaviest-object task), else by name. `pick` chooses among the fitting ones.
pub fn for_task<'a>(sentences: &'a [Sentence], task: &Task, pick: u64) -> Option<&'a str> {
    let goal = Some((task.level, task.face));
    let named = |s: &&Sentence| s.wanted == Wanted::Named(task.target_class) && s.goal == goal;
    let relative = |s: &&Sentence| {
        let want = match task.reference {
            Reference::Name => return false,
            Reference::Heaviest => Extreme::Heaviest,
            Reference::Lightest => Extreme::Lightest,
        };
        s.wanted == Wanted::Extreme(want) && s.goal == goal
    };
    let mut fitting: Vec<&Sentence> = sentences.iter().filter(relative).collect();
    if fitting.is_empty() {
        fitting = sentences.iter().filter(named).collect();
    }
    let n = fitting.len() as u64;
    (n > 0).then(|| fitting[(pick % n) as usize].text.as_str())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("s.toml");
        std::fs::write(&path, text).expect("write");
        (dir, path)
    }

    #[test]
    fn sentences_parse_with_their_answers() {
        let (_d, path) = write(
            "[[sentence]]\ntext = \"the cracker box up high, facing left\"\nclass = \"003_cracker_box\"\nlevel = \"top\"\nface = \"left\"\n\
             [[sentence]]\ntext = \"whichever is biggest, middle, front\"\nrefers = \"largest\"\nlevel = \"middle\"\nface = \"front\"\n\
             [[sentence]]\ntext = \"the pear\"\nclass = \"absent\"\n",
        );
        let s = parse(&path).expect("parses");
        assert_eq!(s[0].wanted, Wanted::Named(ObjectClass::CrackerBox));
        assert_eq!(s[0].goal, Some((Level::Top, Face::Left)));
        assert_eq!(s[1].wanted, Wanted::Extreme(Extreme::Largest));
        assert_eq!(s[2].wanted, Wanted::Unknown);
        assert_eq!(s[2].goal, None);
    }

    #[test]
    fn a_task_is_asked_in_a_sentence_that_asks_the_same() {
        let (_d, path) = write(
            "[[sentence]]\ntext = \"sugar, top, left\"\nclass = \"004_sugar_box\"\nlevel = \"top\"\nface = \"left\"\n\
             [[sentence]]\ntext = \"the sugar box up high, label to the left\"\nclass = \"004_sugar_box\"\nlevel = \"top\"\nface = \"left\"\n\
             [[sentence]]\ntext = \"sugar, top, right\"\nclass = \"004_sugar_box\"\nlevel = \"top\"\nface = \"right\"\n\
             [[sentence]]\ntext = \"heaviest, top, left\"\nrefers = \"heaviest\"\nlevel = \"top\"\nface = \"left\"\n",
        );
        let s = parse(&path).expect("parses");
        let task = |reference, face| Task {
            prompt: String::new(),
            target_index: 0,
            target_class: ObjectClass::SugarBox,
            reference,
            level: Level::Top,
            face,
            wording: world::instruction::Wording::CANONICAL,
            placement: math::Pose::IDENTITY,
            visible_fraction: 1.0,
        };
        let named = task(Reference::Name, Face::Left);
        assert_eq!(for_task(&s, &named, 0), Some("sugar, top, left"));
        assert_eq!(for_task(&s, &named, 1), Some("the sugar box up high, label to the left"));
        assert_eq!(for_task(&s, &task(Reference::Heaviest, Face::Left), 5), Some("heaviest, top, left"));
        // No heaviest sentence for this face: the target by name.
        assert_eq!(for_task(&s, &task(Reference::Heaviest, Face::Right), 5), Some("sugar, top, right"));
        assert_eq!(for_task(&s, &task(Reference::Name, Face::Back), 0), None);
    }

    /// The committed sentence sets say nothing the data generator says: no training scene is
    /// asked in one of their sentences (case and end punctuation aside).
    #[test]
    fn no_committed_sentence_is_one_the_generator_says() {
        let norm = |s: &str| s.trim().trim_end_matches(['.', '?', '!']).to_lowercase();
        let mut generated = std::collections::HashSet::new();
        for class in ObjectClass::TARGETS {
            for reference in [Reference::Name, Reference::Heaviest, Reference::Lightest] {
                for level in Level::ALL {
                    for face in Face::ALL {
                        let said = ::scene::task::every_phrase(reference, class, level, face);
                        generated.extend(said.iter().map(|s| norm(s)));
                    }
                }
            }
        }
        assert!(generated.len() > 10_000, "{} generator sentences", generated.len());
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benches/phrasings");
        let mut files = 0;
        for entry in std::fs::read_dir(&dir).expect("benches/phrasings") {
            let path = entry.expect("entry").path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            files += 1;
            for s in parse(&path).expect("parses") {
                assert!(
                    !generated.contains(&norm(&s.text)),
                    "{}: {:?} is a generator sentence",
                    path.display(),
                    s.text
                );
            }
        }
        assert!(files >= 3, "{files} sentence files");
    }

    #[test]
    fn bad_sentences_name_the_file_the_sentence_and_the_field() {
        for (text, expect) in [
            (
                "[[sentence]]\ntext = \"x\"\nrefers = \"tallest\"\nlevel = \"top\"\nface = \"left\"\n",
                "refers \"tallest\"",
            ),
            ("[[sentence]]\ntext = \"x\"\nclass = \"banana\"\nlevel = \"top\"\nface = \"left\"\n", "class"),
            (
                "[[sentence]]\ntext = \"x\"\nclass = \"005_tomato_soup_can\"\nlevel = \"top\"\nface = \"left\"\n",
                "not one of the target",
            ),
            ("[[sentence]]\ntext = \"x\"\nclass = \"absent\"\nlevel = \"top\"\n", "about nothing"),
            (
                "[[sentence]]\ntext = \"x\"\nclass = \"003_cracker_box\"\nlevel = \"sideways\"\nface = \"left\"\n",
                "level",
            ),
            ("[[sentence]]\ntext = \"  \"\nclass = \"absent\"\n", "text is empty"),
        ] {
            let (_d, path) = write(text);
            let err = format!("{:#}", parse(&path).err().expect("refused"));
            assert!(err.contains("s.toml") && err.contains("sentence 1") && err.contains(expect), "{err}");
        }
    }
}
