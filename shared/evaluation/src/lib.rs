//! The paper's evaluation protocol in-process (docs/reference.md, section 9), as a library:
//! what `reorient eval` does, with typed results.
//!
//! Held-out scene-task [`Setting`]s balanced over target objects and faces
//! ([`balanced_settings`]), each run with several episode seeds by a [`Runner`] per planner; a
//! task succeeds when any seed does. Every episode is deterministic from (scene seed, task
//! index, episode seed) and its [`EpisodeRow`] is appended to `episodes.jsonl` as it finishes,
//! so an interrupted run resumes where it stopped. What determines the results is recorded as
//! [`RunSettings`] in `settings.json`, and a rerun with other settings is refused. [`summarise`]
//! turns rows into a [`Table`] (`table.json`: the paper's protocol, bootstrap intervals,
//! McNemar's exact test per pair), [`markdown`] and [`SuccessChart`] into `table.md` and the
//! success-against-time chart.
//!
//! A [`Shard`] runs every N-th job of the list from the I-th; [`merge`] joins the N parts'
//! directories into the tables the whole run gives.
//!
//! ```
//! use evaluation::{EpisodeRow, Setting, summarise};
//! let row = |planner: &str, success| EpisodeRow {
//!     planner: planner.into(), seed: 7, success, needs_reorientation: true, ..Default::default()
//! };
//! let rows = [row("a", false), row("b", true)];
//! let table = summarise(("oracle", "ideal", 1000.0), &["a".into(), "b".into()], &[Setting { seed: 7, task: 0 }], &rows);
//! assert_eq!((table.planners[0].overall_pct, table.planners[1].overall_pct), (0.0, 100.0));
//! assert_eq!(table.paired[0].all_tasks.as_ref().map(|d| d.b_only), Some(1));
//! ```

mod error;
mod jobs;
mod report;
mod row;
mod run;
mod runner;
mod settings;
mod shard;
mod table;

pub use error::{EvalError, Result};
pub use jobs::{Job, all_jobs, in_job_order, job_key, key, shard_jobs};
pub use report::{SuccessChart, markdown};
pub use row::{EpisodeRow, LoggedRow, PoseRow, read_log};
pub use run::{EvalRun, Progress, Written, check_planners, merge, run, write_results};
pub use runner::{ModelSettings, PLANNER_NAMES, Runner};
pub use settings::{
    NOT_COMPARED, RunSettings, SamplerSettings, Setting, balanced_settings, claim_dir, differences,
    manifest_hash, read_settings,
};
pub use shard::{Shard, parse_shard};
pub use table::{
    FailureCount, Interval, OVER_BUDGET, PairTest, PairedDiff, PaperProtocol, PlannerTable, PlanningAll,
    PlanningMs, ProtocolIntervals, StageMeans, Table, summarise, within_budget,
};
