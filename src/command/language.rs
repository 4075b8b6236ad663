//! `reorient language`: perception on a file of sentences with their expected answers, over
//! held-out scenes, as the perception process sees them (`planner::Sight::see`: the reading,
//! the scene-task network on the restated sentence, relative references resolved by name, the
//! target's pose estimate and presence checks).
//!
//! Each sentence about a target object is asked of scenes where that object is a possible target
//! (in the pile, alone of its class, visible) and must be answered with its class, level and
//! face; it is also asked of a scene without the object, where it must be refused. A sentence by
//! mass or size ("the heaviest thing there", "whichever is biggest") is asked of scenes where
//! the pile's target object with the most (least) of it is a possible target. A sentence naming nothing in the catalogue must be
//! refused with that reason. The same scenes are also asked the data generator's template
//! sentence for the same class (or reference), level and face, the baseline the held-out
//! sentences are compared with. Scenes come from `--seed-base` on; sentence `i` takes the first
//! fitting scenes from the `i * 13`-th of the pool on, so sentences spread over the pool.

use std::collections::BTreeMap;
use std::path::Path;

use ::scene::task::{RELATIVE_NOUNS, eligible_targets, phrase};
use ::scene::{Reference, Scene};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{Value, json};
use world::instruction::Wording;
use world::{Catalogue, Face, Level, ObjectClass, Shelf};

use super::phrasings::{self, Sentence, Wanted, target_by};
use crate::cli::LanguageArgs;
use planner::grounding::Extreme;

/// The words of the refusal that says a sentence names nothing in the catalogue.
const UNKNOWN_OBJECT: &str = "names no known object";

/// What a trial asks of its scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    /// A named target object in the pile.
    Named,
    /// The target object of the pile with the most or least of a property (mass, size).
    Extreme,
    /// A named catalogue object that is not in the pile: a refusal.
    NotInPile,
    /// Nothing in the catalogue: a refusal that says so.
    Unknown,
}

impl Kind {
    fn label(self) -> &'static str {
        match self {
            Kind::Named => "a named object in the pile",
            Kind::Extreme => "the heaviest / lightest / largest / smallest",
            Kind::NotInPile => "a named object not in the pile",
            Kind::Unknown => "nothing in the catalogue",
        }
    }
}

/// How a trial went.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Verdict {
    Right,
    WrongObject,
    WrongLevelOrFace,
    /// Refused though the object is there.
    RefusedWrongly,
    /// Answered though there is nothing to answer.
    AnsweredWrongly,
    /// Refused, but with the other reason (a known object called unknown, or the reverse).
    WrongReason,
}

impl Verdict {
    const ALL: [Verdict; 6] = [
        Verdict::Right,
        Verdict::WrongObject,
        Verdict::WrongLevelOrFace,
        Verdict::RefusedWrongly,
        Verdict::AnsweredWrongly,
        Verdict::WrongReason,
    ];

    fn name(self) -> &'static str {
        match self {
            Verdict::Right => "right",
            Verdict::WrongObject => "wrong_object",
            Verdict::WrongLevelOrFace => "wrong_level_or_face",
            Verdict::RefusedWrongly => "refused_wrongly",
            Verdict::AnsweredWrongly => "answered_wrongly",
            Verdict::WrongReason => "wrong_reason",
        }
    }
}

/// One sentence asked of one scene.
struct Trial {
    sentence: usize,
    text: String,
    /// From the file, or the template baseline.
    from_file: bool,
    kind: Kind,
    pool_index: usize,
    /// The expected class, level and face (present objects).
    expected: Option<(ObjectClass, Level, Face)>,
}

/// The pool's scene indices fitting `fits`, at most `n`, from sentence `i`'s offset on.
fn pick(pool: &[Scene], i: usize, n: usize, fits: impl Fn(&Scene) -> bool) -> Vec<usize> {
    (0..pool.len()).map(|k| (i * 13 + k) % pool.len()).filter(|&k| fits(&pool[k])).take(n).collect()
}

/// The pile index of the possible target of `class`, if the class is one there.
fn target_of(scene: &Scene, class: ObjectClass) -> Option<usize> {
    eligible_targets(&scene.objects, &scene.visible).into_iter().find(|&i| scene.objects[i].class == class)
}

/// Every trial: held-out sentences, then their template baselines on the same scenes.
fn trials(sentences: &[Sentence], pool: &[Scene], per_sentence: usize, catalogue: &Catalogue) -> Vec<Trial> {
    let mut out = Vec::new();
    for (i, s) in sentences.iter().enumerate() {
        let mut add = |kind, k: usize, expected, text: &str, from_file| {
            out.push(Trial { sentence: i, text: text.to_string(), from_file, kind, pool_index: k, expected })
        };
        // Sentence by sentence every template in turn, the names and phrases varying too.
        let wording = Wording::nth(i * (world::instruction::TEMPLATES.len() + 1));
        let template =
            |reference, class, (level, face): (Level, Face)| phrase(wording, reference, class, level, face);
        // As the generator words its sentences; it has no size references, but they fill alike.
        let relative_template = |e: Extreme, (level, face): (Level, Face)| {
            let object = format!("the {} {}", e.name(), wording.pick(&RELATIVE_NOUNS));
            world::instruction::say(wording, &object, level, face)
        };
        match (s.wanted, s.goal) {
            (Wanted::Named(class), Some(goal)) => {
                for k in pick(pool, i, per_sentence, |sc| target_of(sc, class).is_some()) {
                    let expected = Some((class, goal.0, goal.1));
                    add(Kind::Named, k, expected, &s.text, true);
                    add(Kind::Named, k, expected, &template(Reference::Name, class, goal), false);
                }
                for k in pick(pool, i, 1, |sc| sc.objects.iter().all(|o| o.class != class)) {
                    add(Kind::NotInPile, k, None, &s.text, true);
                    add(Kind::NotInPile, k, None, &template(Reference::Name, class, goal), false);
                }
            }
            (Wanted::Extreme(e), Some(goal)) => {
                for k in pick(pool, i, per_sentence, |sc| target_by(sc, e, catalogue).is_some()) {
                    let Some(t) = target_by(&pool[k], e, catalogue) else { continue };
                    let class = pool[k].objects[t].class;
                    let expected = Some((class, goal.0, goal.1));
                    add(Kind::Extreme, k, expected, &s.text, true);
                    add(Kind::Extreme, k, expected, &relative_template(e, goal), false);
                }
            }
            _ => {
                for k in pick(pool, i, 1, |_| true) {
                    add(Kind::Unknown, k, None, &s.text, true);
                }
            }
        }
    }
    out
}

fn judge(trial: &Trial, seen: &planner::Seen) -> Verdict {
    let p = &seen.perceived;
    let answered = p.target.filter(|_| seen.estimate.is_some());
    let unknown = seen.reason.as_deref().is_some_and(|r| r.contains(UNKNOWN_OBJECT));
    match (trial.expected, answered) {
        (Some((class, level, face)), Some(got)) => {
            if got != class {
                Verdict::WrongObject
            } else if (p.level, p.face) != (level, face) {
                Verdict::WrongLevelOrFace
            } else {
                Verdict::Right
            }
        }
        (Some(_), None) => Verdict::RefusedWrongly,
        (None, Some(_)) => Verdict::AnsweredWrongly,
        (None, None) if unknown == (trial.kind == Kind::Unknown) => Verdict::Right,
        (None, None) => Verdict::WrongReason,
    }
}

/// The committed held-out set.
fn default_prompts() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/phrasings/heldout.toml")
}

pub fn run(args: &LanguageArgs) -> anyhow::Result<()> {
    let prompts = args.prompts.clone().unwrap_or_else(default_prompts);
    let sentences = phrasings::parse(&prompts)?;
    // One run's trials, one line each as it is judged: a rerun into the same directory starts
    // the file afresh.
    let mut log = match &args.out {
        Some(out) => {
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            let path = out.join("trials.jsonl");
            let file =
                std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
            Some((std::io::LineWriter::new(file), path))
        }
        None => None,
    };
    let catalogue = Catalogue::builtin();
    let bar = |n: usize, what: &str| {
        let bar = ProgressBar::new(n as u64);
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{{bar:40}} {{pos}}/{{len}} {what} {{elapsed}} (eta {{eta}})"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    };
    let scenes = bar(args.scenes, "scenes");
    let pool: Vec<Scene> = (0..args.scenes as u64)
        .map(|k| {
            scenes.inc(1);
            let seed = args.seed_base + k;
            Scene::generate(&catalogue, seed).with_context(|| format!("generating scene {seed}"))
        })
        .collect::<anyhow::Result<_>>()?;
    scenes.finish_and_clear();
    let todo = trials(&sentences, &pool, args.per_sentence, &catalogue);
    let dir = super::models_dir(&args.models);
    let manifest = models::Manifest::load(&dir).with_context(|| format!("models in {}", dir.display()))?;
    let mut sight = planner::Sight::open(&manifest, args.models.model_threads)?;
    // Each scene's frame and shelf map, made once for all the sentences asked of it.
    let mut views = BTreeMap::new();
    let progress = bar(todo.len(), "sentences");
    let mut rows = Vec::with_capacity(todo.len());
    for trial in &todo {
        let scene = &pool[trial.pool_index];
        let (frame, shelf) = views.entry(trial.pool_index).or_insert_with(|| {
            (scene.camera_frame(&catalogue), Shelf::with_objects(&catalogue, &scene.shelf_objects))
        });
        let t0 = std::time::Instant::now();
        let seen = sight.see(&frame.rgb, &frame.depth, &frame.camera, &trial.text, shelf, &catalogue)?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let verdict = judge(trial, &seen);
        let p = &seen.perceived;
        rows.push((trial, verdict, ms));
        if let Some((log, path)) = &mut log {
            use std::io::Write;
            let line = json!({
                "sentence": trial.sentence + 1,
                "text": trial.text,
                "from_file": trial.from_file,
                "kind": format!("{:?}", trial.kind),
                "scene_seed": scene.seed,
                "expected": trial.expected.map(|(c, l, f)| json!([c.ycb_id(), l.name(), f.name()])),
                "answer": p.target.filter(|_| seen.estimate.is_some()).map(|c| json!([c.ycb_id(), p.level.name(), p.face.name()])),
                "reason": seen.reason,
                "asked": p.asked,
                "fit": seen.estimate.or(seen.refuted).map(|e| json!({
                    "mask_iou": e.mask_iou,
                    "colour_agreement": e.colour_agreement,
                    "see_through": e.see_through,
                    "inlier_fraction": e.inlier_fraction,
                })),
                "verdict": verdict.name(),
                "perception_ms": ms,
            });
            writeln!(log, "{line}").with_context(|| format!("writing {}", path.display()))?;
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    let file =
        prompts.file_name().map_or(prompts.display().to_string(), |n| n.to_string_lossy().into_owned());
    let summary = summarise(&rows, &file);
    let table = markdown(&summary, &sentences, &file, args);
    super::print(&table)?;
    if let Some(out) = &args.out {
        std::fs::write(out.join("language.json"), serde_json::to_string_pretty(&summary)? + "\n")
            .with_context(|| format!("writing {}", out.join("language.json").display()))?;
        std::fs::write(out.join("language.md"), &table)
            .with_context(|| format!("writing {}", out.join("language.md").display()))?;
    }
    Ok(())
}

/// Per kind, the file's sentences first, then the templates': trials, verdict counts,
/// perception times, and a row over all kinds of each.
fn summarise(rows: &[(&Trial, Verdict, f64)], file: &str) -> Value {
    let row = |from_file: bool, kind: Option<Kind>, items: Vec<(Verdict, f64)>| {
        let mut ms: Vec<f64> = items.iter().map(|(_, ms)| *ms).collect();
        ms.sort_by(f64::total_cmp);
        let counts: serde_json::Map<String, Value> = Verdict::ALL
            .iter()
            .map(|v| (v.name().to_string(), json!(items.iter().filter(|(w, _)| w == v).count())))
            .collect();
        let right = items.iter().filter(|(v, _)| *v == Verdict::Right).count();
        json!({
            "sentences": if from_file { file } else { "template" },
            "kind": kind.map_or("all", Kind::label),
            "trials": items.len(),
            "right_pct": if items.is_empty() { Value::Null } else { json!(100.0 * right as f64 / items.len() as f64) },
            "verdicts": counts,
            "perception_ms": {"p50": profile::percentile(&ms, 50.0), "p99": profile::percentile(&ms, 99.0)},
        })
    };
    let mut out = Vec::new();
    for from_file in [true, false] {
        let mut by_kind: BTreeMap<Kind, Vec<(Verdict, f64)>> = BTreeMap::new();
        for (t, v, ms) in rows.iter().filter(|(t, _, _)| t.from_file == from_file) {
            by_kind.entry(t.kind).or_default().push((*v, *ms));
        }
        let all: Vec<(Verdict, f64)> = by_kind.values().flatten().copied().collect();
        for (kind, items) in by_kind {
            out.push(row(from_file, Some(kind), items));
        }
        if !all.is_empty() {
            out.push(row(from_file, None, all));
        }
    }
    json!({ "rows": out })
}

fn markdown(summary: &Value, sentences: &[Sentence], file: &str, args: &LanguageArgs) -> String {
    let mut s = format!(
        "{} sentences from {}, over scene seeds {}..{} ({} per sentence with its object)\n\n",
        sentences.len(),
        file,
        args.seed_base,
        args.seed_base + args.scenes as u64,
        args.per_sentence
    );
    s += "| sentences | asking for | trials | right % | wrong object | wrong level / face | refused wrongly | answered wrongly | wrong reason | perception p50 / p99 ms |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|\n";
    for r in summary["rows"].as_array().into_iter().flatten() {
        let v = &r["verdicts"];
        let ms = |k: &str| r["perception_ms"][k].as_f64().map_or("-".to_string(), |x| format!("{x:.0}"));
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} |\n",
            r["sentences"].as_str().unwrap_or("?"),
            r["kind"].as_str().unwrap_or("?"),
            r["trials"],
            r["right_pct"].as_f64().map_or("-".to_string(), |x| format!("{x:.1}")),
            v["wrong_object"],
            v["wrong_level_or_face"],
            v["refused_wrongly"],
            v["answered_wrongly"],
            v["wrong_reason"],
            ms("p50"),
            ms("p99"),
        );
    }
    s
}
