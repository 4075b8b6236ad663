//! What can stop a profile; every variant about a recording names its file.

use std::path::PathBuf;

use msgs::{MsgError, Topic};
use record::Kind;

/// An error of [`crate::profile`] or [`crate::budget_ms`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProfileError {
    /// The recording is a reorient recording, but not of a run (e.g. a scene set).
    #[error(
        "{}: a {kind} recording, not a run; profile a run recorded by `reorient launch`",
        path.display()
    )]
    NotARun {
        /// The recording.
        path: PathBuf,
        /// What it is instead.
        kind: Kind,
    },
    /// A run without a single lossless message.
    #[error("{}: the run holds no messages", path.display())]
    Empty {
        /// The recording.
        path: PathBuf,
    },
    /// A message whose body had to be read (outcome, scene task, grasps, poses) does not decode.
    #[error("{}: {} message {index}: {source}", path.display(), topic.service_name())]
    Decode {
        /// The recording.
        path: PathBuf,
        /// The message's topic.
        topic: Topic,
        /// Its index among the messages of its topic.
        index: usize,
        /// Why it does not decode.
        source: MsgError,
    },
    /// The run's `budget_ms` metadata is not a positive number.
    #[error("{}: reorient metadata budget_ms = {value:?} is not a positive number of milliseconds", path.display())]
    BudgetMetadata {
        /// The recording.
        path: PathBuf,
        /// The metadata value.
        value: String,
    },
    /// The budget asked for is not a positive, finite number.
    #[error("planning budget {budget_ms} ms: expected a positive number of milliseconds")]
    Budget {
        /// The budget given.
        budget_ms: f64,
    },
}
