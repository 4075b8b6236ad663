//! Latency profile of a recorded run (`reorient profile`).
//!
//! Every message of the graph carries a header with its stage's start and end and the camera's
//! capture time, all on the shared monotonic clock. From those alone, [`profile`] rebuilds each
//! episode ([`EpisodeProfile`]): the span of every [`Stage`], the [`Wait`] before it (its last
//! input's publishing to its start), the [`CriticalPath`] from capture to outcome with each
//! step's share, and the outcome. Over the run it gives each stage's [`Distribution`], the
//! episodes over the planning budget with the step to blame ([`Violation`], see [`budget_ms`]
//! for the budget), and message counts, sizes and rates per topic ([`TopicStats`]).
//! Episodes that lack a stage, found no target or never got an outcome are kept and say so.
//!
//! [`bootstrap_rate`] and [`paired`] give a success rate's interval over tasks and two planners'
//! paired difference with McNemar's exact test (`reorient eval`).
//! [`mann_whitney`], [`hodges_lehmann`] and [`wilson`] judge whether two runs differ beyond
//! noise (`reorient compare`).
//!
//! [`mod@bench`] is `reorient bench`'s summary of graph runs (`bench.json`), its table and chart.
//!
//! [`chrome_trace`] turns a profile into Chrome trace-event JSON (one track per process;
//! Perfetto opens it), [`Timeline`] and [`Histograms`] into charts (`plot`: SVG and PNG).
//!
//! # Example
//!
//! ```
//! use msgs::{Header, Outcome, SceneTruth, TaskPrompt, Topic};
//! use profile::{Stage, budget_ms, chrome_trace, profile};
//! use record::{Message, Recorder, RecorderOptions};
//!
//! // One episode: the camera publishes its prompt and scene truth 10..11 ms, the executor runs
//! // 14..30 ms and has its plan 12 ms after the capture.
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("run.mcap");
//! let mut rec = Recorder::create(&path, RecorderOptions { foxglove: false, ..RecorderOptions::default() }).unwrap();
//! let ms = 1_000_000;
//! let mut truth = msgs::zeroed::<SceneTruth>();
//! truth.header = Header { stage_start_ns: 10 * ms, stage_end_ns: 11 * ms, ..Header::new(Topic::SceneTruth, 1, 0, 7, 10 * ms) };
//! rec.record(Message::encode(&*truth, 11 * ms)).unwrap();
//! let mut prompt = msgs::zeroed::<TaskPrompt>();
//! prompt.header = Header { topic: Topic::TaskPrompt as u32, ..truth.header };
//! rec.record(Message::encode(&*prompt, 11 * ms)).unwrap();
//! let mut outcome = msgs::zeroed::<Outcome>();
//! outcome.header = Header { stage_start_ns: 14 * ms, stage_end_ns: 30 * ms, ..Header::new(Topic::Outcome, 1, 0, 7, 10 * ms) };
//! outcome.planning_ms = 12.0;
//! rec.record(Message::encode(&*outcome, 30 * ms)).unwrap();
//! rec.finish().unwrap();
//!
//! let run = record::read(&path).unwrap();
//! let p = profile(&run, budget_ms(&run, None).unwrap()).unwrap();
//! let e = &p.episodes[0];
//! assert_eq!(e.end_to_end_ns(), Some(20 * ms));
//! assert_eq!(e.wait(Stage::Executor).unwrap().ns, 3 * ms);
//! assert_eq!(
//!     e.critical_path.describe(),
//!     "camera 1 ms (5%) > wait camera->executor 3 ms (15%) > executor 16 ms (80%)"
//! );
//! assert!(p.violations.is_empty());
//! let trace = chrome_trace(&p);
//! let events = trace["traceEvents"].as_array().unwrap();
//! let executor = events.iter().find(|e| e["name"] == "executor").unwrap();
//! assert_eq!((executor["ph"].as_str(), executor["dur"].as_f64()), (Some("X"), Some(16_000.0)));
//! ```

#![warn(missing_docs)]

pub mod bench;
mod budget;
mod charts;
mod episode;
mod error;
mod histogram;
mod paired;
mod path;
mod profile;
mod significance;
mod stage;
mod stats;
mod timeline;
mod topics;
mod trace;

#[cfg(test)]
mod testing;

pub use budget::{Blame, DEFAULT_BUDGET_MS, Violation, budget_ms};
pub use episode::{EpisodeProfile, Measure, Verdict};
pub use error::ProfileError;
pub use histogram::Histograms;
pub use paired::{BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, Paired, bootstrap_rate, mcnemar_exact, paired};
pub use path::{CriticalPath, Segment, Step, Wait};
pub use profile::{Profile, StageStats, StepShare, profile};
pub use significance::{
    MAX_PAIRS, MannWhitney, Z_95, hodges_lehmann, mann_whitney, smallest_p, two_sided_p, wilson,
};
pub use stage::{Span, Stage, ms};
pub use stats::{Distribution, percentile};
pub use timeline::{TIMELINE_ROWS, Timeline};
pub use topics::TopicStats;
pub use trace::chrome_trace;
