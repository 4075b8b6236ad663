//! The language benchmark: perception on a file of sentences with their expected answers,
//! over held-out scenes, as the perception process sees them (`planner::Sight::see`: the
//! reading, the scene-task network on the restated sentence, relative references resolved by
//! name, the target's pose estimate and presence checks).
//!
//! Each sentence about a target object is asked of scenes where that object is a possible target
//! (in the pile, alone of its class, visible) and must be answered with its class, level and
//! face; it is also asked of a scene without the object, where it must be refused. A sentence by
//! mass or size ("the heaviest thing there", "whichever is biggest") is asked of scenes where
//! the pile's target object with the most (least) of it is a possible target. A sentence naming
//! nothing in the catalogue must be refused with that reason. The same scenes are also asked
//! the data generator's template sentence for the same class (or reference), level and face,
//! the baseline the held-out sentences are compared with. Sentence `i` takes the first fitting
//! scenes from the `i * 13`-th of the pool on, so sentences spread over the pool.

use std::collections::BTreeMap;

use planner::grounding::Extreme;
use scene::task::{RELATIVE_NOUNS, eligible_targets, phrase};
use scene::{Reference, Scene};
use serde::{Deserialize, Serialize};
use world::instruction::Wording;
use world::{Catalogue, Face, Level, ObjectClass, Shelf};

use crate::phrasings::{Sentence, Wanted, target_by};

/// The words of the refusal that says a sentence names nothing in the catalogue.
const UNKNOWN_OBJECT: &str = "names no known object";

/// What a trial asks of its scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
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
pub enum Verdict {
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
    pub fn name(self) -> &'static str {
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
#[derive(Clone, Debug)]
pub struct Trial {
    /// Index in the file.
    pub sentence: usize,
    pub text: String,
    /// From the file, or the template baseline.
    pub from_file: bool,
    pub kind: Kind,
    /// Index in the scene pool.
    pub pool_index: usize,
    /// The expected class, level and face (present objects).
    pub expected: Option<(ObjectClass, Level, Face)>,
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
pub fn trials(
    sentences: &[Sentence],
    pool: &[Scene],
    per_sentence: usize,
    catalogue: &Catalogue,
) -> Vec<Trial> {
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

/// How perception's answer `seen` does against what `trial` expects.
pub fn judge(trial: &Trial, seen: &planner::Seen) -> Verdict {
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

/// How well the pose estimate explained the observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    pub colour_agreement: f64,
    pub inlier_fraction: f64,
    pub mask_iou: f64,
    pub see_through: f64,
}

/// One judged trial: a line of `trials.jsonl` (fields in alphabetical order, as before they
/// were typed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialLine {
    /// Class (YCB id), level and face perceived (none: refused).
    pub answer: Option<(String, String, String)>,
    /// The sentence as perception restated it.
    pub asked: String,
    pub expected: Option<(String, String, String)>,
    pub fit: Option<Fit>,
    pub from_file: bool,
    pub kind: String,
    pub perception_ms: f64,
    pub reason: Option<String>,
    pub scene_seed: u64,
    /// 1-based, in the file.
    pub sentence: usize,
    pub text: String,
    pub verdict: String,
}

impl TrialLine {
    pub fn of(trial: &Trial, scene: &Scene, seen: &planner::Seen, verdict: Verdict, ms: f64) -> Self {
        let p = &seen.perceived;
        let triple = |c: ObjectClass, l: Level, f: Face| {
            (c.ycb_id().to_string(), l.name().to_string(), f.name().to_string())
        };
        TrialLine {
            answer: p.target.filter(|_| seen.estimate.is_some()).map(|c| triple(c, p.level, p.face)),
            asked: p.asked.clone(),
            expected: trial.expected.map(|(c, l, f)| triple(c, l, f)),
            fit: seen.estimate.or(seen.refuted).map(|e| Fit {
                colour_agreement: f64::from(e.colour_agreement),
                inlier_fraction: f64::from(e.inlier_fraction),
                mask_iou: f64::from(e.mask_iou),
                see_through: f64::from(e.see_through),
            }),
            from_file: trial.from_file,
            kind: format!("{:?}", trial.kind),
            perception_ms: ms,
            reason: seen.reason.clone(),
            scene_seed: scene.seed,
            sentence: trial.sentence + 1,
            text: trial.text.clone(),
            verdict: verdict.name().to_string(),
        }
    }
}

/// `language.json`: per kind, the file's sentences first, then the templates'.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub rows: Vec<SummaryRow>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// What the sentences ask for, or `all`.
    pub kind: String,
    pub perception_ms: Percentiles,
    pub right_pct: Option<f64>,
    /// The file's name, or `template`.
    pub sentences: String,
    pub trials: usize,
    pub verdicts: Verdicts,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    pub p50: Option<f64>,
    pub p99: Option<f64>,
}

/// Trials per verdict.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Verdicts {
    pub answered_wrongly: usize,
    pub refused_wrongly: usize,
    pub right: usize,
    pub wrong_level_or_face: usize,
    pub wrong_object: usize,
    pub wrong_reason: usize,
}

impl Verdicts {
    fn add(&mut self, v: Verdict) {
        *match v {
            Verdict::Right => &mut self.right,
            Verdict::WrongObject => &mut self.wrong_object,
            Verdict::WrongLevelOrFace => &mut self.wrong_level_or_face,
            Verdict::RefusedWrongly => &mut self.refused_wrongly,
            Verdict::AnsweredWrongly => &mut self.answered_wrongly,
            Verdict::WrongReason => &mut self.wrong_reason,
        } += 1;
    }
}

/// Per kind, the file's sentences first, then the templates': trials, verdict counts,
/// perception times, and a row over all kinds of each. `file` names the sentences' file.
pub fn summarise(rows: &[(&Trial, Verdict, f64)], file: &str) -> Summary {
    let row = |from_file: bool, kind: Option<Kind>, items: Vec<(Verdict, f64)>| {
        let mut ms: Vec<f64> = items.iter().map(|(_, ms)| *ms).collect();
        ms.sort_by(f64::total_cmp);
        let mut verdicts = Verdicts::default();
        for (v, _) in &items {
            verdicts.add(*v);
        }
        SummaryRow {
            kind: kind.map_or("all", Kind::label).to_string(),
            perception_ms: Percentiles {
                p50: profile::percentile(&ms, 50.0),
                p99: profile::percentile(&ms, 99.0),
            },
            right_pct: (!items.is_empty()).then(|| 100.0 * verdicts.right as f64 / items.len() as f64),
            sentences: if from_file { file } else { "template" }.to_string(),
            trials: items.len(),
            verdicts,
        }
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
    Summary { rows: out }
}

/// Where the trials came from, for the table's first line.
pub struct Pool {
    pub sentences: usize,
    pub file: String,
    pub seed_base: u64,
    pub scenes: usize,
    pub per_sentence: usize,
}

/// `language.md`.
pub fn markdown(summary: &Summary, pool: &Pool) -> String {
    let mut s = format!(
        "{} sentences from {}, over scene seeds {}..{} ({} per sentence with its object)\n\n",
        pool.sentences,
        pool.file,
        pool.seed_base,
        pool.seed_base + pool.scenes as u64,
        pool.per_sentence
    );
    s += "| sentences | asking for | trials | right % | wrong object | wrong level / face | refused wrongly | answered wrongly | wrong reason | perception p50 / p99 ms |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|\n";
    for r in &summary.rows {
        let v = &r.verdicts;
        let ms = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.0}"));
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} |\n",
            r.sentences,
            r.kind,
            r.trials,
            r.right_pct.map_or("-".to_string(), |x| format!("{x:.1}")),
            v.wrong_object,
            v.wrong_level_or_face,
            v.refused_wrongly,
            v.answered_wrongly,
            v.wrong_reason,
            ms(r.perception_ms.p50),
            ms(r.perception_ms.p99),
        );
    }
    s
}

/// Asks every trial of `pool` through `sight`: each trial's verdict and perception time, ms;
/// `on_trial` gets each judged trial's line as it is judged. Each scene's frame (the camera's
/// first of its task 0, episode 0, in the world `realism` draws) and shelf map is made once for
/// all the sentences asked of it.
pub fn ask(
    sight: &mut planner::Sight,
    pool: &[Scene],
    todo: &[Trial],
    (catalogue, realism): (&Catalogue, world::Realism),
    on_trial: &mut dyn FnMut(&TrialLine) -> std::io::Result<()>,
) -> Result<Vec<(Verdict, f64)>, BenchError> {
    let mut views = BTreeMap::new();
    let mut out = Vec::with_capacity(todo.len());
    for trial in todo {
        let scene = &pool[trial.pool_index];
        let (frame, shelf) = match views.entry(trial.pool_index) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(e) => {
                let conditions = scene::Conditions::draw(realism, catalogue, scene, 0, 0)?;
                let shelf = Shelf::with_objects(catalogue, &scene.shelf_objects);
                e.insert((conditions.camera_frame(catalogue, scene), shelf))
            }
        };
        let t0 = std::time::Instant::now();
        let seen = sight.see(&frame.rgb, &frame.depth, &frame.camera, &trial.text, shelf, catalogue)?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let verdict = judge(trial, &seen);
        on_trial(&TrialLine::of(trial, scene, &seen, verdict, ms)).map_err(BenchError::Log)?;
        out.push((verdict, ms));
    }
    Ok(out)
}

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Perception(#[from] planner::PlannerError),
    #[error("writing a trial: {0}")]
    Log(std::io::Error),
    #[error("the scene's world: {0}")]
    World(#[from] world::WorldError),
}
