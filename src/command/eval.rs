//! `reorient eval`: the paper's protocol in-process (docs/reference.md, section 9). Held-out scene-task
//! settings balanced over target objects and faces, each run with several episode seeds; a task
//! succeeds when any seed does. Episodes run in parallel (one planner per worker); every
//! episode is deterministic from (scene seed, task index, episode seed), and results are
//! appended to `episodes.jsonl` as they finish, so an interrupted run resumes where it stopped.
//! What determines the results is recorded in `settings.json`, and a rerun with other settings
//! is refused. Writes `table.md`, `table.json` and the plot `success_vs_time.svg` / `.png`.
//!
//! `--shard I/N` runs every N-th job of the list from the I-th; `--merge` joins the N parts'
//! directories into the tables the whole run gives.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use ::scene::Scene;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use world::{Catalogue, ObjectClass};

use super::phrasings::{Sentence, for_task};
use crate::cli::EvalArgs;
use crate::shard::Shard;

/// One scene-task setting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Setting {
    pub seed: u64,
    pub task: usize,
}

/// `n` settings from scenes `seed_base..`: a task is taken while its target class and its face
/// are both under their even share (ceil(n / 6) per class, ceil(n / 4) per face).
pub fn balanced_settings(catalogue: &Catalogue, seed_base: u64, n: usize) -> anyhow::Result<Vec<Setting>> {
    let per_class = n.div_ceil(ObjectClass::TARGETS.len());
    let per_face = n.div_ceil(world::Face::ALL.len());
    let mut by_class: BTreeMap<ObjectClass, usize> = BTreeMap::new();
    let mut by_face: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut out = Vec::with_capacity(n);
    let mut seed = seed_base;
    while out.len() < n {
        if seed > seed_base + 100 * n as u64 + 1000 {
            anyhow::bail!("found only {} of {n} balanced settings in scenes {seed_base}..{seed}", out.len());
        }
        let scene = Scene::generate(catalogue, seed).with_context(|| format!("scene {seed}"))?;
        for (i, t) in scene.tasks.iter().enumerate() {
            let c = by_class.entry(t.target_class).or_default();
            let f = by_face.entry(t.face.name()).or_default();
            if *c < per_class && *f < per_face && out.len() < n {
                *c += 1;
                *f += 1;
                out.push(Setting { seed, task: i });
            }
        }
        seed += 1;
    }
    Ok(out)
}

fn key(planner: &str, s: Setting, k: u64) -> String {
    format!("{planner}/{}/{}/{k}", s.seed, s.task)
}

/// One episode to run: the planner, the setting and the episode seed.
type Job = (String, Setting, u64);

fn job_key((p, s, k): &Job) -> String {
    key(p, *s, *k)
}

/// What determines a run's results, as `settings.json` records it. Two runs whose records agree
/// outside `models_dir` and `shard` give the same episodes on one machine.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunSettings {
    /// What the robot knew: `belief` or `oracle`.
    pub regime: String,
    pub planners: Vec<String>,
    pub tasks: usize,
    pub seeds: u64,
    pub seed_base: u64,
    pub steps: usize,
    pub samples: Option<usize>,
    pub keep: Option<usize>,
    pub w_c: Option<f64>,
    pub w_feas: Option<f64>,
    pub sigma_g: Option<f64>,
    /// Hash of the models' `manifest.toml` (every ONNX file's SHA-256) and the model cards it
    /// names (the sampler's defaults); null when no planner of the run loads models.
    pub models_manifest_hash: Option<String>,
    /// Intra-op threads per ONNX Runtime session (they can change the networks' outputs); null
    /// when no planner of the run loads models.
    pub model_threads: Option<usize>,
    /// Where the models were read from: recorded, not compared (the hash identifies them, and
    /// each machine may hold them elsewhere).
    pub models_dir: String,
    pub shard: Shard,
    /// The phrasings file the tasks were asked in (its name and SHA-256), or null for the
    /// generator's templates.
    pub sentences: Option<String>,
}

/// Fields of `settings.json` that may differ between runs whose episodes are the same.
const NOT_COMPARED: [&str; 1] = ["models_dir"];

impl RunSettings {
    fn of(args: &EvalArgs, planners: &[String], shard: Shard) -> anyhow::Result<Self> {
        let dir = super::models_dir(&args.models);
        // In the belief regime every planner perceives through the models.
        let learned = args.regime == ::episode::Regime::Belief
            || planners.iter().any(|p| planner::Kind::by_name(p).is_some());
        let s = &args.sampler;
        Ok(RunSettings {
            regime: args.regime.name().to_string(),
            planners: planners.to_vec(),
            tasks: args.tasks,
            seeds: args.seeds,
            seed_base: args.seed_base,
            steps: s.steps,
            samples: s.samples,
            keep: s.keep,
            w_c: s.w_c,
            w_feas: s.w_feas,
            sigma_g: s.sigma_g,
            models_manifest_hash: if learned { Some(manifest_hash(&dir)?) } else { None },
            model_threads: learned.then_some(args.models.model_threads),
            models_dir: dir.display().to_string(),
            shard,
            sentences: args
                .sentences
                .as_deref()
                .map(|p| -> anyhow::Result<String> {
                    let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
                    let name =
                        p.file_name().map_or(p.display().to_string(), |n| n.to_string_lossy().into_owned());
                    Ok(format!("{name} sha256:{}", models::sha256_hex(&bytes)))
                })
                .transpose()?,
        })
    }

    fn to_json(&self) -> anyhow::Result<Value> {
        serde_json::to_value(self).context("recording the settings")
    }
}

/// The models' fingerprint (`models::Manifest::fingerprint`) of `dir`.
fn manifest_hash(dir: &Path) -> anyhow::Result<String> {
    let manifest = models::Manifest::load(dir).with_context(|| format!("reading {}", dir.display()))?;
    Ok(manifest.fingerprint()?)
}

/// The fields (dotted inside objects) where JSON objects `a` and `b` differ, each with `a`'s and
/// `b`'s value (`absent` where one lacks it), leaving out the top-level fields in `skip`.
fn differences(a: &Value, b: &Value, skip: &[&str]) -> Vec<(String, String, String)> {
    fn walk(path: &str, a: Option<&Value>, b: Option<&Value>, out: &mut Vec<(String, String, String)>) {
        if let (Some(Value::Object(x)), Some(Value::Object(y))) = (a, b) {
            let names: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for n in names {
                let p = if path.is_empty() { n.clone() } else { format!("{path}.{n}") };
                walk(&p, x.get(n), y.get(n), out);
            }
        } else if a != b {
            let show = |v: Option<&Value>| v.map_or_else(|| "absent".to_string(), Value::to_string);
            out.push((path.to_string(), show(a), show(b)));
        }
    }
    let mut out = Vec::new();
    walk("", Some(a), Some(b), &mut out);
    out.retain(|(p, _, _)| !skip.iter().any(|s| p == s || p.starts_with(&format!("{s}."))));
    out
}

/// `dir/settings.json` as JSON, or `None` when there is none.
fn read_settings(dir: &Path) -> anyhow::Result<Option<Value>> {
    let path = dir.join("settings.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            Ok(Some(serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))?))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// Checks `dir/settings.json` against `record` (refused, naming each differing field, when it
/// differs) and writes it when there is none. `what` says what `record` is, for the message.
fn claim_dir(dir: &Path, record: &RunSettings, what: &str) -> anyhow::Result<()> {
    let path = dir.join("settings.json");
    let mine = record.to_json()?;
    match read_settings(dir)? {
        Some(theirs) => {
            let diff = differences(&theirs, &mine, &NOT_COMPARED);
            if !diff.is_empty() {
                let list: Vec<String> =
                    diff.iter().map(|(f, a, b)| format!("{f}: {a} there, {b} in {what}")).collect();
                anyhow::bail!(
                    "{} holds episodes of other settings than {what} ({}); use another --out, or the settings recorded there",
                    path.display(),
                    list.join("; ")
                );
            }
            Ok(())
        }
        None => {
            if dir.join("episodes.jsonl").exists() {
                eprintln!(
                    "eval: {} has episodes.jsonl but no settings.json; its episodes are taken as run with these settings",
                    dir.display()
                );
            }
            std::fs::write(&path, serde_json::to_string_pretty(&mine)? + "\n")
                .with_context(|| format!("writing {}", path.display()))
        }
    }
}

/// Every (planner, setting, episode seed), planner by planner: the whole run's job list.
fn all_jobs(planners: &[String], settings: &[Setting], seeds: u64) -> Vec<Job> {
    let mut jobs = Vec::new();
    for p in planners {
        for &s in settings {
            for k in 0..seeds {
                jobs.push((p.clone(), s, k));
            }
        }
    }
    jobs
}

/// The jobs of `all` that `shard` owns, in order.
fn shard_jobs(all: &[Job], shard: Shard) -> Vec<Job> {
    all.iter().enumerate().filter(|(i, _)| shard.owns(*i)).map(|(_, j)| j.clone()).collect()
}

/// `rows` reduced to those of `jobs` (the first row of each key) and put in the jobs' order, so
/// the tables do not depend on the order episodes finished in. `row` gives a row's JSON.
fn in_job_order<T>(jobs: &[Job], rows: Vec<T>, row: impl Fn(&T) -> &Value) -> Vec<T> {
    let index: HashMap<String, usize> = jobs.iter().enumerate().map(|(i, j)| (job_key(j), i)).collect();
    let mut seen = HashSet::new();
    let mut kept: Vec<(usize, T)> = rows
        .into_iter()
        .filter_map(|r| {
            let i = *index.get(row(&r)["key"].as_str()?)?;
            seen.insert(i).then_some((i, r))
        })
        .collect();
    kept.sort_by_key(|(i, _)| *i);
    kept.into_iter().map(|(_, r)| r).collect()
}

/// `reorient eval`: the planners checked, the settings chosen and recorded, this shard's
/// episodes not yet in `episodes.jsonl` run in parallel, then the tables and plots written and
/// the table printed. With `--merge`, [`merge`].
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    if let Some(dirs) = &args.merge {
        return merge(dirs, &args.out);
    }
    let planners = planner_names(args)?;
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let record = RunSettings::of(args, &planners, shard)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    claim_dir(&args.out, &record, "this run")?;
    let catalogue = Catalogue::builtin();
    let settings = balanced_settings(&catalogue, args.seed_base, args.tasks)?;
    warn_about_split(&settings);
    let all = all_jobs(&planners, &settings, args.seeds);
    let jobs = shard_jobs(&all, shard);
    let log_path = args.out.join("episodes.jsonl");
    let mut rows = read_log(&log_path);
    let done: HashSet<String> = rows.iter().filter_map(|v| v["key"].as_str().map(String::from)).collect();
    let todo: Vec<Job> = jobs.iter().filter(|j| !done.contains(&job_key(j))).cloned().collect();
    let threads =
        args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let part = if shard == Shard::WHOLE {
        String::new()
    } else {
        format!(", shard {shard}: {} of them", jobs.len())
    };
    eprintln!(
        "eval: {} planners x {} tasks x {} seeds = {} episodes{part}, {} done, {} to run on {threads} threads",
        planners.len(),
        settings.len(),
        args.seeds,
        all.len(),
        jobs.len() - todo.len(),
        todo.len()
    );
    let sentences = args.sentences.as_deref().map(super::phrasings::parse).transpose()?;
    rows.extend(run_jobs(args, &catalogue, sentences.as_deref(), &todo, &log_path, threads)?);
    write_results(&args.out, &record, &settings, &in_job_order(&jobs, rows, |r| r))
}

/// `reorient eval --merge`: the shards' `settings.json` checked (the same settings, each part
/// of one split exactly once) and their episodes checked complete, then `out` gets the merged
/// `episodes.jsonl`, `settings.json` and the tables and plots of the whole run.
fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let dirs: Vec<&PathBuf> = dirs.iter().filter(|d| !d.as_os_str().is_empty()).collect();
    if dirs.is_empty() {
        anyhow::bail!("--merge: no directories given");
    }
    let mut shards: Vec<(&Path, Value, RunSettings)> = Vec::new();
    for d in &dirs {
        let v = read_settings(d)?.with_context(|| {
            format!(
                "--merge: {} has no settings.json (not the --out of a `reorient eval --shard` run)",
                d.display()
            )
        })?;
        let s: RunSettings = serde_json::from_value(v.clone())
            .with_context(|| format!("reading {}", d.join("settings.json").display()))?;
        shards.push((d.as_path(), v, s));
    }
    let (first_dir, first_json, first) = &shards[0];
    for (d, v, _) in &shards[1..] {
        let mut skip = NOT_COMPARED.to_vec();
        skip.push("shard");
        let diff = differences(first_json, v, &skip);
        if !diff.is_empty() {
            let list: Vec<String> = diff
                .iter()
                .map(|(f, a, b)| format!("{f}: {a} in {}, {b} in {}", first_dir.display(), d.display()))
                .collect();
            anyhow::bail!("--merge: shards of different settings ({})", list.join("; "));
        }
    }
    let count = first.shard.count;
    let mut owner: Vec<Option<&Path>> = vec![None; count];
    for (d, _, s) in &shards {
        if s.shard.count != count || s.shard.index == 0 || s.shard.index > count {
            anyhow::bail!(
                "--merge: {} is shard {}, {} is shard {}: parts of different splits",
                first_dir.display(),
                first.shard,
                d.display(),
                s.shard
            );
        }
        if let Some(other) = owner[s.shard.index - 1] {
            anyhow::bail!(
                "--merge: shard {} given twice ({} and {}): the shards overlap",
                s.shard,
                other.display(),
                d.display()
            );
        }
        owner[s.shard.index - 1] = Some(d);
    }
    let missing: Vec<String> = owner
        .iter()
        .enumerate()
        .filter(|(_, o)| o.is_none())
        .map(|(i, _)| format!("{}/{count}", i + 1))
        .collect();
    if !missing.is_empty() {
        anyhow::bail!("--merge: shard {} missing: the merge needs all {count} shards", missing.join(", "));
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let out_real = std::fs::canonicalize(out).with_context(|| format!("resolving {}", out.display()))?;
    for (d, _, _) in &shards {
        if std::fs::canonicalize(d).is_ok_and(|r| r == out_real) {
            anyhow::bail!(
                "--merge: --out {} is one of the shards; merge into another directory",
                out.display()
            );
        }
    }
    let catalogue = Catalogue::builtin();
    let settings = balanced_settings(&catalogue, first.seed_base, first.tasks)?;
    let all = all_jobs(&first.planners, &settings, first.seeds);
    let mut rows = Vec::new();
    for (d, _, s) in &shards {
        let jobs = shard_jobs(&all, s.shard);
        let got = in_job_order(&jobs, read_log_lines(&d.join("episodes.jsonl")), |(r, _)| r);
        if got.len() < jobs.len() {
            let have: HashSet<&str> = got.iter().filter_map(|(r, _)| r["key"].as_str()).collect();
            let gap = jobs.iter().map(job_key).find(|k| !have.contains(k.as_str())).unwrap_or_default();
            anyhow::bail!(
                "--merge: {} (shard {}) has {} of its {} episodes ({gap} and others not run); finish it by rerunning its eval command",
                d.display(),
                s.shard,
                got.len(),
                jobs.len()
            );
        }
        rows.extend(got);
    }
    // The shards' lines are copied as they are (a row parsed and written again could differ in a
    // float's last digit).
    let (rows, lines): (Vec<Value>, Vec<String>) = in_job_order(&all, rows, |(r, _)| r).into_iter().unzip();
    let record = RunSettings { shard: Shard::WHOLE, ..first.clone() };
    claim_dir(out, &record, "the merged shards")?;
    let log_path = out.join("episodes.jsonl");
    std::fs::write(&log_path, lines.iter().map(|l| format!("{l}\n")).collect::<String>())
        .with_context(|| format!("writing {}", log_path.display()))?;
    eprintln!("eval: merged {count} shards, {} episodes, into {}", rows.len(), out.display());
    write_results(out, &record, &settings, &rows)
}

/// The `--planners` list, checked: non-empty, with positive `--tasks` and `--seeds`, and every
/// planner loaded once before any work starts, so an unknown name or missing model fails now.
fn planner_names(args: &EvalArgs) -> anyhow::Result<Vec<String>> {
    let planners: Vec<String> =
        args.planners.split(',').map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect();
    if planners.is_empty() || args.tasks == 0 || args.seeds == 0 {
        anyhow::bail!("--planners, --tasks and --seeds must each be non-empty / positive");
    }
    let catalogue = Catalogue::builtin();
    for p in &planners {
        super::Runner::open(p, &args.models, &args.sampler, args.regime, &catalogue)?;
    }
    Ok(planners)
}

/// The rows of an earlier run's `episodes.jsonl` (none if there is no file). A line cut off by
/// an interrupted run is dropped, with a note, and its episode redone, not trusted.
fn read_log(log_path: &Path) -> Vec<Value> {
    read_log_lines(log_path).into_iter().map(|(v, _)| v).collect()
}

/// [`read_log`]'s rows, each with its line.
fn read_log_lines(log_path: &Path) -> Vec<(Value, String)> {
    let mut rows = Vec::new();
    if let Ok(text) = std::fs::read_to_string(log_path) {
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<Value>(line) {
                Ok(v) if v.get("key").is_some() => rows.push((v, line.to_string())),
                _ => eprintln!("{}:{}: incomplete line, episode will be rerun", log_path.display(), i + 1),
            }
        }
    }
    rows
}

/// Runs `todo` on `threads` workers, each taking the next job and loading each planner once;
/// scenes are generated once and shared. Every finished episode's row is appended to
/// `log_path` at once (flushed), and the new rows are returned.
fn run_jobs(
    args: &EvalArgs,
    catalogue: &Catalogue,
    sentences: Option<&[Sentence]>,
    todo: &[Job],
    log_path: &std::path::Path,
    threads: usize,
) -> anyhow::Result<Vec<Value>> {
    let bar = ProgressBar::new(todo.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} episodes {elapsed} (eta {eta}) {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let log = Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log_path)
            .with_context(|| format!("opening {}", log_path.display()))?,
    );
    let next = AtomicUsize::new(0);
    let new_rows = Mutex::new(Vec::new());
    let scenes: Mutex<BTreeMap<u64, Arc<Scene>>> = Mutex::new(BTreeMap::new());
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let mut handles = Vec::new();
        for _ in 0..threads {
            handles.push(scope.spawn(|| -> anyhow::Result<()> {
                let mut loaded: BTreeMap<String, super::Runner> = BTreeMap::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some((name, s, k)) = todo.get(i) else { return Ok(()) };
                    if !loaded.contains_key(name) {
                        let runner =
                            super::Runner::open(name, &args.models, &args.sampler, args.regime, catalogue)?;
                        loaded.insert(name.clone(), runner);
                    }
                    let planner = loaded.get_mut(name).context("planner loaded")?;
                    let scene = shared_scene(&scenes, catalogue, sentences, s.seed)?;
                    let row = episode_row(catalogue, &scene, name, *s, *k, planner, args.regime)?;
                    let line = serde_json::to_string(&row)?;
                    {
                        let mut f = log.lock().map_err(|_| anyhow::anyhow!("poisoned"))?;
                        writeln!(f, "{line}").context("writing episodes.jsonl")?;
                        f.flush().context("writing episodes.jsonl")?;
                    }
                    new_rows.lock().map_err(|_| anyhow::anyhow!("poisoned"))?.push(row);
                    bar.inc(1);
                }
            }));
        }
        for h in handles {
            h.join().map_err(|_| anyhow::anyhow!("an eval worker panicked"))??;
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    new_rows.into_inner().map_err(|_| anyhow::anyhow!("poisoned"))
}

/// Scene `seed` from the workers' shared cache, generated (outside the lock) on first use, its
/// tasks asked in `sentences` when given ([`for_task`]).
fn shared_scene(
    scenes: &Mutex<BTreeMap<u64, Arc<Scene>>>,
    catalogue: &Catalogue,
    sentences: Option<&[Sentence]>,
    seed: u64,
) -> anyhow::Result<Arc<Scene>> {
    let cached = scenes.lock().map_err(|_| anyhow::anyhow!("poisoned"))?.get(&seed).cloned();
    Ok(match cached {
        Some(sc) => sc,
        None => {
            let mut scene = Scene::generate(catalogue, seed)?;
            if let Some(sentences) = sentences {
                for (i, task) in scene.tasks.iter_mut().enumerate() {
                    let pick = seed.wrapping_mul(31).wrapping_add(i as u64);
                    task.prompt = for_task(sentences, task, pick)
                        .with_context(|| {
                            format!(
                                "--sentences has no sentence asking for {} on the {} shelf facing {} (scene {seed}, task {i})",
                                task.target_class.ycb_id(),
                                task.level.name(),
                                task.face.name()
                            )
                        })?
                        .to_string();
                }
            }
            let sc = Arc::new(scene);
            scenes.lock().map_err(|_| anyhow::anyhow!("poisoned"))?.insert(seed, sc.clone());
            sc
        }
    })
}

/// Runs one episode and returns its outcome as a row of `episodes.jsonl`: the outcome's JSON
/// plus the job's key, the planner, the target class and the face.
fn episode_row(
    catalogue: &Catalogue,
    scene: &Scene,
    planner_name: &str,
    s: Setting,
    k: u64,
    runner: &mut super::Runner,
    regime: ::episode::Regime,
) -> anyhow::Result<Value> {
    let o = runner.run(catalogue, scene, s.task, k, regime)?;
    let task = &scene.tasks[s.task];
    let mut row = o.to_json();
    row["key"] = json!(key(planner_name, s, k));
    row["planner"] = json!(planner_name);
    row["regime"] = json!(regime.name());
    row["target_class"] = json!(task.target_class.ycb_id());
    row["face"] = json!(task.face.name());
    row["prompt"] = json!(task.prompt);
    Ok(row)
}

/// `table.json`, `table.md` and the plots `success_vs_time.svg` / `.png` in `out`, from the
/// rows of a run, a shard or merged shards; prints the table.
fn write_results(
    out: &Path,
    record: &RunSettings,
    settings: &[Setting],
    rows: &[Value],
) -> anyhow::Result<()> {
    let mut table = summarise(&record.planners, settings, rows);
    table["regime"] = json!(record.regime);
    let write = |name: &str, bytes: &[u8]| {
        let path = out.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))
    };
    write("table.json", (serde_json::to_string_pretty(&table)? + "\n").as_bytes())?;
    let md = markdown(&table, record);
    write("table.md", md.as_bytes())?;
    let chart = SuccessChart::of(&table);
    write("success_vs_time.svg", plot::svg(&chart)?.as_bytes())?;
    write("success_vs_time.png", &plot::png(&chart)?)?;
    super::print(&md)
}

/// One task of one planner, over its seeds: solved by any seed (reorient, place, overall),
/// the same with one reorientation, and whether every seed needed a reorientation.
#[derive(Clone, Copy, Debug, Default)]
struct TaskResult {
    any: [bool; 3],
    once: [bool; 3],
    needs: bool,
}

/// Per task of `rows` (one planner's): key (scene seed, task index).
fn task_results(rows: &[&Value]) -> BTreeMap<(u64, u64), TaskResult> {
    let mut by_task: BTreeMap<(u64, u64), TaskResult> = BTreeMap::new();
    for r in rows {
        let key = (r["seed"].as_u64().unwrap_or(0), r["task_index"].as_u64().unwrap_or(0));
        let fresh = !by_task.contains_key(&key);
        let t = by_task.entry(key).or_default();
        // The paper's single reorientation: the episode runs identically up to a pick-up from
        // a settle, and one that needed it did not succeed with one.
        let single = r["replanning_ms"].is_null();
        for (j, f) in ["reorient_success", "place_success", "success"].iter().enumerate() {
            let ok = r[*f].as_bool().unwrap_or(false);
            t.any[j] |= ok;
            t.once[j] |= ok && single;
        }
        let needs = r["needs_reorientation"].as_bool() == Some(true);
        t.needs = if fresh { needs } else { t.needs && needs };
    }
    by_task
}

/// A rate over tasks in percent with its 95% bootstrap interval.
fn rate_with_ci(solved: &[bool]) -> (f64, Option<(f64, f64)>) {
    let pct = 100.0 * solved.iter().filter(|&&x| x).count() as f64 / solved.len().max(1) as f64;
    (pct, profile::bootstrap_rate(solved, profile::BOOTSTRAP_RESAMPLES, profile::BOOTSTRAP_SEED))
}

fn ci_json(ci: Option<(f64, f64)>) -> Value {
    ci.map_or(Value::Null, |(low, high)| json!([low, high]))
}

/// The paper's protocol (Table I): the tasks every seed of which needed a reorientation, one
/// reorientation, a task solved if any seed solved it.
fn paper_protocol(tasks: &BTreeMap<(u64, u64), TaskResult>) -> Value {
    let needing: Vec<&TaskResult> = tasks.values().filter(|t| t.needs).collect();
    let column = |j: usize| rate_with_ci(&needing.iter().map(|t| t.once[j]).collect::<Vec<_>>());
    let (reorient, place, overall) = (column(0), column(1), column(2));
    json!({
        "tasks": needing.len(),
        "reorient_pct": reorient.0,
        "place_pct": place.0,
        "overall_pct": overall.0,
        "ci95": { "reorient": ci_json(reorient.1), "place": ci_json(place.1), "overall": ci_json(overall.1) },
    })
}

/// Planning time counting every episode: a failed episode's is the time until the planner
/// gave up (its whole episode, as nothing was executed); within budget as a share of all.
fn planning_of_all(rows: &[&Value]) -> Value {
    let mut all: Vec<f64> =
        rows.iter().filter_map(|r| r["planning_ms"].as_f64().or_else(|| r["total_ms"].as_f64())).collect();
    all.sort_by(f64::total_cmp);
    let within = rows
        .iter()
        .filter(|r| r["planning_ms"].as_f64().is_some_and(|ms| ms <= profile::DEFAULT_BUDGET_MS))
        .count();
    json!({
        "p50": profile::percentile(&all, 50.0),
        "p99": profile::percentile(&all, 99.0),
        "n": all.len(),
        "within_budget_pct": 100.0 * within as f64 / rows.len().max(1) as f64,
        "budget_ms": profile::DEFAULT_BUDGET_MS,
    })
}

/// Each pair of planners on the tasks both ran: under the paper's protocol (tasks both count
/// as needing a reorientation, one reorientation) and on all tasks, the paired difference
/// (b - a) with its interval and McNemar's exact p.
fn paired_tests(planners: &[String], results: &[BTreeMap<(u64, u64), TaskResult>]) -> Value {
    let mut out = Vec::new();
    for i in 0..planners.len() {
        for j in i + 1..planners.len() {
            let (a, b) = (&results[i], &results[j]);
            let test = |keep: &dyn Fn(&TaskResult, &TaskResult) -> bool,
                        solved: &dyn Fn(&TaskResult) -> bool| {
                let (xs, ys): (Vec<bool>, Vec<bool>) = a
                    .iter()
                    .filter_map(|(k, ta)| b.get(k).map(|tb| (ta, tb)))
                    .filter(|(ta, tb)| keep(ta, tb))
                    .map(|(ta, tb)| (solved(ta), solved(tb)))
                    .unzip();
                match profile::paired(&xs, &ys, profile::BOOTSTRAP_RESAMPLES, profile::BOOTSTRAP_SEED) {
                    Some(d) => json!({
                        "tasks": d.tasks, "a_only": d.a_only, "b_only": d.b_only,
                        "diff_pct": d.diff_pct, "ci95": [d.ci95.0, d.ci95.1], "p": d.p,
                    }),
                    None => Value::Null,
                }
            };
            out.push(json!({
                "a": planners[i],
                "b": planners[j],
                "paper_protocol": test(&|ta, tb| ta.needs && tb.needs, &|t| t.once[2]),
                "all_tasks": test(&|_, _| true, &|t| t.any[2]),
            }));
        }
    }
    Value::Array(out)
}

/// Per planner: the paper's protocol, task-level (any seed) and single-seed success with
/// intervals, planning-time statistics of planned and of all episodes; then each pair of
/// planners compared on the same tasks.
pub fn summarise(planners: &[String], settings: &[Setting], rows: &[Value]) -> Value {
    let mut out = Vec::new();
    let mut results = Vec::new();
    for p in planners {
        let mine: Vec<&Value> = rows.iter().filter(|r| r["planner"] == json!(p)).collect();
        let once = |r: &Value| r["success"].as_bool() == Some(true) && r["replanning_ms"].is_null();
        let by_task = task_results(&mine);
        let column = |j: usize, once: bool| {
            rate_with_ci(
                &by_task.values().map(|t| if once { t.once[j] } else { t.any[j] }).collect::<Vec<_>>(),
            )
        };
        let overall = column(2, false);
        let share = |ok: &dyn Fn(&Value) -> bool| {
            100.0 * mine.iter().filter(|r| ok(r)).count() as f64 / mine.len().max(1) as f64
        };
        let single = share(&|r| r["success"].as_bool() == Some(true));
        let mut plan: Vec<f64> = mine.iter().filter_map(|r| r["planning_ms"].as_f64()).collect();
        plan.sort_by(f64::total_cmp);
        let mean = |key: &str| {
            let v: Vec<f64> = mine.iter().filter_map(|r| r[key].as_f64()).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        out.push(json!({
            "planner": p,
            "paper_protocol": paper_protocol(&by_task),
            "tasks": by_task.len(),
            "episodes": mine.len(),
            "reorient_pct": column(0, false).0,
            "place_pct": column(1, false).0,
            "overall_pct": overall.0,
            "overall_ci95": ci_json(overall.1),
            "single_seed_pct": single,
            "overall_one_reorientation_pct": column(2, true).0,
            "single_seed_one_reorientation_pct": share(&once),
            "picked_up_again_pct": share(&|r| !r["replanning_ms"].is_null()),
            "replanning_ms_mean": mean("replanning_ms"),
            "needs_reorientation_pct": 100.0 * mine.iter().filter(|r| r["needs_reorientation"].as_bool() == Some(true)).count() as f64 / mine.len().max(1) as f64,
            "planning_ms": {
                "mean": (!plan.is_empty()).then(|| plan.iter().sum::<f64>() / plan.len() as f64),
                "p50": profile::percentile(&plan, 50.0),
                "p99": profile::percentile(&plan, 99.0),
                "n": plan.len(),
            },
            "planning_ms_all_episodes": planning_of_all(&mine),
            "failures": failures_by_cause(&mine),
            "stage_ms_mean": {
                "perception": mean("perception_ms"),
                "grasps": mean("grasps_ms"),
                "sampling": mean("sampling_ms"),
                "motion_planning": mean("motion_planning_ms"),
            },
        }));
        results.push(by_task);
    }
    json!({ "settings": settings.len(), "planners": out, "paired": paired_tests(planners, &results) })
}

/// Episodes per failure reason, most frequent first (ties by name).
fn failures_by_cause(rows: &[&Value]) -> Value {
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for r in rows {
        if let Some(f) = r["failure"].as_str() {
            *counts.entry(f).or_default() += 1;
        }
    }
    let mut v: Vec<(&str, usize)> = counts.into_iter().collect();
    v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    Value::Array(v.into_iter().map(|(f, n)| json!({ "failure": f, "episodes": n })).collect())
}

/// Overall success against planning time (all tasks): per planner with planned episodes a dot
/// at (planning p50, overall %), a bar from it to the p99 and one across the success's 95%
/// interval; one colour per planner, named in the legend.
struct SuccessChart {
    points: Vec<PlannerPoint>,
    t_max: f64,
}

struct PlannerPoint {
    name: String,
    p50: f64,
    p99: f64,
    pct: f64,
    ci95: Option<(f64, f64)>,
}

impl SuccessChart {
    fn of(table: &Value) -> Self {
        let points: Vec<PlannerPoint> = table["planners"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|p| {
                let ms = &p["planning_ms"];
                let ci = &p["overall_ci95"];
                Some(PlannerPoint {
                    name: p["planner"].as_str().unwrap_or("?").to_string(),
                    p50: ms["p50"].as_f64()?,
                    p99: ms["p99"].as_f64()?,
                    pct: p["overall_pct"].as_f64()?,
                    ci95: ci[0].as_f64().zip(ci[1].as_f64()),
                })
            })
            .collect();
        let t_max = points.iter().map(|p| p.p99).fold(profile::DEFAULT_BUDGET_MS, f64::max) * 1.05;
        SuccessChart { points, t_max }
    }
}

impl plot::Chart for SuccessChart {
    fn size(&self) -> (u32, u32) {
        (640, 400)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> plot::DrawResult<DB> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption("Overall success against planning time, all tasks", (plot::FONT, 16))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..self.t_max, 0.0..100.0)?;
        chart
            .configure_mesh()
            .x_desc("planning time, ms (dot p50, bar to p99)")
            .y_desc("overall success, % (bar: 95% interval)")
            .x_label_formatter(&|ms| format!("{ms:.0}"))
            .y_label_formatter(&|pct| format!("{pct:.0}"))
            .label_style((plot::FONT, 12))
            .axis_desc_style((plot::FONT, 13))
            .draw()?;
        let budget = profile::DEFAULT_BUDGET_MS;
        chart
            .draw_series(DashedLineSeries::new([(budget, 0.0), (budget, 100.0)], 6, 4, RED.stroke_width(2)))?
            .label(format!("budget {budget:.0} ms"))
            .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], RED.stroke_width(2)));
        for (i, p) in self.points.iter().enumerate() {
            let c = plot::colour(i);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(p.p50, p.pct), (p.p99, p.pct)],
                c.stroke_width(2),
            )))?;
            if let Some((low, high)) = p.ci95 {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(p.p50, low), (p.p50, high)],
                    c.stroke_width(1),
                )))?;
            }
            chart
                .draw_series(std::iter::once(Circle::new((p.p50, p.pct), 5, c.filled())))?
                .label(format!("{} {:.1}%", p.name, p.pct))
                .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
        }
        plot::legend(&mut chart, SeriesLabelPosition::LowerRight, 12)?;
        Ok(())
    }
}

/// Says which split (`world::seed::Split`) the settings' scene seeds are in, warning loudly on
/// training seeds (the models saw them) and on a run that spans splits.
fn warn_about_split(settings: &[Setting]) {
    use world::seed::Split;
    let mut splits: Vec<Split> = settings.iter().map(|s| Split::of(s.seed)).collect();
    splits.dedup();
    match splits.as_slice() {
        [Split::Training] => eprintln!(
            "eval: WARNING: scene seeds below {} are the training split (training data is drawn \
             from it); figures from them are not held-out results",
            Split::VALIDATION_FROM
        ),
        [one] => eprintln!("eval: scene seeds of the {} split", one.name()),
        _ => eprintln!(
            "eval: WARNING: the scene seeds span splits ({}); keep tuning on validation seeds ({}-{}) \
             and report on the test range (from {})",
            splits.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "),
            Split::VALIDATION_FROM,
            Split::TEST_FROM - 1,
            Split::TEST_FROM
        ),
    }
}

fn markdown(table: &Value, record: &RunSettings) -> String {
    let f = |v: &Value| v.as_f64().map(|x| format!("{x:.1}")).unwrap_or_else(|| "-".into());
    let split = world::seed::Split::of(record.seed_base).name();
    let mut s = format!(
        "Regime: {}. Scene seeds from {} (the {split} split), {} settings x {} seeds, K = {}.\n\n",
        record.regime, record.seed_base, table["settings"], record.seeds, record.steps
    );
    if record.shard != Shard::WHOLE {
        s = format!(
            "Shard {} of the run: 1 in {} of its episodes (`reorient eval --merge` joins the shards).\n{s}",
            record.shard, record.shard.count
        );
    }
    let ci = |v: &Value| match v.as_array().map(|a| (a[0].as_f64(), a[1].as_f64())) {
        Some((Some(low), Some(high))) => format!("{low:.1}-{high:.1}"),
        _ => "-".into(),
    };
    let name = |p: &Value| p["planner"].as_str().unwrap_or("?").to_string();
    s += &format!(
        "The paper's protocol: the tasks every seed of which needed a reorientation, one \
         reorientation, a task solved if any of its {} seeds solved it; 95% intervals by bootstrap \
         over tasks.\n\n",
        record.seeds
    );
    s += "| planner | tasks | reorient % | place % | overall % | overall 95% interval |\n|---|---|---|---|---|---|\n";
    for p in table["planners"].as_array().into_iter().flatten() {
        let pp = &p["paper_protocol"];
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            name(p),
            pp["tasks"],
            f(&pp["reorient_pct"]),
            f(&pp["place_pct"]),
            f(&pp["overall_pct"]),
            ci(&pp["ci95"]["overall"]),
        );
    }
    s += "\nEach pair on the same tasks (b - a, percentage points, paired bootstrap interval; McNemar's \
          exact p over the tasks only one solved). \"Ahead\" only where the interval excludes 0.\n\n\
          | a | b | protocol: tasks | only a | only b | b - a | 95% interval | p | all tasks: b - a | 95% interval | p |\n\
          |---|---|---|---|---|---|---|---|---|---|---|\n";
    for d in table["paired"].as_array().into_iter().flatten() {
        let (pp, all) = (&d["paper_protocol"], &d["all_tasks"]);
        let p_of = |v: &Value| v["p"].as_f64().map_or("-".into(), |p| format!("{p:.3}"));
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            d["a"].as_str().unwrap_or("?"),
            d["b"].as_str().unwrap_or("?"),
            pp["tasks"],
            pp["a_only"],
            pp["b_only"],
            f(&pp["diff_pct"]),
            ci(&pp["ci95"]),
            p_of(pp),
            f(&all["diff_pct"]),
            ci(&all["ci95"]),
            p_of(all),
        );
    }
    s += "\nAll tasks, up to 3 reorientations (a pick-up from a settle no regrasp served), a task solved \
          if any seed solved it; planning time of the planned episodes, then of all (a failed \
          episode's until the planner gave up), within budget as a share of all episodes:\n\n";
    s += "| planner | reorient % | place % | overall % | overall 95% interval | single-seed % | planning ms mean | p50 | p99 | all p50 | all p99 | within budget % | perception | grasps | sampling | motion planning |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    let mut again = String::from(
        "\nPicked up again from a settle no regrasp served (`episode::MAX_REORIENTATIONS`); without \
         that, one reorientation per episode as in the paper:\n\n\
         | planner | episodes picked up again % | replanning ms mean | overall %, one reorientation | single-seed %, one reorientation |\n\
         |---|---|---|---|---|\n",
    );
    for p in table["planners"].as_array().into_iter().flatten() {
        let t = &p["planning_ms"];
        let st = &p["stage_ms_mean"];
        let all = &p["planning_ms_all_episodes"];
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            p["planner"].as_str().unwrap_or("?"),
            f(&p["reorient_pct"]),
            f(&p["place_pct"]),
            f(&p["overall_pct"]),
            ci(&p["overall_ci95"]),
            f(&p["single_seed_pct"]),
            f(&t["mean"]),
            f(&t["p50"]),
            f(&t["p99"]),
            f(&all["p50"]),
            f(&all["p99"]),
            f(&all["within_budget_pct"]),
            f(&st["perception"]),
            f(&st["grasps"]),
            f(&st["sampling"]),
            f(&st["motion_planning"]),
        );
        again += &format!(
            "| {} | {} | {} | {} | {} |\n",
            p["planner"].as_str().unwrap_or("?"),
            f(&p["picked_up_again_pct"]),
            f(&p["replanning_ms_mean"]),
            f(&p["overall_one_reorientation_pct"]),
            f(&p["single_seed_one_reorientation_pct"]),
        );
    }
    let mut causes = String::from("\nFailures by cause (episodes):\n\n| planner | failures |\n|---|---|\n");
    for p in table["planners"].as_array().into_iter().flatten() {
        let list: Vec<String> = (p["failures"].as_array().into_iter().flatten())
            .map(|c| format!("{} {}", c["failure"].as_str().unwrap_or("?"), c["episodes"]))
            .collect();
        causes += &format!("| {} | {} |\n", p["planner"].as_str().unwrap_or("?"), list.join(", "));
    }
    s + &again + &causes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_split_the_jobs_into_disjoint_parts_balanced_over_planners() {
        let planners = ["a".to_string(), "b".to_string(), "c".to_string()];
        let settings: Vec<Setting> = (0..5).map(|i| Setting { seed: 100 + i, task: 1 }).collect();
        let all = all_jobs(&planners, &settings, 3);
        assert_eq!(all.len(), 45);
        for n in 1..=7 {
            let parts: Vec<Vec<Job>> =
                (1..=n).map(|i| shard_jobs(&all, Shard { index: i, count: n })).collect();
            assert_eq!(parts.iter().map(Vec::len).sum::<usize>(), all.len());
            let keys: HashSet<String> = parts.iter().flatten().map(job_key).collect();
            assert_eq!(keys.len(), all.len(), "{n} parts: disjoint and complete");
            for part in &parts {
                for p in &planners {
                    let c = part.iter().filter(|j| &j.0 == p).count();
                    assert!(c == 15 / n || c == 15_usize.div_ceil(n), "{n} parts: {c} jobs of {p}");
                }
            }
        }
    }

    #[test]
    fn rows_are_put_in_job_order_once_each() {
        let settings = [Setting { seed: 7, task: 0 }];
        let jobs = all_jobs(&["p".to_string()], &settings, 3);
        let row = |k: u64, n: u64| json!({ "key": key("p", settings[0], k), "n": n });
        let rows = vec![row(2, 0), row(0, 1), json!({ "key": "q/7/0/0" }), row(0, 2), row(1, 3)];
        let got: Vec<u64> =
            in_job_order(&jobs, rows, |r| r).iter().map(|r| r["n"].as_u64().unwrap_or(9)).collect();
        assert_eq!(got, [1, 3, 0]);
    }

    #[test]
    fn differences_name_each_field_and_both_values() {
        let a = json!({ "steps": 20, "keep": null, "shard": { "index": 1, "count": 2 }, "models_dir": "x" });
        let b = json!({ "steps": 10, "keep": null, "shard": { "index": 2, "count": 2 }, "models_dir": "y", "new": 1 });
        let d = differences(&a, &b, &["models_dir"]);
        let want = [("new", "absent", "1"), ("shard.index", "1", "2"), ("steps", "20", "10")];
        assert_eq!(d, want.map(|(f, x, y)| (f.to_string(), x.to_string(), y.to_string())));
        assert_eq!(differences(&a, &b, &["models_dir", "shard", "steps", "new"]), []);
    }

    #[test]
    fn the_manifest_hash_follows_the_manifest_and_the_model_cards() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let manifest = "schema = 1\ntraining_commit = \"abc\"\n[[model]]\nname = \"m1\"\nfile = \"m1.onnx\"\n\
                        sha256 = \"00\"\nbytes = 1\nmetadata = \"m1.json\"\ninputs = []\noutputs = []\n";
        let write = |name: &str, text: &str| {
            std::fs::write(dir.path().join(name), text).unwrap_or_else(|e| panic!("{e}"))
        };
        write("manifest.toml", manifest);
        write("m1.json", "{\"keep\": 5}");
        let first = manifest_hash(dir.path()).unwrap_or_else(|e| panic!("{e:#}"));
        assert!(first.starts_with("sha256:") && first.len() == 7 + 64, "{first}");
        assert_eq!(manifest_hash(dir.path()).ok(), Some(first.clone()));
        write("m1.json", "{\"keep\": 6}");
        let second = manifest_hash(dir.path()).unwrap_or_else(|e| panic!("{e:#}"));
        assert_ne!(first, second, "a model card changed");
        write("manifest.toml", &manifest.replace("abc", "abd"));
        assert_ne!(manifest_hash(dir.path()).ok(), Some(second), "the manifest changed");
    }

    #[test]
    fn a_success_after_a_pick_up_from_a_settle_counts_only_with_it() {
        let row = |seed: u64, task: u64, success: bool, again: Option<f64>| {
            json!({ "planner": "p", "seed": seed, "task_index": task, "success": success,
                    "reorient_success": success, "place_success": success, "replanning_ms": again,
                    "needs_reorientation": true, "planning_ms": 100.0 })
        };
        // Task (1, 0): one seed succeeds after a second reorientation, the other fails. Task
        // (2, 0): a success with one reorientation, and one with two.
        let rows = [
            row(1, 0, true, Some(20.0)),
            row(1, 0, false, None),
            row(2, 0, true, None),
            row(2, 0, true, Some(40.0)),
        ];
        let settings = [Setting { seed: 1, task: 0 }, Setting { seed: 2, task: 0 }];
        let t = summarise(&["p".to_string()], &settings, &rows);
        let p = &t["planners"][0];
        assert_eq!(p["overall_pct"], json!(100.0));
        assert_eq!(p["single_seed_pct"], json!(75.0));
        assert_eq!(p["overall_one_reorientation_pct"], json!(50.0));
        assert_eq!(p["single_seed_one_reorientation_pct"], json!(25.0));
        assert_eq!(p["picked_up_again_pct"], json!(50.0));
        assert_eq!(p["replanning_ms_mean"], json!(30.0));
    }

    #[test]
    fn the_paper_protocol_counts_tasks_that_need_a_reorientation_with_one_and_pairs_planners() {
        let row =
            |planner: &str, task: u64, success: bool, again: Option<f64>, needs: bool, plan: Option<f64>| {
                json!({ "planner": planner, "seed": 7, "task_index": task, "success": success,
                    "reorient_success": success, "place_success": success, "replanning_ms": again,
                    "needs_reorientation": needs, "planning_ms": plan, "total_ms": 1500.0 })
            };
        let mut rows = Vec::new();
        for seed_row in 0..2 {
            // Task 3 found a direct pick-and-place in one seed: not the protocol's.
            let direct = seed_row == 0;
            rows.extend([
                row("a", 0, true, None, true, Some(100.0)),
                row("a", 1, true, Some(50.0), true, Some(100.0)),
                row("a", 2, false, None, true, None),
                row("a", 3, true, None, !direct, Some(100.0)),
                row("b", 0, true, None, true, Some(200.0)),
                row("b", 1, true, None, true, Some(200.0)),
                row("b", 2, true, None, true, Some(200.0)),
                row("b", 3, true, None, !direct, Some(200.0)),
            ]);
        }
        let settings: Vec<Setting> = (0..4).map(|task| Setting { seed: 7, task }).collect();
        let t = summarise(&["a".to_string(), "b".to_string()], &settings, &rows);
        let (a, b) = (&t["planners"][0], &t["planners"][1]);
        assert_eq!(a["paper_protocol"]["tasks"], json!(3));
        // Task 1 only with a pick-up from a settle: not with one reorientation.
        let third = 100.0 / 3.0;
        assert!((a["paper_protocol"]["overall_pct"].as_f64().unwrap() - third).abs() < 1e-9);
        assert_eq!(b["paper_protocol"]["overall_pct"], json!(100.0));
        assert_eq!(a["overall_pct"], json!(75.0), "all tasks, up to three reorientations");
        // Failed episodes count in the planning time of all episodes, never within budget.
        let all = &a["planning_ms_all_episodes"];
        assert_eq!(all["n"], json!(8));
        assert_eq!(all["within_budget_pct"], json!(75.0));
        assert_eq!(all["p99"], json!(1500.0));
        let pair = &t["paired"][0];
        assert_eq!((pair["a"].as_str(), pair["b"].as_str()), (Some("a"), Some("b")));
        assert_eq!(pair["paper_protocol"]["tasks"], json!(3));
        assert_eq!(
            (pair["paper_protocol"]["a_only"].as_u64(), pair["paper_protocol"]["b_only"].as_u64()),
            (Some(0), Some(2))
        );
        assert_eq!(pair["paper_protocol"]["p"], json!(0.5));
        assert_eq!(pair["all_tasks"]["b_only"], json!(1));
    }
}
