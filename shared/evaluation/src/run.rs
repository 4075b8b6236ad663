//! Running a run's (or shard's) episodes in parallel, resumably, and merging shards.

use std::collections::{BTreeMap, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use language::phrasings::{Sentence, for_task};
use scene::Scene;
use world::Catalogue;

use crate::error::{EvalError, Result};
use crate::jobs::{Job, all_jobs, in_job_order, job_key, shard_jobs};
use crate::report::{SuccessChart, markdown};
use crate::row::{EpisodeRow, LoggedRow, read_log};
use crate::runner::{ModelSettings, Runner};
use crate::settings::{
    NOT_COMPARED, RunSettings, SamplerSettings, Setting, balanced_settings, claim_dir, differences,
    read_settings,
};
use crate::shard::Shard;
use crate::table::{Table, summarise};

/// One `reorient eval` run (or shard of one).
pub struct EvalRun<'a> {
    pub planners: Vec<String>,
    pub tasks: usize,
    pub seeds: u64,
    pub seed_base: u64,
    pub regime: episode::Regime,
    /// The world the episodes run in.
    pub world: world::Realism,
    pub shard: Shard,
    /// Worker threads, one planner each.
    pub threads: usize,
    /// Gets `episodes.jsonl`, `settings.json`, the tables and the chart.
    pub out: &'a Path,
    pub models: ModelSettings<'a>,
    pub sampler: SamplerSettings,
    /// A phrasings file to ask the tasks in, instead of the generator's sentences.
    pub sentences: Option<&'a Path>,
    /// The planning budget the tables judge the episodes by, ms ([`crate::within_budget`]).
    pub budget_ms: f64,
}

/// What a run or a merge wrote into its directory.
pub struct Written {
    pub table: Table,
    /// `table.md`.
    pub markdown: String,
}

/// How far a run has got, for a progress bar.
pub enum Progress {
    /// The episodes this run has to do.
    Start { todo: usize },
    /// One more done.
    Episode,
}

/// The planners checked: non-empty, with positive tasks and seeds, and every planner loaded
/// once before any work starts, so an unknown name or missing model fails now.
pub fn check_planners(run: &EvalRun) -> Result<()> {
    if run.planners.is_empty() || run.tasks == 0 || run.seeds == 0 {
        return Err(EvalError::Refused(
            "--planners, --tasks and --seeds must each be non-empty / positive".into(),
        ));
    }
    let catalogue = Catalogue::builtin();
    for p in &run.planners {
        Runner::open(p, &run.models, &run.sampler, (run.regime, run.world), &catalogue)?;
    }
    Ok(())
}

/// The run's settings chosen and recorded (a directory of other settings is refused), this
/// shard's episodes not yet in `episodes.jsonl` run in parallel, then the tables and chart
/// written.
pub fn run(run: &EvalRun, progress: &(dyn Fn(Progress) + Sync)) -> Result<Written> {
    check_planners(run)?;
    let record = RunSettings::of(
        (run.regime, run.world),
        &run.planners,
        (run.tasks, run.seeds, run.seed_base),
        &run.sampler,
        run.models.dir,
        run.models.threads,
        run.shard,
        run.sentences,
    )?;
    std::fs::create_dir_all(run.out).map_err(EvalError::io("creating", run.out))?;
    claim_dir(run.out, &record, "this run")?;
    let catalogue = Catalogue::builtin();
    let settings = balanced_settings(&catalogue, run.seed_base, run.tasks)?;
    warn_about_split(&settings);
    let all = all_jobs(&run.planners, &settings, run.seeds);
    let jobs = shard_jobs(&all, run.shard);
    let log_path = run.out.join("episodes.jsonl");
    let mut rows: Vec<EpisodeRow> = read_log(&log_path).into_iter().map(|l| l.row).collect();
    let done: HashSet<&str> = rows.iter().map(|r| r.key.as_str()).collect();
    let todo: Vec<Job> = jobs.iter().filter(|j| !done.contains(job_key(j).as_str())).cloned().collect();
    let part = if run.shard == Shard::WHOLE {
        String::new()
    } else {
        format!(", shard {}: {} of them", run.shard, jobs.len())
    };
    eprintln!(
        "eval: {} planners x {} tasks x {} seeds = {} episodes{part}, {} done, {} to run on {} threads",
        run.planners.len(),
        settings.len(),
        run.seeds,
        all.len(),
        jobs.len() - todo.len(),
        todo.len(),
        run.threads
    );
    let sentences = run
        .sentences
        .map(language::phrasings::parse)
        .transpose()
        .map_err(EvalError::failed("--sentences"))?;
    progress(Progress::Start { todo: todo.len() });
    rows.extend(run_jobs(run, &catalogue, sentences.as_deref(), &todo, &log_path, progress)?);
    write_results(run.out, &record, &settings, &in_job_order(&jobs, rows, |r| r.key.as_str()), run.budget_ms)
}

/// The shards' `settings.json` checked (the same settings, each part of one split exactly
/// once) and their episodes checked complete, then `out` gets the merged `episodes.jsonl`,
/// `settings.json` and the tables and chart of the whole run, judged by `budget_ms`, or where
/// that is `None` by the budget the shards' own tables were judged by.
/// Nothing is run.
pub fn merge(dirs: &[PathBuf], out: &Path, budget_ms: Option<f64>) -> Result<Written> {
    let refuse = |why: String| Err(EvalError::Refused(format!("--merge: {why}")));
    let dirs: Vec<&PathBuf> = dirs.iter().filter(|d| !d.as_os_str().is_empty()).collect();
    if dirs.is_empty() {
        return refuse("no directories given".into());
    }
    let mut shards: Vec<(&Path, serde_json::Value, RunSettings)> = Vec::new();
    for d in &dirs {
        let Some(v) = read_settings(d)? else {
            return refuse(format!(
                "{} has no settings.json (not the --out of a `reorient eval --shard` run)",
                d.display()
            ));
        };
        let path = d.join("settings.json");
        let s: RunSettings =
            serde_json::from_value(v.clone()).map_err(|source| EvalError::Json { path, source })?;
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
            return refuse(format!("shards of different settings ({})", list.join("; ")));
        }
    }
    let count = first.shard.count;
    let mut owner: Vec<Option<&Path>> = vec![None; count];
    for (d, _, s) in &shards {
        if s.shard.count != count || s.shard.index == 0 || s.shard.index > count {
            return refuse(format!(
                "{} is shard {}, {} is shard {}: parts of different splits",
                first_dir.display(),
                first.shard,
                d.display(),
                s.shard
            ));
        }
        if let Some(other) = owner[s.shard.index - 1] {
            return refuse(format!(
                "shard {} given twice ({} and {}): the shards overlap",
                s.shard,
                other.display(),
                d.display()
            ));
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
        return refuse(format!("shard {} missing: the merge needs all {count} shards", missing.join(", ")));
    }
    std::fs::create_dir_all(out).map_err(EvalError::io("creating", out))?;
    let out_real = std::fs::canonicalize(out).map_err(EvalError::io("resolving", out))?;
    for (d, _, _) in &shards {
        if std::fs::canonicalize(d).is_ok_and(|r| r == out_real) {
            return refuse(format!(
                "--out {} is one of the shards; merge into another directory",
                out.display()
            ));
        }
    }
    let catalogue = Catalogue::builtin();
    let settings = balanced_settings(&catalogue, first.seed_base, first.tasks)?;
    let all = all_jobs(&first.planners, &settings, first.seeds);
    let mut rows: Vec<LoggedRow> = Vec::new();
    for (d, _, s) in &shards {
        let jobs = shard_jobs(&all, s.shard);
        let got = in_job_order(&jobs, read_log(&d.join("episodes.jsonl")), |l| l.row.key.as_str());
        if got.len() < jobs.len() {
            let have: HashSet<&str> = got.iter().map(|l| l.row.key.as_str()).collect();
            let gap = jobs.iter().map(job_key).find(|k| !have.contains(k.as_str())).unwrap_or_default();
            return refuse(format!(
                "{} (shard {}) has {} of its {} episodes ({gap} and others not run); finish it by rerunning its eval command",
                d.display(),
                s.shard,
                got.len(),
                jobs.len()
            ));
        }
        rows.extend(got);
    }
    let budget_ms = match budget_ms {
        Some(ms) => ms,
        None => shards_budget(first_dir, shards[1..].iter().map(|(d, _, _)| *d))?,
    };
    // The shards' lines are copied as they are (a row parsed and written again could differ in a
    // float's last digit).
    let (rows, lines): (Vec<EpisodeRow>, Vec<String>) =
        in_job_order(&all, rows, |l| l.row.key.as_str()).into_iter().map(|l| (l.row, l.line)).unzip();
    let record = RunSettings { shard: Shard::WHOLE, ..first.clone() };
    claim_dir(out, &record, "the merged shards")?;
    let log_path = out.join("episodes.jsonl");
    std::fs::write(&log_path, lines.iter().map(|l| format!("{l}\n")).collect::<String>())
        .map_err(EvalError::io("writing", &log_path))?;
    eprintln!("eval: merged {count} shards, {} episodes, into {}", rows.len(), out.display());
    write_results(out, &record, &settings, &rows, budget_ms)
}

/// The budget every shard's `table.json` was judged by (`first` and the `rest`): parts run with
/// `--budget-ms 2500` merge into a table judged at 2.5 s, not at the default. Shards judged by
/// different budgets, or one without its table, are refused: the merge cannot tell which
/// budget was meant.
fn shards_budget<'a>(first: &Path, rest: impl IntoIterator<Item = &'a Path>) -> Result<f64> {
    let budget_of = |d: &Path| -> Result<f64> {
        let path = d.join("table.json");
        let text = std::fs::read_to_string(&path).map_err(|_| {
            EvalError::Refused(format!(
                "--merge: {} has no table.json to take the budget from; give --budget-ms",
                d.display()
            ))
        })?;
        let table: Table = serde_json::from_str(&text).map_err(|source| EvalError::Json { path, source })?;
        Ok(table.budget_ms)
    };
    let ms = budget_of(first)?;
    for d in rest {
        let other = budget_of(d)?;
        if other != ms {
            return Err(EvalError::Refused(format!(
                "--merge: {} was judged by a budget of {ms} ms, {} by {other} ms; give --budget-ms",
                first.display(),
                d.display()
            )));
        }
    }
    Ok(ms)
}

/// Runs `todo` on the run's threads, each taking the next job and loading each planner once;
/// scenes are generated once and shared. Every finished episode's row is appended to
/// `log_path` at once (flushed), and the new rows are returned.
fn run_jobs(
    run: &EvalRun,
    catalogue: &Catalogue,
    sentences: Option<&[Sentence]>,
    todo: &[Job],
    log_path: &Path,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<Vec<EpisodeRow>> {
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log_path)
        .map_err(EvalError::io("opening", log_path))?;
    let log = Mutex::new(file);
    let next = AtomicUsize::new(0);
    let new_rows = Mutex::new(Vec::new());
    let scenes: Mutex<BTreeMap<u64, Arc<Scene>>> = Mutex::new(BTreeMap::new());
    let poisoned = || EvalError::Refused("an eval worker panicked".into());
    std::thread::scope(|scope| -> Result<()> {
        let mut handles = Vec::new();
        for _ in 0..run.threads.max(1) {
            handles.push(scope.spawn(|| -> Result<()> {
                let mut loaded: BTreeMap<String, Runner> = BTreeMap::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = todo.get(i) else { return Ok(()) };
                    let (name, s, k) = job;
                    if !loaded.contains_key(name) {
                        let runner = Runner::open(
                            name,
                            &run.models,
                            &run.sampler,
                            (run.regime, run.world),
                            catalogue,
                        )?;
                        loaded.insert(name.clone(), runner);
                    }
                    let Some(planner) = loaded.get_mut(name) else { return Err(poisoned()) };
                    let scene = shared_scene(&scenes, catalogue, sentences, s.seed)?;
                    let o = planner.run(catalogue, &scene, s.task, *k, run.regime)?;
                    let row = EpisodeRow::of(job, &o, &scene.tasks[s.task], (run.regime, run.world));
                    let line = serde_json::to_string(&row).map_err(EvalError::failed("writing a row"))?;
                    {
                        let mut f = log.lock().map_err(|_| poisoned())?;
                        writeln!(f, "{line}")
                            .and_then(|()| f.flush())
                            .map_err(EvalError::io("writing", log_path))?;
                    }
                    new_rows.lock().map_err(|_| poisoned())?.push(row);
                    progress(Progress::Episode);
                }
            }));
        }
        for h in handles {
            h.join().map_err(|_| poisoned())??;
        }
        Ok(())
    })?;
    new_rows.into_inner().map_err(|_| poisoned())
}

/// Scene `seed` from the workers' shared cache, generated (outside the lock) on first use, its
/// tasks asked in `sentences` when given ([`for_task`]).
fn shared_scene(
    scenes: &Mutex<BTreeMap<u64, Arc<Scene>>>,
    catalogue: &Catalogue,
    sentences: Option<&[Sentence]>,
    seed: u64,
) -> Result<Arc<Scene>> {
    let poisoned = || EvalError::Refused("an eval worker panicked".into());
    if let Some(sc) = scenes.lock().map_err(|_| poisoned())?.get(&seed).cloned() {
        return Ok(sc);
    }
    let mut scene = Scene::generate(catalogue, seed).map_err(EvalError::failed(format!("scene {seed}")))?;
    if let Some(sentences) = sentences {
        for (i, task) in scene.tasks.iter_mut().enumerate() {
            let pick = seed.wrapping_mul(31).wrapping_add(i as u64);
            let Some(text) = for_task(sentences, task, pick) else {
                return Err(EvalError::Refused(format!(
                    "--sentences has no sentence asking for {} on the {} shelf facing {} (scene {seed}, task {i})",
                    task.target_class.ycb_id(),
                    task.level.name(),
                    task.face.name()
                )));
            };
            task.prompt = text.to_string();
        }
    }
    let sc = Arc::new(scene);
    scenes.lock().map_err(|_| poisoned())?.insert(seed, sc.clone());
    Ok(sc)
}

/// `table.json`, `table.md` and the chart `success_vs_time.svg` / `.png` in `out`, from the
/// rows of a run, a shard or merged shards, judged by the planning budget `budget_ms`.
pub fn write_results(
    out: &Path,
    record: &RunSettings,
    settings: &[Setting],
    rows: &[EpisodeRow],
    budget_ms: f64,
) -> Result<Written> {
    let table = summarise((&record.regime, &record.world, budget_ms), &record.planners, settings, rows);
    let write = |name: &str, bytes: &[u8]| {
        let path = out.join(name);
        std::fs::write(&path, bytes).map_err(EvalError::io("writing", path))
    };
    let json = serde_json::to_string_pretty(&table).map_err(EvalError::failed("writing table.json"))?;
    write("table.json", (json + "\n").as_bytes())?;
    let md = markdown(&table, record);
    write("table.md", md.as_bytes())?;
    let chart = SuccessChart::of(&table);
    write(
        "success_vs_time.svg",
        plot::svg(&chart).map_err(EvalError::failed("drawing the chart"))?.as_bytes(),
    )?;
    write("success_vs_time.png", &plot::png(&chart).map_err(EvalError::failed("drawing the chart"))?)?;
    Ok(Written { table, markdown: md })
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
