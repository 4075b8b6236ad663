//! The paper's protocol over a run's rows: per planner its success rates with bootstrap
//! intervals, planning times and failures; per pair of planners the paired difference with
//! McNemar's exact test. [`Table`] is `table.json`; its fields are in alphabetical order, the
//! order of the files written before these types.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use crate::row::EpisodeRow;
use crate::settings::Setting;

/// The failure of an episode that found its plan only after the budget: a robot that stops
/// planning at the budget has none by then.
pub const OVER_BUDGET: &str = "over_budget";

fn default_budget_ms() -> f64 {
    profile::DEFAULT_BUDGET_MS
}

/// `row` as a robot with `budget_ms` to plan would have ended: failed, [`OVER_BUDGET`], when its
/// plan came later. Planning the same episode under a budget stops at the budget with no plan,
/// so judging the finished episode gives the same successes and keeps the episodes themselves
/// independent of the machine's speed.
pub fn within_budget(row: &EpisodeRow, budget_ms: f64) -> EpisodeRow {
    let mut r = row.clone();
    if r.planning_ms.is_some_and(|ms| ms > budget_ms) {
        r.reorient_success = false;
        r.place_success = false;
        r.success = false;
        r.failure = Some(OVER_BUDGET.to_string());
    }
    r
}

/// A 95% interval, low and high.
pub type Interval = [f64; 2];

/// `table.json`: a run's (or shard's) tables.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// The planning budget the episodes were judged by, ms: one that planned for longer
    /// failed, as [`OVER_BUDGET`] (tables written before it was an option: the default).
    #[serde(default = "default_budget_ms")]
    pub budget_ms: f64,
    /// Each pair of planners on the same tasks, in `--planners` order.
    pub paired: Vec<PairTest>,
    pub planners: Vec<PlannerTable>,
    /// What the robot knew: `belief` or `oracle`.
    pub regime: String,
    /// Scene-task settings of the run.
    pub settings: usize,
    /// The world the episodes ran in: `realistic` or `ideal`.
    pub world: String,
}

/// One planner's figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannerTable {
    pub episodes: usize,
    /// Episodes per failure reason, most frequent first (ties by name).
    pub failures: Vec<FailureCount>,
    pub needs_reorientation_pct: f64,
    /// Of `overall_pct`: bootstrap over tasks.
    pub overall_ci95: Option<Interval>,
    pub overall_one_reorientation_pct: f64,
    /// All tasks, a task solved if any seed solved it (up to three reorientations).
    pub overall_pct: f64,
    pub paper_protocol: PaperProtocol,
    pub picked_up_again_pct: f64,
    pub place_pct: f64,
    pub planner: String,
    /// Of the planned episodes.
    pub planning_ms: PlanningMs,
    /// Of all episodes, a failed one's until the planner gave up.
    pub planning_ms_all_episodes: PlanningAll,
    pub reorient_pct: f64,
    pub replanning_ms_mean: Option<f64>,
    pub single_seed_one_reorientation_pct: f64,
    pub single_seed_pct: f64,
    pub stage_ms_mean: StageMeans,
    pub tasks: usize,
}

/// The paper's protocol (Table I): the tasks every seed of which needed a reorientation (for
/// every planner of the run: one set of tasks for all), one reorientation, a task solved if any
/// seed solved it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperProtocol {
    pub ci95: ProtocolIntervals,
    pub overall_pct: f64,
    pub place_pct: f64,
    pub reorient_pct: f64,
    pub tasks: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProtocolIntervals {
    pub overall: Option<Interval>,
    pub place: Option<Interval>,
    pub reorient: Option<Interval>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanningMs {
    pub mean: Option<f64>,
    pub n: usize,
    pub p50: Option<f64>,
    pub p99: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanningAll {
    pub budget_ms: f64,
    pub n: usize,
    pub p50: Option<f64>,
    pub p99: Option<f64>,
    /// Decided within the budget, as a share of all episodes: the first plan came in time, or,
    /// where there was none, the planner gave up in time (a robot that stops at the budget
    /// then fails the same way).
    pub within_budget_pct: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailureCount {
    pub episodes: usize,
    pub failure: String,
}

/// Mean time per stage, ms (none where the planner has no such stage).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageMeans {
    /// The drops simulated to foresee where a released object rests (none: rows written
    /// before they were kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foresight: Option<f64>,
    pub grasps: Option<f64>,
    pub motion_planning: Option<f64>,
    pub perception: Option<f64>,
    pub sampling: Option<f64>,
}

/// Two planners on the tasks both ran.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairTest {
    pub a: String,
    /// All tasks, a task solved if any seed solved it (none: no task in common).
    pub all_tasks: Option<PairedDiff>,
    pub b: String,
    /// The tasks both count as needing a reorientation, one reorientation.
    pub paper_protocol: Option<PairedDiff>,
}

/// `b`'s success less `a`'s on the same tasks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedDiff {
    pub a_only: usize,
    pub b_only: usize,
    /// Paired bootstrap interval of `diff_pct`.
    pub ci95: Interval,
    /// Percentage points.
    pub diff_pct: f64,
    /// McNemar's exact two-sided p on the discordant tasks.
    pub p: f64,
    pub tasks: usize,
}

/// One task of one planner, over its seeds: solved by any seed (reorient, place, overall),
/// the same with one reorientation, and whether every seed needed a reorientation.
#[derive(Clone, Copy, Debug, Default)]
struct TaskResult {
    any: [bool; 3],
    once: [bool; 3],
    needs: bool,
}

/// A task: (scene seed, task index).
type TaskKey = (u64, usize);

/// Per task of `rows` (one planner's).
fn task_results(rows: &[&EpisodeRow]) -> BTreeMap<TaskKey, TaskResult> {
    let mut by_task: BTreeMap<TaskKey, TaskResult> = BTreeMap::new();
    for r in rows {
        let key = (r.seed, r.task_index);
        let fresh = !by_task.contains_key(&key);
        let t = by_task.entry(key).or_default();
        // The paper's single reorientation: the episode runs identically up to a pick-up from
        // a settle, and one that needed it did not succeed with one.
        let single = r.single_reorientation();
        for (j, ok) in [r.reorient_success, r.place_success, r.success].into_iter().enumerate() {
            t.any[j] |= ok;
            t.once[j] |= ok && single;
        }
        t.needs = if fresh { r.needs_reorientation } else { t.needs && r.needs_reorientation };
    }
    by_task
}

/// A rate over tasks in percent with its 95% bootstrap interval.
fn rate_with_ci(solved: &[bool]) -> (f64, Option<Interval>) {
    let pct = 100.0 * solved.iter().filter(|&&x| x).count() as f64 / solved.len().max(1) as f64;
    let ci = profile::bootstrap_rate(solved, profile::BOOTSTRAP_RESAMPLES, profile::BOOTSTRAP_SEED);
    (pct, ci.map(|(low, high)| [low, high]))
}

/// The paper's protocol's tasks, one set for every planner of the run: those every planner ran
/// and every seed of every planner found no direct pick-and-place for. Each planner's own direct
/// attempts deciding its own set would compare planners on different tasks.
fn protocol_tasks(results: &[BTreeMap<TaskKey, TaskResult>]) -> BTreeSet<TaskKey> {
    let Some((first, rest)) = results.split_first() else { return BTreeSet::new() };
    first
        .iter()
        .filter(|(k, t)| t.needs && rest.iter().all(|r| r.get(k).is_some_and(|t| t.needs)))
        .map(|(k, _)| *k)
        .collect()
}

fn paper_protocol(tasks: &BTreeMap<TaskKey, TaskResult>, protocol: &BTreeSet<TaskKey>) -> PaperProtocol {
    let needing: Vec<&TaskResult> =
        tasks.iter().filter(|(k, _)| protocol.contains(k)).map(|(_, t)| t).collect();
    let column = |j: usize| rate_with_ci(&needing.iter().map(|t| t.once[j]).collect::<Vec<_>>());
    let (reorient, place, overall) = (column(0), column(1), column(2));
    PaperProtocol {
        ci95: ProtocolIntervals { overall: overall.1, place: place.1, reorient: reorient.1 },
        overall_pct: overall.0,
        place_pct: place.0,
        reorient_pct: reorient.0,
        tasks: needing.len(),
    }
}

fn planning_of_all(rows: &[&EpisodeRow], budget: f64) -> PlanningAll {
    let mut all: Vec<f64> = rows.iter().map(|r| r.planning_ms.unwrap_or(r.total_ms)).collect();
    all.sort_by(f64::total_cmp);
    let within = all.iter().filter(|&&ms| ms <= budget).count();
    PlanningAll {
        budget_ms: budget,
        n: all.len(),
        p50: profile::percentile(&all, 50.0),
        p99: profile::percentile(&all, 99.0),
        within_budget_pct: 100.0 * within as f64 / rows.len().max(1) as f64,
    }
}

fn paired_tests(
    planners: &[String],
    results: &[BTreeMap<TaskKey, TaskResult>],
    protocol: &BTreeSet<TaskKey>,
) -> Vec<PairTest> {
    let mut out = Vec::new();
    for i in 0..planners.len() {
        for j in i + 1..planners.len() {
            let (a, b) = (&results[i], &results[j]);
            let test = |keep: &dyn Fn(&TaskKey) -> bool, solved: &dyn Fn(&TaskResult) -> bool| {
                let (xs, ys): (Vec<bool>, Vec<bool>) = a
                    .iter()
                    .filter(|(k, _)| keep(k))
                    .filter_map(|(k, ta)| b.get(k).map(|tb| (ta, tb)))
                    .map(|(ta, tb)| (solved(ta), solved(tb)))
                    .unzip();
                profile::paired(&xs, &ys, profile::BOOTSTRAP_RESAMPLES, profile::BOOTSTRAP_SEED).map(|d| {
                    PairedDiff {
                        a_only: d.a_only,
                        b_only: d.b_only,
                        ci95: [d.ci95.0, d.ci95.1],
                        diff_pct: d.diff_pct,
                        p: d.p,
                        tasks: d.tasks,
                    }
                })
            };
            out.push(PairTest {
                a: planners[i].clone(),
                all_tasks: test(&|_| true, &|t| t.any[2]),
                b: planners[j].clone(),
                paper_protocol: test(&|k| protocol.contains(k), &|t| t.once[2]),
            });
        }
    }
    out
}

fn failures_by_cause(rows: &[&EpisodeRow]) -> Vec<FailureCount> {
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for f in rows.iter().filter_map(|r| r.failure.as_deref()) {
        *counts.entry(f).or_default() += 1;
    }
    let mut v: Vec<(&str, usize)> = counts.into_iter().collect();
    v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    v.into_iter().map(|(f, n)| FailureCount { episodes: n, failure: f.to_string() }).collect()
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = values.collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Per planner: the paper's protocol, task-level (any seed) and single-seed success with
/// intervals, planning-time statistics of planned and of all episodes; then each pair of
/// planners compared on the same tasks. Every episode is judged by the planning budget
/// ([`within_budget`]).
pub fn summarise(
    (regime, world, budget_ms): (&str, &str, f64),
    planners: &[String],
    settings: &[Setting],
    rows: &[EpisodeRow],
) -> Table {
    let rows: Vec<EpisodeRow> = rows.iter().map(|r| within_budget(r, budget_ms)).collect();
    let mine_of = |p: &String| -> Vec<&EpisodeRow> { rows.iter().filter(|r| &r.planner == p).collect() };
    let results: Vec<BTreeMap<TaskKey, TaskResult>> =
        planners.iter().map(|p| task_results(&mine_of(p))).collect();
    let protocol = protocol_tasks(&results);
    let mut out = Vec::new();
    for (p, by_task) in planners.iter().zip(&results) {
        let mine = mine_of(p);
        let column = |j: usize, once: bool| {
            rate_with_ci(
                &by_task.values().map(|t| if once { t.once[j] } else { t.any[j] }).collect::<Vec<_>>(),
            )
        };
        let overall = column(2, false);
        let share = |ok: &dyn Fn(&EpisodeRow) -> bool| {
            100.0 * mine.iter().filter(|r| ok(r)).count() as f64 / mine.len().max(1) as f64
        };
        let mut plan: Vec<f64> = mine.iter().filter_map(|r| r.planning_ms).collect();
        plan.sort_by(f64::total_cmp);
        out.push(PlannerTable {
            episodes: mine.len(),
            failures: failures_by_cause(&mine),
            needs_reorientation_pct: share(&|r| r.needs_reorientation),
            overall_ci95: overall.1,
            overall_one_reorientation_pct: column(2, true).0,
            overall_pct: overall.0,
            paper_protocol: paper_protocol(by_task, &protocol),
            picked_up_again_pct: share(&|r| !r.single_reorientation()),
            place_pct: column(1, false).0,
            planner: p.clone(),
            planning_ms: PlanningMs {
                mean: mean(plan.iter().copied()),
                n: plan.len(),
                p50: profile::percentile(&plan, 50.0),
                p99: profile::percentile(&plan, 99.0),
            },
            planning_ms_all_episodes: planning_of_all(&mine, budget_ms),
            reorient_pct: column(0, false).0,
            replanning_ms_mean: mean(mine.iter().filter_map(|r| r.replanning_ms)),
            single_seed_one_reorientation_pct: share(&|r| r.success && r.single_reorientation()),
            single_seed_pct: share(&|r| r.success),
            stage_ms_mean: StageMeans {
                foresight: mean(mine.iter().filter_map(|r| r.foresight_ms)),
                grasps: mean(mine.iter().filter_map(|r| r.grasps_ms)),
                motion_planning: mean(mine.iter().map(|r| r.motion_planning_ms)),
                perception: mean(mine.iter().filter_map(|r| r.perception_ms)),
                sampling: mean(mine.iter().filter_map(|r| r.sampling_ms)),
            },
            tasks: by_task.len(),
        });
    }
    Table {
        budget_ms,
        paired: paired_tests(planners, &results, &protocol),
        planners: out,
        regime: regime.to_string(),
        settings: settings.len(),
        world: world.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(planner: &str, seed: u64, task: usize, success: bool, again: Option<f64>) -> EpisodeRow {
        EpisodeRow {
            planner: planner.into(),
            seed,
            task_index: task,
            success,
            reorient_success: success,
            place_success: success,
            replanning_ms: again,
            needs_reorientation: true,
            planning_ms: Some(100.0),
            ..Default::default()
        }
    }

    #[test]
    fn a_plan_found_after_the_budget_is_no_success() {
        let timed = |seed, ms: f64| EpisodeRow { planning_ms: Some(ms), ..row("p", seed, 0, true, None) };
        // Planned in 900, 1000 (at the budget: within) and 2400 ms.
        let rows = [timed(1, 900.0), timed(2, 1000.0), timed(3, 2400.0)];
        let late = within_budget(&rows[2], 1000.0);
        assert!(!late.success && !late.reorient_success && !late.place_success);
        assert_eq!(late.failure.as_deref(), Some(OVER_BUDGET));
        assert_eq!(within_budget(&rows[1], 1000.0), rows[1]);
        let settings: Vec<Setting> = (1..=3).map(|seed| Setting { seed, task: 0 }).collect();
        let at = |budget| summarise(("oracle", "ideal", budget), &["p".to_string()], &settings, &rows);
        let (one, paper) = (at(1000.0), at(2500.0));
        assert!((one.planners[0].overall_pct - 200.0 / 3.0).abs() < 1e-9);
        assert_eq!(one.planners[0].failures, vec![FailureCount { episodes: 1, failure: OVER_BUDGET.into() }]);
        assert_eq!((one.budget_ms, one.planners[0].planning_ms_all_episodes.budget_ms), (1000.0, 1000.0));
        assert_eq!(paper.planners[0].overall_pct, 100.0);
        assert!(paper.planners[0].failures.is_empty());
    }

    #[test]
    fn the_foresights_mean_is_over_the_rows_that_kept_it() {
        let settings: Vec<Setting> = (1..=3).map(|seed| Setting { seed, task: 0 }).collect();
        let kept = |seed, ms| EpisodeRow {
            foresight_ms: Some(ms),
            foresight_drops: Some(4),
            ..row("p", seed, 0, true, None)
        };
        // The third row was written before the foresight was kept: it counts in no mean.
        let rows = [kept(1, 10.0), kept(2, 30.0), row("p", 3, 0, true, None)];
        let table = summarise(("belief", "realistic", 1000.0), &["p".to_string()], &settings, &rows);
        assert_eq!(table.planners[0].stage_ms_mean.foresight, Some(20.0));
        let old = summarise(("belief", "realistic", 1000.0), &["p".to_string()], &settings, &rows[2..]);
        assert_eq!(old.planners[0].stage_ms_mean.foresight, None);
        // And a table without it writes no field for it, as such a table was written.
        assert!(!serde_json::to_string(&old).expect("serialises").contains("foresight"));
    }

    #[test]
    fn a_success_after_a_pick_up_from_a_settle_counts_only_with_it() {
        // Task (1, 0): one seed succeeds after a second reorientation, the other fails. Task
        // (2, 0): a success with one reorientation, and one with two.
        let rows = [
            row("p", 1, 0, true, Some(20.0)),
            row("p", 1, 0, false, None),
            row("p", 2, 0, true, None),
            row("p", 2, 0, true, Some(40.0)),
        ];
        let settings = [Setting { seed: 1, task: 0 }, Setting { seed: 2, task: 0 }];
        let t = summarise(("belief", "ideal", 1000.0), &["p".to_string()], &settings, &rows);
        let p = &t.planners[0];
        assert_eq!(p.overall_pct, 100.0);
        assert_eq!(p.single_seed_pct, 75.0);
        assert_eq!(p.overall_one_reorientation_pct, 50.0);
        assert_eq!(p.single_seed_one_reorientation_pct, 25.0);
        assert_eq!(p.picked_up_again_pct, 50.0);
        assert_eq!(p.replanning_ms_mean, Some(30.0));
    }

    #[test]
    fn the_paper_protocol_counts_tasks_that_need_a_reorientation_with_one_and_pairs_planners() {
        let row = |planner: &str, task, success, again, needs, plan: Option<f64>| EpisodeRow {
            needs_reorientation: needs,
            planning_ms: plan,
            total_ms: 1500.0,
            ..row(planner, 7, task, success, again)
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
                // Task 4: only b found a direct pick-and-place, so it is no one's protocol task.
                // a gave up on it within the budget.
                EpisodeRow { total_ms: 300.0, ..row("a", 4, false, None, true, None) },
                row("b", 4, true, None, !direct, Some(200.0)),
            ]);
        }
        let settings: Vec<Setting> = (0..5).map(|task| Setting { seed: 7, task }).collect();
        let t = summarise(("belief", "ideal", 1000.0), &["a".to_string(), "b".to_string()], &settings, &rows);
        let (a, b) = (&t.planners[0], &t.planners[1]);
        assert_eq!((a.paper_protocol.tasks, b.paper_protocol.tasks), (3, 3), "one set for both");
        // Task 1 only with a pick-up from a settle: not with one reorientation.
        assert!((a.paper_protocol.overall_pct - 100.0 / 3.0).abs() < 1e-9);
        assert_eq!(b.paper_protocol.overall_pct, 100.0);
        assert_eq!(a.overall_pct, 60.0, "all tasks, up to three reorientations");
        // Episodes without a plan count in the planning time of all episodes with the time the
        // planner took to give up: within the budget for task 4, over it for task 2.
        let all = &a.planning_ms_all_episodes;
        assert_eq!((all.n, all.within_budget_pct, all.p99), (10, 80.0, Some(1500.0)));
        let pair = &t.paired[0];
        assert_eq!((pair.a.as_str(), pair.b.as_str()), ("a", "b"));
        let pp = pair.paper_protocol.as_ref().expect("tasks in common");
        assert_eq!((pp.tasks, pp.a_only, pp.b_only, pp.p), (3, 0, 2, 0.5));
        assert_eq!(pair.all_tasks.as_ref().map(|d| d.b_only), Some(2));
    }
}
