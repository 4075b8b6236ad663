//! How the grounding's lexicon and `MIN_OBJECT_SIMILARITY` were checked: every sentence of the
//! validation phrasings (never the held-out set) read text-only, against its expected object,
//! level and face, and every template sentence of the data generator; prints each miss, the
//! object similarities, the tally and the time a reading takes.
//!
//! `cargo run -p planner --example grounding_validation [FILE]`
//! (default `benches/phrasings/validation.toml`).

use planner::grounding::{Extreme, Grounder, Referent};
use scene::Reference;
use world::{Face, Level, ObjectClass};

fn main() -> anyhow::Result<()> {
    let path = std::env::args().nth(1).unwrap_or_else(|| "benches/phrasings/validation.toml".into());
    let doc: toml::Table = toml::from_str(&std::fs::read_to_string(&path)?)?;
    let manifest = models::Manifest::load(&models::env_models_dir())?;
    let mut text = models::TextEncoder::open(&manifest, 2)?;
    let grounder = Grounder::new(&mut text)?;
    let mut cases = Vec::new();
    let mut named_min = f32::INFINITY;
    let mut absent_max = f32::NEG_INFINITY;
    for s in doc["sentence"].as_array().into_iter().flatten() {
        let sentence = s["text"].as_str().unwrap_or_default();
        let field = |k: &str| s.get(k).and_then(|v| v.as_str());
        let expected = match (field("class"), field("refers")) {
            (Some("absent"), _) => None,
            (Some(c), _) => Some(Referent::Named(c.parse::<ObjectClass>()?)),
            (None, Some(r)) => Extreme::ALL.into_iter().find(|e| e.name() == r).map(Referent::Extreme),
            _ => anyhow::bail!("{path}: {sentence:?} has no class or refers"),
        };
        let goal = match (field("level"), field("face")) {
            (Some(l), Some(f)) => Some((
                l.parse::<Level>().map_err(anyhow::Error::msg)?,
                f.parse::<Face>().map_err(anyhow::Error::msg)?,
            )),
            _ => None,
        };
        cases.push((sentence.to_string(), expected, goal));
    }
    let file_cases = cases.len();
    for said in scene::task::sample_of_phrases() {
        let asked = match said.reference {
            Reference::Name => Referent::Named(said.class),
            Reference::Heaviest => Referent::Extreme(Extreme::Heaviest),
            Reference::Lightest => Referent::Extreme(Extreme::Lightest),
        };
        cases.push((said.sentence, Some(asked), Some((said.level, said.face))));
    }
    let (mut total, mut right, mut templates_right) = (0, 0, 0);
    let t0 = std::time::Instant::now();
    for (k, (sentence, expected, goal)) in cases.iter().enumerate() {
        let (sentence, expected, goal) = (sentence.as_str(), *expected, *goal);
        let reading = grounder.read(&mut text, sentence)?;
        match expected {
            Some(_) => named_min = named_min.min(reading.object_similarity),
            None => absent_max = absent_max.max(reading.object_similarity),
        }
        let ok =
            reading.referent == expected && goal.is_none_or(|(l, f)| reading.level == l && reading.face == f);
        total += 1;
        if ok && k < file_cases {
            right += 1;
        } else if ok {
            templates_right += 1;
        } else {
            let matches = grounder.matches(&mut text, sentence)?;
            println!("MISS {sentence:?}\n  expected {expected:?} {goal:?}\n  read {reading:?}");
            for m in matches.iter().take(12) {
                println!(
                    "    {:.3} ({:+.3}) {:?} {:?} ~ {:?}",
                    m.similarity, m.evidence, m.meaning, m.span, m.description
                );
            }
        }
    }
    let ms = t0.elapsed().as_secs_f64() * 1e3 / total as f64;
    println!(
        "{path}: {right} / {file_cases} read right; templates: {templates_right} / {}; \
         object similarity: named >= {named_min:.3}, absent <= {absent_max:.3}; {ms:.1} ms a reading",
        total - file_cases
    );
    Ok(())
}
