//! What `reorient compare` reads from each side: a recorded run (latencies from its message
//! headers through `profile`, outcomes per episode), a `reorient bench` output (`bench.json`:
//! per-run summaries only) or a `reorient eval` output (`episodes.jsonl`: per-episode planning
//! and stage times and outcomes; `table.json` alone gives summaries).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use anyhow::Context;
use profile::{Distribution, Measure, Stage};
use serde_json::Value;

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
pub fn side(path: &Path) -> anyhow::Result<Side> {
    let file = resolve(path)?;
    let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut side = if name.ends_with(".jsonl") {
        eval_episodes(&file)?
    } else if name.ends_with(".json") {
        // bench.json and table.json by name, else by what they hold.
        match name.as_str() {
            "bench.json" => bench(&file)?,
            "table.json" => eval_table(&file)?,
            _ if json_file(&file)?.get("planners").is_some() => eval_table(&file)?,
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
fn resolve(path: &Path) -> anyhow::Result<PathBuf> {
    if !path.is_dir() {
        if !path.exists() {
            anyhow::bail!("{}: no such file or directory", path.display());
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
        (None, _) => anyhow::bail!(
            "{}: a directory without bench.json, episodes.jsonl or table.json (a `reorient bench --out` or `reorient eval --out` directory)",
            path.display()
        ),
        (Some(_), true) => anyhow::bail!(
            "{}: holds both bench.json and eval's output; name the file to compare",
            path.display()
        ),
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
fn run(file: &Path) -> anyhow::Result<Side> {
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

fn json_file(file: &Path) -> anyhow::Result<Value> {
    let text = std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not valid JSON", file.display()))
}

fn summary(v: &Value, n: Option<usize>) -> Option<Values> {
    if !v.is_object() {
        return None;
    }
    let f = |k: &str| v[k].as_f64();
    Some(Values::Summary { n, p50: f("p50"), p90: f("p90"), p99: f("p99") })
}

fn count(v: &Value) -> Option<usize> {
    v.as_u64().map(|n| n as usize)
}

/// `bench.json`: per run (planner, with or without the recorder) the latency summaries and
/// the success count.
fn bench(file: &Path) -> anyhow::Result<Side> {
    let json = json_file(file)?;
    let runs = json["runs"]
        .as_array()
        .with_context(|| format!("{}: no \"runs\" array (not a `reorient bench` output?)", file.display()))?;
    let mut side = empty(file, Source::Bench);
    for (i, r) in runs.iter().enumerate() {
        let planner = r["planner"]
            .as_str()
            .with_context(|| format!("{}: runs[{i}] names no planner", file.display()))?;
        let group = if r["recorder"] == Value::Bool(false) {
            format!("{planner} (no recorder)")
        } else {
            planner.to_string()
        };
        let mut add = |stage: &str, v: &Value, n: Option<usize>| {
            if let Some(values) = summary(v, n) {
                side.latency.push(Latency { group: group.clone(), stage: stage.into(), values });
            }
        };
        add("planning", &r["planning_ms"], count(&r["planned"]));
        add("end to end", &r["end_to_end_ms"], count(&r["outcomes"]));
        if let Some(stages) = r["stages_ms"].as_object() {
            for (stage, v) in stages {
                add(stage, v, None);
            }
        }
        let (successes, n) = (count(&r["success"]), count(&r["episodes"]));
        match (successes, n) {
            (Some(successes), Some(n)) if successes <= n => {
                side.success.push(Rate { group: group.clone(), successes, n });
                side.episodes += n;
            }
            _ => {
                anyhow::bail!("{}: runs[{i}] lacks whole \"success\" and \"episodes\" counts", file.display())
            }
        }
    }
    side.notes
        .push("bench.json holds latency summaries, not per-episode values: no significance test".into());
    Ok(side)
}

/// Per-episode times of eval rows: (stage shown, row key).
const EVAL_STAGES: [(&str, &str); 6] = [
    ("planning", "planning_ms"),
    ("perception", "perception_ms"),
    ("grasps", "grasps_ms"),
    ("sampling", "sampling_ms"),
    ("motion planning", "motion_planning_ms"),
    ("episode total", "total_ms"),
];

/// `episodes.jsonl`: one row per episode, matched by (planner, scene seed, task index, episode
/// seed). A line an interrupted run cut off is skipped, with a note; a repeated episode counts
/// once (its first row).
fn eval_episodes(file: &Path) -> anyhow::Result<Side> {
    let text = std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    let mut side = empty(file, Source::Eval);
    let mut rows: Vec<(String, Value)> = Vec::new();
    let mut seen = HashSet::new();
    let (mut cut, mut repeated) = (Vec::new(), 0);
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let Ok(row) = serde_json::from_str::<Value>(line) else {
            cut.push(i + 1);
            continue;
        };
        let planner = row["planner"].as_str();
        let (seed, task, k) =
            (row["seed"].as_u64(), row["task_index"].as_u64(), row["episode_seed"].as_u64());
        let (Some(planner), Some(seed), Some(task), Some(k)) = (planner, seed, task, k) else {
            anyhow::bail!(
                "{}:{}: an eval row needs planner, seed, task_index and episode_seed",
                file.display(),
                i + 1
            );
        };
        if row["success"].as_bool().is_none() {
            anyhow::bail!("{}:{}: an eval row needs a boolean success", file.display(), i + 1);
        }
        if !seen.insert((planner.to_string(), seed, task, k)) {
            repeated += 1;
            continue;
        }
        let id = format!("{planner} scene {seed} task {task} seed {k}");
        let failure = row["failure"].as_str().unwrap_or_default().to_string();
        side.outcomes.push(EpisodeOutcome { id, success: row["success"] == Value::Bool(true), failure });
        rows.push((planner.to_string(), row));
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
        let mine: Vec<&Value> = rows.iter().filter(|(q, _)| q == p).map(|(_, r)| r).collect();
        for (stage, key) in EVAL_STAGES {
            let values: Vec<f64> = mine.iter().filter_map(|r| r[key].as_f64()).collect();
            if !values.is_empty() {
                let values = Values::Samples(values);
                side.latency.push(Latency { group: p.clone(), stage: stage.into(), values });
            }
        }
        let successes = mine.iter().filter(|r| r["success"] == Value::Bool(true)).count();
        side.success.push(Rate { group: p.clone(), successes, n: mine.len() });
    }
    side.episodes = rows.len();
    Ok(side)
}

/// `table.json` alone: per planner the planning summary (p50, p99) and single-seed success.
fn eval_table(file: &Path) -> anyhow::Result<Side> {
    let json = json_file(file)?;
    let planners = json["planners"].as_array().with_context(|| {
        format!("{}: no \"planners\" array (not a `reorient eval` table?)", file.display())
    })?;
    let mut side = empty(file, Source::Eval);
    for (i, p) in planners.iter().enumerate() {
        let group = p["planner"]
            .as_str()
            .with_context(|| format!("{}: planners[{i}] has no name", file.display()))?
            .to_string();
        let t = &p["planning_ms"];
        let values =
            Values::Summary { n: count(&t["n"]), p50: t["p50"].as_f64(), p90: None, p99: t["p99"].as_f64() };
        side.latency.push(Latency { group: group.clone(), stage: "planning".into(), values });
        let (Some(n), Some(pct)) = (count(&p["episodes"]), p["single_seed_pct"].as_f64()) else {
            anyhow::bail!("{}: planners[{i}] lacks episodes and single_seed_pct", file.display());
        };
        let successes = ((pct / 100.0 * n as f64).round() as usize).min(n);
        side.success.push(Rate { group, successes, n });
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
