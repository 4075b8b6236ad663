//! What `reorient compare` reads from each side: a recorded run (latencies from its message
//! headers through `profile`, outcomes per episode), a `reorient bench` output (`bench.json`:
//! per-run summaries only) or a `reorient eval` output (`episodes.jsonl`: per-episode planning
//! and stage times and outcomes; `table.json` alone gives summaries).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use evaluation::Table;
use profile::bench::BenchReport;
use profile::{Distribution, Measure, Stage};
use serde::Deserialize;

use crate::error::{CompareError, Result};

/// What a side is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// A recorded run (`.mcap`).
    Run,
    /// `reorient bench`'s `bench.json`.
    Bench,
    /// `reorient eval`'s `episodes.jsonl` (or `table.json`).
    Eval,
}

impl Source {
    pub fn name(self) -> &'static str {
        match self {
            Source::Run => "recorded run",
            Source::Bench => "bench output",
            Source::Eval => "eval output",
        }
    }
}

/// A stage's latencies on one side, ms.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// One value per episode.
    Samples(Vec<f64>),
    /// Only a summary was written (nearest-rank percentiles).
    Summary { n: Option<usize>, p50: Option<f64>, p90: Option<f64>, p99: Option<f64> },
}

/// One stage of one planner (group) on one side.
#[derive(Clone, Debug, PartialEq)]
pub struct Latency {
    /// The planner (a bench run without the recorder is its own group).
    pub group: String,
    pub stage: String,
    pub values: Values,
}

/// Successes of one planner on one side.
#[derive(Clone, Debug, PartialEq)]
pub struct Rate {
    pub group: String,
    pub successes: usize,
    pub n: usize,
}

/// One episode's outcome, under the id it is matched by.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeOutcome {
    /// Recordings: the episode id; eval rows: planner, scene seed, task index, episode seed.
    pub id: String,
    pub success: bool,
    /// The failure's name; empty on success or when none was given.
    pub failure: String,
}

impl EpisodeOutcome {
    pub fn describe(&self) -> String {
        match (self.success, self.failure.as_str()) {
            (true, _) => "success".into(),
            (false, "") => "failed".into(),
            (false, f) => format!("failed ({f})"),
        }
    }
}

/// Everything read from one side.
pub struct Side {
    /// The path as given.
    pub path: PathBuf,
    /// The file read (the path, or the file found in the directory).
    pub file: PathBuf,
    pub source: Source,
    /// Stage latencies, by group in the order found.
    pub latency: Vec<Latency>,
    pub success: Vec<Rate>,
    /// Per-episode outcomes (none for bench output).
    pub outcomes: Vec<EpisodeOutcome>,
    /// Episodes in all (recordings: with or without an outcome; eval: rows).
    pub episodes: usize,
    /// Anything the reader had to skip or could not give.
    pub notes: Vec<String>,
    /// The recording itself, for comparing messages.
    pub recording: Option<record::Recording>,
}

/// Reads `path`: a recording (`.mcap`), a `bench.json`, `table.json` or `episodes.jsonl` (any
/// `.json` / `.jsonl` file is taken for one of these), or a directory holding bench.json or
/// eval's output.
pub fn side(path: &Path) -> Result<Side> {
    let file = resolve(path)?;
    let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut side = if name.ends_with(".jsonl") {
        eval_episodes(&file)?
    } else if name.ends_with(".json") {
        // bench.json and table.json by name, else by what they hold.
        match name.as_str() {
            "bench.json" => bench(&file)?,
            "table.json" => eval_table(&file)?,
            _ if serde_json::from_str::<TableShape>(&read(&file)?).is_ok() => eval_table(&file)?,
            _ => bench(&file)?,
        }
    } else {
        run(&file)?
    };
    side.path = path.to_path_buf();
    Ok(side)
}

/// The file to read for `path`: itself, or for a directory its bench.json, else its
/// episodes.jsonl, else its table.json.
fn resolve(path: &Path) -> Result<PathBuf> {
    if !path.is_dir() {
        if !path.exists() {
            return Err(CompareError::Refused(format!("{}: no such file or directory", path.display())));
        }
        return Ok(path.to_path_buf());
    }
    let found: Vec<PathBuf> = ["bench.json", "episodes.jsonl", "table.json"]
        .iter()
        .map(|n| path.join(n))
        .filter(|p| p.is_file())
        .collect();
    let bench = found.iter().any(|p| p.ends_with("bench.json"));
    let eval = found.iter().any(|p| !p.ends_with("bench.json"));
    match (found.first(), bench && eval) {
        (None, _) => Err(CompareError::Refused(format!(
            "{}: a directory without bench.json, episodes.jsonl or table.json (a `reorient bench --out` or `reorient eval --out` directory)",
            path.display()
        ))),
        (Some(_), true) => Err(CompareError::Refused(format!(
            "{}: holds both bench.json and eval's output; name the file to compare",
            path.display()
        ))),
        (Some(f), false) => Ok(f.clone()),
    }
}

fn empty(file: &Path, source: Source) -> Side {
    Side {
        path: file.to_path_buf(),
        file: file.to_path_buf(),
        source,
        latency: Vec::new(),
        success: Vec::new(),
        outcomes: Vec::new(),
        episodes: 0,
        notes: Vec::new(),
        recording: None,
    }
}

/// A recorded run: each stage's span, end to end and planning per episode (`profile`), and each
/// episode's outcome.
fn run(file: &Path) -> Result<Side> {
    // Every error of reading and profiling names the file.
    let rec = record::read(file)?;
    let p = profile::profile(&rec, profile::budget_ms(&rec, None)?)?;
    let group = p.planner.clone().unwrap_or_else(|| "?".into());
    let mut side = empty(file, Source::Run);
    let mut add = |stage: &str, values: Vec<f64>| {
        let values = Values::Samples(values);
        side.latency.push(Latency { group: group.clone(), stage: stage.into(), values });
    };
    for stage in Stage::ALL {
        add(stage.name(), p.episodes.iter().filter_map(|e| e.span(stage)).map(|s| s.ms()).collect());
    }
    add("end to end", p.episodes.iter().filter_map(|e| e.end_to_end_ns()).map(profile::ms).collect());
    let planning = p
        .episodes
        .iter()
        .filter_map(|e| e.latency())
        .filter(|(m, _)| *m == Measure::Planning)
        .map(|(_, ms)| ms)
        .collect();
    add("planning", planning);
    for e in &p.episodes {
        if let Some(v) = &e.verdict {
            let id = e.episode.to_string();
            side.outcomes.push(EpisodeOutcome { id, success: v.success, failure: v.failure.clone() });
        }
    }
    let successes = side.outcomes.iter().filter(|o| o.success).count();
    side.success.push(Rate { group, successes, n: side.outcomes.len() });
    side.episodes = p.episodes.len();
    let unfinished: Vec<String> =
        p.episodes.iter().filter(|e| e.verdict.is_none()).map(|e| e.episode.to_string()).collect();
    if !unfinished.is_empty() {
        side.notes.push(format!(
            "episodes without an outcome (not in its success rate): {}",
            unfinished.join(", ")
        ));
    }
    if p.truncated {
        side.notes.push("truncated recording (its writer was killed): its complete chunks are used".into());
    }
    side.recording = Some(rec);
    Ok(side)
}

fn read(file: &Path) -> Result<String> {
    std::fs::read_to_string(file).map_err(|source| CompareError::Io { path: file.to_path_buf(), source })
}

/// Just enough of a file to tell an eval table from a bench output by what it holds.
#[derive(Deserialize)]
struct TableShape {
    #[allow(dead_code)]
    planners: Vec<serde::de::IgnoredAny>,
}

/// `bench.json`: per run (planner, with or without the recorder) the latency summaries and
/// the success count.
fn bench(file: &Path) -> Result<Side> {
    let report: BenchReport = serde_json::from_str(&read(file)?).map_err(|source| CompareError::Format {
        path: file.to_path_buf(),
        what: "not a `reorient bench` output",
        source,
    })?;
    let mut side = empty(file, Source::Bench);
    for (i, r) in report.runs.iter().enumerate() {
        let group = if r.recorder { r.planner.clone() } else { format!("{} (no recorder)", r.planner) };
        let mut add = |stage: &str, v: Option<&profile::bench::Spread>, n: Option<usize>| {
            if let Some(v) = v {
                let values = Values::Summary { n, p50: Some(v.p50), p90: Some(v.p90), p99: Some(v.p99) };
                side.latency.push(Latency { group: group.clone(), stage: stage.into(), values });
            }
        };
        add("planning", r.planning_ms.as_ref(), Some(r.planned));
        add("end to end", r.end_to_end_ms.as_ref(), Some(r.outcomes));
        for (stage, v) in &r.stages_ms {
            add(stage, v.as_ref(), None);
        }
        if r.success > r.episodes {
            return Err(CompareError::Refused(format!(
                "{}: runs[{i}] has {} successes of {} episodes",
                file.display(),
                r.success,
                r.episodes
            )));
        }
        side.success.push(Rate { group: group.clone(), successes: r.success, n: r.episodes });
        side.episodes += r.episodes;
    }
    side.notes
        .push("bench.json holds latency summaries, not per-episode values: no significance test".into());
    Ok(side)
}

/// What compare reads of an eval row (`evaluation::EpisodeRow`): the fields that match and
/// judge an episode and its times, each optional so that a row without one is named.
#[derive(Deserialize)]
struct EvalLine {
    planner: Option<String>,
    seed: Option<u64>,
    task_index: Option<u64>,
    episode_seed: Option<u64>,
    success: Option<bool>,
    failure: Option<String>,
    planning_ms: Option<f64>,
    perception_ms: Option<f64>,
    grasps_ms: Option<f64>,
    sampling_ms: Option<f64>,
    motion_planning_ms: Option<f64>,
    foresight_ms: Option<f64>,
    total_ms: Option<f64>,
}

/// One of an eval row's times.
type RowTime = fn(&EvalLine) -> Option<f64>;

/// Per-episode times of eval rows: (stage shown, the row's value).
const EVAL_STAGES: [(&str, RowTime); 7] = [
    ("planning", |r| r.planning_ms),
    ("perception", |r| r.perception_ms),
    ("grasps", |r| r.grasps_ms),
    ("sampling", |r| r.sampling_ms),
    ("motion planning", |r| r.motion_planning_ms),
    ("foresight", |r| r.foresight_ms),
    ("episode total", |r| r.total_ms),
];

/// `episodes.jsonl`: one row per episode, matched by (planner, scene seed, task index, episode
/// seed). A line an interrupted run cut off is skipped, with a note; a repeated episode counts
/// once (its first row).
fn eval_episodes(file: &Path) -> Result<Side> {
    let text = read(file)?;
    let mut side = empty(file, Source::Eval);
    let mut rows: Vec<(String, EvalLine)> = Vec::new();
    let mut seen = HashSet::new();
    let (mut cut, mut repeated) = (Vec::new(), 0);
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let row = match serde_json::from_str::<EvalLine>(line) {
            Ok(row) => row,
            // Not JSON at all: a line an interrupted run cut off.
            Err(_) if serde_json::from_str::<serde::de::IgnoredAny>(line).is_err() => {
                cut.push(i + 1);
                continue;
            }
            Err(e) => {
                return Err(CompareError::Refused(format!(
                    "{}:{}: not an eval row: {e}",
                    file.display(),
                    i + 1
                )));
            }
        };
        let (Some(planner), Some(seed), Some(task), Some(k)) =
            (row.planner.clone(), row.seed, row.task_index, row.episode_seed)
        else {
            return Err(CompareError::Refused(format!(
                "{}:{}: an eval row needs planner, seed, task_index and episode_seed",
                file.display(),
                i + 1
            )));
        };
        let Some(success) = row.success else {
            return Err(CompareError::Refused(format!(
                "{}:{}: an eval row needs a boolean success",
                file.display(),
                i + 1
            )));
        };
        if !seen.insert((planner.clone(), seed, task, k)) {
            repeated += 1;
            continue;
        }
        let id = format!("{planner} scene {seed} task {task} seed {k}");
        let failure = row.failure.clone().unwrap_or_default();
        side.outcomes.push(EpisodeOutcome { id, success, failure });
        rows.push((planner, row));
    }
    if !cut.is_empty() {
        let lines: Vec<String> = cut.iter().map(usize::to_string).collect();
        side.notes.push(format!("{}: incomplete lines skipped: {}", file.display(), lines.join(", ")));
    }
    if repeated > 0 {
        side.notes.push(format!("{}: {repeated} repeated episodes counted once", file.display()));
    }
    let mut planners: Vec<String> = Vec::new();
    for (p, _) in &rows {
        if !planners.contains(p) {
            planners.push(p.clone());
        }
    }
    for p in &planners {
        let mine: Vec<&EvalLine> = rows.iter().filter(|(q, _)| q == p).map(|(_, r)| r).collect();
        for (stage, value) in EVAL_STAGES {
            let values: Vec<f64> = mine.iter().filter_map(|r| value(r)).collect();
            if !values.is_empty() {
                let values = Values::Samples(values);
                side.latency.push(Latency { group: p.clone(), stage: stage.into(), values });
            }
        }
        let successes = mine.iter().filter(|r| r.success == Some(true)).count();
        side.success.push(Rate { group: p.clone(), successes, n: mine.len() });
    }
    side.episodes = rows.len();
    Ok(side)
}

/// `table.json` alone: per planner the planning summary (p50, p99) and single-seed success.
fn eval_table(file: &Path) -> Result<Side> {
    let table: Table = serde_json::from_str(&read(file)?).map_err(|source| CompareError::Format {
        path: file.to_path_buf(),
        what: "not a `reorient eval` table",
        source,
    })?;
    let mut side = empty(file, Source::Eval);
    for p in &table.planners {
        let t = &p.planning_ms;
        let values = Values::Summary { n: Some(t.n), p50: t.p50, p90: None, p99: t.p99 };
        side.latency.push(Latency { group: p.planner.clone(), stage: "planning".into(), values });
        let n = p.episodes;
        let successes = ((p.single_seed_pct / 100.0 * n as f64).round() as usize).min(n);
        side.success.push(Rate { group: p.planner.clone(), successes, n });
        side.episodes += n;
    }
    side.notes.push(format!(
        "{}: summaries only (no episodes.jsonl beside it): no significance test, no episodes matched",
        file.display()
    ));
    Ok(side)
}

impl Values {
    /// The per-episode values, if there are any.
    pub fn samples(&self) -> Option<&[f64]> {
        match self {
            Values::Samples(v) => Some(v),
            Values::Summary { .. } => None,
        }
    }

    /// n, p50, p90, p99 (each None where unknown).
    pub fn spread(&self) -> (Option<usize>, Option<f64>, Option<f64>, Option<f64>) {
        match self {
            Values::Samples(v) => match Distribution::of(v) {
                Some(d) => (Some(d.n), Some(d.p50), Some(d.p90), Some(d.p99)),
                None => (Some(0), None, None, None),
            },
            Values::Summary { n, p50, p90, p99 } => (*n, *p50, *p90, *p99),
        }
    }
}
