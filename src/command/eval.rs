//! `reorient eval`: the paper's protocol in-process (docs/reference.md, section 9). Held-out scene-task
//! settings balanced over target objects and faces, each run with several episode seeds; a task
//! succeeds when any seed does. Episodes run in parallel (one planner per worker); every
//! episode is deterministic from (scene seed, task index, episode seed), and results are
//! appended to `episodes.jsonl` as they finish, so an interrupted run resumes where it stopped.
//! Writes `table.md`, `table.json` and the plot `success_vs_time.svg` / `.png`.

use std::collections::{BTreeMap, HashSet};
use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{Value, json};
use world::{Catalogue, ObjectClass, Scene};

use crate::cli::EvalArgs;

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

/// `reorient eval`: the planners checked, the settings chosen, the episodes not yet in
/// `episodes.jsonl` run in parallel, then the tables and plots written and the table printed.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let planners = planner_names(args)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let catalogue = Catalogue::builtin();
    let settings = balanced_settings(&catalogue, args.seed_base, args.tasks)?;
    let log_path = args.out.join("episodes.jsonl");
    let mut rows = read_log(&log_path);
    let done: HashSet<String> = rows.iter().filter_map(|v| v["key"].as_str().map(String::from)).collect();
    let todo = jobs_to_run(&planners, &settings, args.seeds, &done);
    let threads =
        args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    eprintln!(
        "eval: {} planners x {} tasks x {} seeds = {} episodes, {} done, {} to run on {threads} threads",
        planners.len(),
        settings.len(),
        args.seeds,
        planners.len() * settings.len() * args.seeds as usize,
        done.len(),
        todo.len()
    );
    rows.extend(run_jobs(args, &catalogue, &todo, &log_path, threads)?);
    let keep: HashSet<String> = planners
        .iter()
        .flat_map(|p| settings.iter().flat_map(move |&s| (0..args.seeds).map(move |k| key(p, s, k))))
        .collect();
    rows.retain(|r| r["key"].as_str().is_some_and(|k| keep.contains(k)));
    write_results(args, &planners, &settings, &rows)
}

/// The `--planners` list, checked: non-empty, with positive `--tasks` and `--seeds`, and every
/// planner loaded once before any work starts, so an unknown name or missing model fails now.
fn planner_names(args: &EvalArgs) -> anyhow::Result<Vec<String>> {
    let planners: Vec<String> =
        args.planners.split(',').map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect();
    if planners.is_empty() || args.tasks == 0 || args.seeds == 0 {
        anyhow::bail!("--planners, --tasks and --seeds must each be non-empty / positive");
    }
    for p in &planners {
        super::planner(p, &args.models, &args.sampler)?;
    }
    Ok(planners)
}

/// The rows of an earlier run's `episodes.jsonl` (none if there is no file). A line cut off by
/// an interrupted run is dropped, with a note, and its episode redone, not trusted.
fn read_log(log_path: &std::path::Path) -> Vec<Value> {
    let mut rows = Vec::new();
    if let Ok(text) = std::fs::read_to_string(log_path) {
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<Value>(line) {
                Ok(v) if v.get("key").is_some() => rows.push(v),
                _ => eprintln!("{}:{}: incomplete line, episode will be rerun", log_path.display(), i + 1),
            }
        }
    }
    rows
}

/// Every (planner, setting, episode seed) whose key is not in `done`, planner by planner.
fn jobs_to_run(planners: &[String], settings: &[Setting], seeds: u64, done: &HashSet<String>) -> Vec<Job> {
    let mut todo = Vec::new();
    for p in planners {
        for &s in settings {
            for k in 0..seeds {
                if !done.contains(&key(p, s, k)) {
                    todo.push((p.clone(), s, k));
                }
            }
        }
    }
    todo
}

/// Runs `todo` on `threads` workers, each taking the next job and loading each planner once;
/// scenes are generated once and shared. Every finished episode's row is appended to
/// `log_path` at once (flushed), and the new rows are returned.
fn run_jobs(
    args: &EvalArgs,
    catalogue: &Catalogue,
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
                let mut loaded: BTreeMap<String, Box<dyn ::episode::Planner>> = BTreeMap::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some((name, s, k)) = todo.get(i) else { return Ok(()) };
                    if !loaded.contains_key(name) {
                        loaded.insert(name.clone(), super::planner(name, &args.models, &args.sampler)?);
                    }
                    let planner = loaded.get_mut(name).context("planner loaded")?;
                    let scene = shared_scene(&scenes, catalogue, s.seed)?;
                    let row = episode_row(catalogue, &scene, name, *s, *k, planner.as_mut())?;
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

/// Scene `seed` from the workers' shared cache, generated (outside the lock) on first use.
fn shared_scene(
    scenes: &Mutex<BTreeMap<u64, Arc<Scene>>>,
    catalogue: &Catalogue,
    seed: u64,
) -> anyhow::Result<Arc<Scene>> {
    let cached = scenes.lock().map_err(|_| anyhow::anyhow!("poisoned"))?.get(&seed).cloned();
    Ok(match cached {
        Some(sc) => sc,
        None => {
            let sc = Arc::new(Scene::generate(catalogue, seed)?);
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
    planner: &mut dyn ::episode::Planner,
) -> anyhow::Result<Value> {
    let o = episode::run_episode(catalogue, scene, s.task, planner, k)
        .with_context(|| format!("scene {} task {}", s.seed, s.task))?;
    let task = &scene.tasks[s.task];
    let mut row = o.to_json();
    row["key"] = json!(key(planner_name, s, k));
    row["planner"] = json!(planner_name);
    row["target_class"] = json!(task.target_class.ycb_id());
    row["face"] = json!(task.face.name());
    Ok(row)
}

/// `table.json`, `table.md` and the plots `success_vs_time.svg` / `.png` in `--out`; prints
/// the table.
fn write_results(
    args: &EvalArgs,
    planners: &[String],
    settings: &[Setting],
    rows: &[Value],
) -> anyhow::Result<()> {
    let table = summarise(planners, settings, rows);
    std::fs::write(args.out.join("table.json"), serde_json::to_string_pretty(&table)? + "\n")?;
    let md = markdown(&table, args);
    std::fs::write(args.out.join("table.md"), &md)?;
    std::fs::write(args.out.join("success_vs_time.svg"), plot_svg(&table))?;
    plot_png(&table).write_png(&args.out.join("success_vs_time.png"))?;
    super::print(&md)
}

/// Per planner: task-level (any seed) and single-seed success, planning-time statistics.
pub fn summarise(planners: &[String], settings: &[Setting], rows: &[Value]) -> Value {
    let mut out = Vec::new();
    for p in planners {
        let mine: Vec<&Value> = rows.iter().filter(|r| r["planner"] == json!(p)).collect();
        // Successes, and those without a pick-up from a settle (the paper's single reorientation:
        // the episode runs identically up to that point).
        let once = |r: &Value| r["success"].as_bool() == Some(true) && r["replanning_ms"].is_null();
        let mut by_task: BTreeMap<(u64, u64), [bool; 4]> = BTreeMap::new();
        for r in &mine {
            let t = by_task
                .entry((r["seed"].as_u64().unwrap_or(0), r["task_index"].as_u64().unwrap_or(0)))
                .or_default();
            for (j, f) in ["reorient_success", "place_success", "success"].iter().enumerate() {
                t[j] |= r[*f].as_bool().unwrap_or(false);
            }
            t[3] |= once(r);
        }
        let n_tasks = by_task.len().max(1) as f64;
        let rate = |j: usize| 100.0 * by_task.values().filter(|t| t[j]).count() as f64 / n_tasks;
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
            "tasks": by_task.len(),
            "episodes": mine.len(),
            "reorient_pct": rate(0),
            "place_pct": rate(1),
            "overall_pct": rate(2),
            "single_seed_pct": single,
            "overall_one_reorientation_pct": rate(3),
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
            "stage_ms_mean": {
                "perception": mean("perception_ms"),
                "grasps": mean("grasps_ms"),
                "sampling": mean("sampling_ms"),
                "motion_planning": mean("motion_planning_ms"),
            },
        }));
    }
    json!({ "settings": settings.len(), "planners": out })
}

/// What the success-against-time plot shows: per planner with planned episodes, its name,
/// planning p50 and p99 (ms) and overall success (%), and the time axis's end.
struct Plot {
    points: Vec<(String, f64, f64, f64)>,
    t_max: f64,
}

const PLOT_W: f64 = 640.0;
const PLOT_H: f64 = 400.0;
const PLOT_MARGIN: f64 = 60.0;
const PLOT_COLOURS: [[u8; 3]; 6] = [
    [0x1f, 0x77, 0xb4],
    [0xd6, 0x27, 0x28],
    [0x2c, 0xa0, 0x2c],
    [0x94, 0x67, 0xbd],
    [0xff, 0x7f, 0x0e],
    [0x8c, 0x56, 0x4b],
];

impl Plot {
    fn of(table: &Value) -> Self {
        let rows: Vec<&Value> = table["planners"].as_array().map(|a| a.iter().collect()).unwrap_or_default();
        let points: Vec<(String, f64, f64, f64)> = rows
            .iter()
            .filter_map(|p| {
                let ms = &p["planning_ms"];
                Some((
                    p["planner"].as_str().unwrap_or("?").to_string(),
                    ms["p50"].as_f64()?,
                    ms["p99"].as_f64()?,
                    p["overall_pct"].as_f64()?,
                ))
            })
            .collect();
        let t_max = points.iter().map(|p| p.2).fold(100.0f64, f64::max) * 1.1;
        Plot { points, t_max }
    }

    fn x(&self, ms: f64) -> f64 {
        PLOT_MARGIN + (PLOT_W - 2.0 * PLOT_MARGIN) * ms / self.t_max
    }

    fn y(&self, pct: f64) -> f64 {
        PLOT_H - PLOT_MARGIN - (PLOT_H - 2.0 * PLOT_MARGIN) * pct / 100.0
    }
}

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// Overall success against planning time (p50 dot, bar to p99), one colour per planner.
fn plot_svg(table: &Value) -> String {
    let plot = Plot::of(table);
    let (w, h, m) = (PLOT_W, PLOT_H, PLOT_MARGIN);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <line x1=\"{m}\" y1=\"{b}\" x2=\"{r}\" y2=\"{b}\" stroke=\"black\"/>\n\
         <line x1=\"{m}\" y1=\"{m}\" x2=\"{m}\" y2=\"{b}\" stroke=\"black\"/>\n\
         <text x=\"{cx}\" y=\"{xl}\" text-anchor=\"middle\">planning time, ms (dot p50, bar to p99)</text>\n\
         <text x=\"16\" y=\"{cy}\" transform=\"rotate(-90 16 {cy})\" text-anchor=\"middle\">overall success, %</text>\n",
        b = h - m,
        r = w - m,
        cx = w / 2.0,
        xl = h - 20.0,
        cy = h / 2.0
    );
    for k in 0..=4 {
        let pct = 25.0 * k as f64;
        s += &format!(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{pct:.0}</text>\n",
            m - 6.0,
            plot.y(pct) + 4.0
        );
        let ms = plot.t_max * k as f64 / 4.0;
        s += &format!(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{ms:.0}</text>\n",
            plot.x(ms),
            h - m + 16.0
        );
    }
    for (i, (name, p50, p99, pct)) in plot.points.iter().enumerate() {
        let c = hex(PLOT_COLOURS[i % PLOT_COLOURS.len()]);
        s += &format!(
            "<line x1=\"{}\" y1=\"{yy}\" x2=\"{}\" y2=\"{yy}\" stroke=\"{c}\" stroke-width=\"2\"/>\n\
             <circle cx=\"{}\" cy=\"{yy}\" r=\"5\" fill=\"{c}\"/>\n\
             <text x=\"{}\" y=\"{}\" fill=\"{c}\">{name} {pct:.1}%</text>\n",
            plot.x(*p50),
            plot.x(*p99),
            plot.x(*p50),
            plot.x(*p50) + 8.0,
            plot.y(*pct) - 8.0,
            yy = plot.y(*pct)
        );
    }
    s + "</svg>\n"
}

/// The same plot as [`plot_svg`], rasterised: text in an 8 x 8 bitmap font, the y axis's title
/// above the axis rather than along it.
fn plot_png(table: &Value) -> world::Image {
    let plot = Plot::of(table);
    let (w, h, m) = (PLOT_W, PLOT_H, PLOT_MARGIN);
    let black = [0, 0, 0];
    let mut img = world::Image::filled(w as usize, h as usize, [255, 255, 255]);
    img.line((m, h - m), (w - m, h - m), 1.0, black);
    img.line((m, m), (m, h - m), 1.0, black);
    let title = "planning time, ms (dot p50, bar to p99)";
    img.text((w / 2.0) as i64 - 4 * title.len() as i64, (h - 24.0) as i64, title, 1, black);
    img.text(8, (m - 28.0) as i64, "overall success, %", 1, black);
    for k in 0..=4 {
        let pct = 25.0 * k as f64;
        let label = format!("{pct:.0}");
        img.text((m - 8.0) as i64 - 8 * label.len() as i64, plot.y(pct) as i64 - 4, &label, 1, black);
        let ms = plot.t_max * k as f64 / 4.0;
        let label = format!("{ms:.0}");
        img.text(plot.x(ms) as i64 - 4 * label.len() as i64, (h - m + 8.0) as i64, &label, 1, black);
    }
    for (i, (name, p50, p99, pct)) in plot.points.iter().enumerate() {
        let c = PLOT_COLOURS[i % PLOT_COLOURS.len()];
        let y = plot.y(*pct);
        img.line((plot.x(*p50), y), (plot.x(*p99), y), 2.0, c);
        img.disc((plot.x(*p50), y), 5.0, c);
        img.text(plot.x(*p50) as i64 + 8, y as i64 - 16, &format!("{name} {pct:.1}%"), 1, c);
    }
    img
}

fn markdown(table: &Value, args: &EvalArgs) -> String {
    let f = |v: &Value| v.as_f64().map(|x| format!("{x:.1}")).unwrap_or_else(|| "-".into());
    let mut s = format!(
        "Held-out scene seeds from {}, {} settings x {} seeds, K = {}.\n\n",
        args.seed_base, table["settings"], args.seeds, args.sampler.steps
    );
    s += "| planner | reorient % | place % | overall % | single-seed % | planning ms mean | p50 | p99 | perception | grasps | sampling | motion planning |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    let mut again = String::from(
        "\nPicked up again from a settle no regrasp served (`episode::MAX_REORIENTATIONS`); without \
         that, one reorientation per episode as in the paper:\n\n\
         | planner | episodes picked up again % | replanning ms mean | overall %, one reorientation | single-seed %, one reorientation |\n\
         |---|---|---|---|---|\n",
    );
    for p in table["planners"].as_array().into_iter().flatten() {
        let t = &p["planning_ms"];
        let st = &p["stage_ms_mean"];
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            p["planner"].as_str().unwrap_or("?"),
            f(&p["reorient_pct"]),
            f(&p["place_pct"]),
            f(&p["overall_pct"]),
            f(&p["single_seed_pct"]),
            f(&t["mean"]),
            f(&t["p50"]),
            f(&t["p99"]),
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
    s + &again
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
