//! Grounding: what an instruction asks for, read in the sentence encoder's space.
//!
//! An instruction names an object (or a relative reference such as "whichever weighs least"),
//! a shelf level and a facing, in any words. Each of these is read by comparing the
//! instruction's word spans (one to [`MAX_SPAN_WORDS`] words) with a short lexicon of
//! descriptions per meaning ([`lexicon`]), all embedded by the frozen text encoder. The object
//! is the meaning with the most similar (description, span) pair; a level or a face is the
//! value whose best span is most like it and least like the other values ([`RIVAL_WEIGHT`]).
//! The encoder carries
//! the generalisation ("the box of crackers" is near "cracker box", "uppermost" near "top
//! shelf"); the lexicon only says what the catalogue's objects and the shelf's levels and
//! faces are called, not how instructions are phrased.
//!
//! An instruction whose best object similarity is below [`MIN_OBJECT_SIMILARITY`] names
//! nothing the robot knows. The reading is then restated as the data generator's first
//! template ([`world::instruction::canonical`]), the sentence the scene-task network is asked:
//! it was trained on the templates only, and reads them almost perfectly.

use models::{ModelError, TextEncoder};
use world::{Face, Level, ObjectClass};

/// Longest word span compared with the lexicon.
pub const MAX_SPAN_WORDS: usize = 3;
/// Below this cosine between the best span and the best object description, the instruction
/// names no known object (tuned on the validation phrasings: docs/decisions.md, 2026-12-20).
pub const MIN_OBJECT_SIMILARITY: f32 = 0.7;
/// How much a span's likeness to a rival value of the same factor counts against it (tuned on
/// the validation phrasings and the templates).
pub const RIVAL_WEIGHT: f32 = 0.5;

/// What the catalogue knows of every object by which one can be picked out of a pile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Property {
    /// The catalogue's mass.
    Mass,
    /// The volume of the object's model.
    Size,
}

impl Property {
    pub fn name(self) -> &'static str {
        match self {
            Property::Mass => "mass",
            Property::Size => "size",
        }
    }
}

/// The most or the least of a [`Property`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Extreme {
    Heaviest,
    Lightest,
    Largest,
    Smallest,
}

impl Extreme {
    pub const ALL: [Extreme; 4] = [Extreme::Heaviest, Extreme::Lightest, Extreme::Largest, Extreme::Smallest];

    pub fn name(self) -> &'static str {
        match self {
            Extreme::Heaviest => "heaviest",
            Extreme::Lightest => "lightest",
            Extreme::Largest => "largest",
            Extreme::Smallest => "smallest",
        }
    }

    pub fn property(self) -> Property {
        match self {
            Extreme::Heaviest | Extreme::Lightest => Property::Mass,
            Extreme::Largest | Extreme::Smallest => Property::Size,
        }
    }

    /// The noun phrase as the templates say it: "the heaviest object".
    pub fn object(self) -> String {
        format!("the {} object", self.name())
    }

    /// Whether the extreme is the property's least value.
    pub fn least(self) -> bool {
        matches!(self, Extreme::Lightest | Extreme::Smallest)
    }
}

/// Whom an instruction is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Referent {
    Named(ObjectClass),
    /// The pile's object with the most (least) of a property.
    Extreme(Extreme),
}

/// What an instruction asks for, as read.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    /// None: the instruction names nothing in the catalogue.
    pub referent: Option<Referent>,
    pub level: Level,
    pub face: Face,
    /// Cosine of the best (span, description) pair for the referent chosen, or for the best
    /// object when none is.
    pub object_similarity: f32,
    /// The words the referent was read from.
    pub object_words: String,
}

impl Reading {
    /// The instruction restated for `class` (the referent, or the object a relative
    /// reference is tried as).
    pub fn restated_for(&self, class: ObjectClass) -> String {
        world::instruction::canonical(&format!("the {}", class.spoken_name()), self.level, self.face)
    }

    /// The instruction restated as the data generator says it: by name, or "the heaviest /
    /// lightest object" (the relative references the network was trained on). None for an
    /// unknown object or a size reference.
    pub fn restated(&self) -> Option<String> {
        match self.referent? {
            Referent::Named(class) => Some(self.restated_for(class)),
            Referent::Extreme(e @ (Extreme::Heaviest | Extreme::Lightest)) => {
                Some(world::instruction::canonical(&e.object(), self.level, self.face))
            }
            Referent::Extreme(_) => None,
        }
    }
}

/// Every sentence a reading is restated as for the network ([`Reading::restated`],
/// [`Reading::restated_for`]): each object the robot reorients and each relative reference
/// the network knows, at each level and facing.
pub fn restatements() -> Vec<String> {
    let referents = ObjectClass::TARGETS
        .into_iter()
        .map(Referent::Named)
        .chain([Referent::Extreme(Extreme::Heaviest), Referent::Extreme(Extreme::Lightest)]);
    let mut out = Vec::new();
    for referent in referents {
        for level in Level::ALL {
            for face in Face::ALL {
                let reading = Reading {
                    referent: Some(referent),
                    level,
                    face,
                    object_similarity: 1.0,
                    object_words: String::new(),
                };
                out.extend(reading.restated());
            }
        }
    }
    out
}

/// One meaning the lexicon describes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Meaning {
    Referent(Referent),
    Level(Level),
    Face(Face),
}

/// What the objects, relative references, levels and faces are called. The object names are
/// the catalogue's spoken names, the YCB ids' words and more of what the YCB objects are
/// (brands included: the crackers are Cheez-It, the cleanser Soft Scrub), not phrasings of
/// instructions.
pub fn lexicon() -> Vec<(Meaning, Vec<String>)> {
    use ObjectClass as C;
    let named = |class: C, more: &[&str]| {
        let mut words: Vec<String> = class.spoken_names().iter().map(|s| s.to_string()).collect();
        let id_words = class.ycb_id()[4..].replace('_', " ");
        for w in std::iter::once(id_words.as_str()).chain(more.iter().copied()) {
            if !words.iter().any(|have| have == w) {
                words.push(w.to_string());
            }
        }
        (Meaning::Referent(Referent::Named(class)), words)
    };
    let words = |w: &[&str]| w.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    vec![
        named(C::CrackerBox, &["box of crackers", "cheez-it crackers"]),
        named(C::SugarBox, &["box of sugar"]),
        named(C::TomatoSoupCan, &["tomato soup", "campbell's soup"]),
        named(C::MustardBottle, &["french's mustard"]),
        named(C::TunaFishCan, &["tuna", "tuna fish"]),
        named(C::PuddingBox, &["pudding mix"]),
        named(C::GelatinBox, &["box of gelatin"]),
        named(C::PottedMeatCan, &["can of potted meat"]),
        named(C::PitcherBase, &[]),
        named(C::BleachCleanser, &["bottle of bleach", "bleach", "soft scrub"]),
        named(C::PowerDrill, &["drill", "cordless drill"]),
        named(C::WoodBlock, &[]),
        (
            Meaning::Referent(Referent::Extreme(Extreme::Heaviest)),
            words(&["heaviest", "the heaviest object", "weighs the most", "most heavy", "heftiest"]),
        ),
        (
            Meaning::Referent(Referent::Extreme(Extreme::Lightest)),
            words(&["lightest", "the lightest object", "weighs the least", "least heavy"]),
        ),
        (
            Meaning::Referent(Referent::Extreme(Extreme::Largest)),
            words(&["largest", "the largest object", "biggest", "the biggest one", "bulkiest"]),
        ),
        (
            Meaning::Referent(Referent::Extreme(Extreme::Smallest)),
            words(&["smallest", "the smallest object", "tiniest", "the smallest one", "littlest"]),
        ),
        (
            Meaning::Level(Level::Top),
            words(&["top", "top shelf", "on top", "upper shelf", "highest shelf", "up high"]),
        ),
        (
            Meaning::Level(Level::Middle),
            words(&["middle", "middle shelf", "in the middle", "centre shelf", "center shelf", "in between"]),
        ),
        (
            Meaning::Level(Level::Bottom),
            words(&["bottom", "bottom shelf", "at the bottom", "lowest shelf", "lower shelf", "down low"]),
        ),
        (
            Meaning::Face(Face::Front),
            words(&[
                "front",
                "facing front",
                "facing forward",
                "towards the front",
                "facing out",
                "facing outwards",
                "toward me",
                "facing me",
            ]),
        ),
        (
            Meaning::Face(Face::Back),
            words(&[
                "back",
                "facing back",
                "facing backwards",
                "towards the back",
                "facing away",
                "turned around",
                "facing the wall",
            ]),
        ),
        (Meaning::Face(Face::Left), words(&["left", "facing left", "towards the left", "turned left"])),
        (Meaning::Face(Face::Right), words(&["right", "facing right", "towards the right", "turned right"])),
    ]
}

/// The instruction's words, lowercased; hyphens and apostrophes stay inside words.
pub fn words(sentence: &str) -> Vec<String> {
    sentence
        .split(|c: char| !(c.is_alphanumeric() || c == '-' || c == '\''))
        .filter(|w| !w.is_empty())
        .map(str::to_lowercase)
        .collect()
}

/// Words that carry no object, level or face by themselves: a span may hold them inside
/// ("box of sugar") but not begin or end with them, which roughly halves the spans to embed.
pub const FUNCTION_WORDS: [&str; 28] = [
    "a", "an", "the", "it", "its", "this", "that", "these", "those", "on", "in", "at", "to", "of", "and",
    "or", "then", "so", "with", "for", "from", "into", "onto", "is", "be", "please", "can", "i",
];

/// Every distinct run of 1 to [`MAX_SPAN_WORDS`] consecutive words that neither begins nor ends
/// with one of [`FUNCTION_WORDS`].
pub fn spans(words: &[String]) -> Vec<String> {
    let function = |w: &String| FUNCTION_WORDS.contains(&w.as_str());
    let mut out: Vec<String> = Vec::new();
    for n in 1..=MAX_SPAN_WORDS {
        for w in words.windows(n) {
            let (Some(first), Some(last)) = (w.first(), w.last()) else { continue };
            let span = w.join(" ");
            if !function(first) && !function(last) && !out.contains(&span) {
                out.push(span);
            }
        }
    }
    out
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The lexicon's descriptions, embedded once.
pub struct Grounder {
    /// Each meaning once, in the lexicon's order.
    meanings: Vec<Meaning>,
    /// Each distinct description, with the index of its meaning in `meanings`.
    descriptions: Vec<(String, usize)>,
    embeddings: Vec<Vec<f32>>,
}

/// The evidence for one meaning: its best span.
#[derive(Clone, Debug, PartialEq)]
pub struct Match {
    pub meaning: Meaning,
    /// Cosine of the best (span, description) pair.
    pub similarity: f32,
    /// For a level or face, the span's similarity less [`RIVAL_WEIGHT`] times its similarity to
    /// the nearest other value of the same factor (for an object, the similarity); the span is
    /// the one where this is largest. A word like "turned" is as near "turned left" as "turned
    /// right", and says little of the side.
    pub evidence: f32,
    pub span: String,
    pub description: String,
}

/// Whether two meanings are values of the same factor (both objects, both levels, both faces).
fn same_factor(a: Meaning, b: Meaning) -> bool {
    std::mem::discriminant(&a) == std::mem::discriminant(&b)
}

impl Grounder {
    pub fn new(text: &mut TextEncoder) -> Result<Self, ModelError> {
        let (mut meanings, mut descriptions) = (Vec::new(), Vec::<(String, usize)>::new());
        for (meaning, words) in lexicon() {
            meanings.push(meaning);
            for w in words {
                // A spoken name can equal the YCB id's words ("sugar box").
                if !descriptions.iter().any(|(d, _)| *d == w) {
                    descriptions.push((w, meanings.len() - 1));
                }
            }
        }
        let texts: Vec<&str> = descriptions.iter().map(|(d, _)| d.as_str()).collect();
        let embeddings = text.embed_each(&texts)?;
        Ok(Grounder { meanings, descriptions, embeddings })
    }

    /// Each meaning's evidence in `sentence`, the most similar first.
    pub fn matches(&self, text: &mut TextEncoder, sentence: &str) -> Result<Vec<Match>, ModelError> {
        let spans = spans(&words(sentence));
        let embedded = text.embed_each(&spans)?;
        let distinct = &self.meanings;
        // best[i][j]: meaning i's most similar description to span j, and which.
        let mut best = vec![vec![(f32::NEG_INFINITY, 0usize); spans.len()]; distinct.len()];
        for (k, ((_, i), d)) in self.descriptions.iter().zip(&self.embeddings).enumerate() {
            for (j, s) in embedded.iter().enumerate() {
                let similarity = dot(d, s);
                if similarity > best[*i][j].0 {
                    best[*i][j] = (similarity, k);
                }
            }
        }
        let mut out = Vec::new();
        for (i, &meaning) in distinct.iter().enumerate() {
            let rivals: Vec<usize> =
                (0..distinct.len()).filter(|&r| r != i && same_factor(distinct[r], meaning)).collect();
            let rival = |j: usize| rivals.iter().map(|&r| best[r][j].0).fold(f32::NEG_INFINITY, f32::max);
            // The span whose evidence is best: similar to this value, and less so to the others.
            // Objects are told apart by their names alone, and their similarity decides
            // whether any is named at all.
            let weight = if matches!(meaning, Meaning::Referent(_)) { 0.0 } else { RIVAL_WEIGHT };
            let evidence = |j: usize| best[i][j].0 - weight * rival(j);
            let Some(j) = (0..spans.len()).max_by(|&a, &b| evidence(a).total_cmp(&evidence(b))) else {
                continue;
            };
            out.push(Match {
                meaning,
                similarity: best[i][j].0,
                evidence: evidence(j),
                span: spans[j].clone(),
                description: self.descriptions[best[i][j].1].0.clone(),
            });
        }
        out.sort_by(|a, b| b.similarity.total_cmp(&a.similarity));
        Ok(out)
    }

    /// What `sentence` asks for. The object is the most similar referent (none below
    /// [`MIN_OBJECT_SIMILARITY`]); the level and the face are the values with the best
    /// evidence. An empty sentence reads as no referent.
    pub fn read(&self, text: &mut TextEncoder, sentence: &str) -> Result<Reading, ModelError> {
        let matches = self.matches(text, sentence)?;
        let referent = matches.iter().find(|m| matches!(m.meaning, Meaning::Referent(_)));
        let by_evidence = |m: &&Match, n: &&Match| m.evidence.total_cmp(&n.evidence);
        let level =
            matches.iter().filter(|m| matches!(m.meaning, Meaning::Level(_))).max_by(by_evidence).and_then(
                |m| match m.meaning {
                    Meaning::Level(l) => Some(l),
                    _ => None,
                },
            );
        let face =
            matches.iter().filter(|m| matches!(m.meaning, Meaning::Face(_))).max_by(by_evidence).and_then(
                |m| match m.meaning {
                    Meaning::Face(f) => Some(f),
                    _ => None,
                },
            );
        let (object_similarity, object_words) =
            referent.map(|m| (m.similarity, m.span.clone())).unwrap_or((0.0, String::new()));
        Ok(Reading {
            referent: referent.filter(|m| m.similarity >= MIN_OBJECT_SIMILARITY).and_then(|m| {
                match m.meaning {
                    Meaning::Referent(r) => Some(r),
                    _ => None,
                }
            }),
            level: level.unwrap_or(Level::Middle),
            face: face.unwrap_or(Face::Front),
            object_similarity,
            object_words,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_cover_every_short_run_of_words() {
        let w = words("Put the Cheez-It box, please!");
        assert_eq!(w, ["put", "the", "cheez-it", "box", "please"]);
        let s = spans(&w);
        assert_eq!(s, ["put", "cheez-it", "box", "cheez-it box", "put the cheez-it"]);
        assert_eq!(spans(&words("box of sugar, box")), ["box", "sugar", "sugar box", "box of sugar"]);
        assert!(spans(&words("  ,. ")).is_empty());
    }

    #[test]
    fn the_lexicon_names_every_object_level_and_face() {
        let lexicon = lexicon();
        for class in ObjectClass::ALL {
            assert!(lexicon.iter().any(|(m, _)| *m == Meaning::Referent(Referent::Named(class))));
        }
        for e in Extreme::ALL {
            assert!(lexicon.iter().any(|(m, _)| *m == Meaning::Referent(Referent::Extreme(e))));
        }
        for l in Level::ALL {
            assert!(lexicon.iter().any(|(m, _)| *m == Meaning::Level(l)));
        }
        for f in Face::ALL {
            assert!(lexicon.iter().any(|(m, _)| *m == Meaning::Face(f)));
        }
    }
}
