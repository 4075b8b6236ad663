//! What can go wrong in an evaluation: a file, a refused setting or merge, a planner or an
//! episode that could not run.

use std::path::PathBuf;

/// An evaluation's error; its message names the file, the field or the episode.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{what} {}: {source}", path.display())]
    Io { what: &'static str, path: PathBuf, source: std::io::Error },
    #[error("reading {}: {source}", path.display())]
    Json { path: PathBuf, source: serde_json::Error },
    /// Settings, shards or arguments that the run refuses, with the reason.
    #[error("{0}")]
    Refused(String),
    /// A library's error, with what was being done.
    #[error("{what}: {source}")]
    Failed { what: String, source: Box<dyn std::error::Error + Send + Sync> },
}

impl EvalError {
    pub(crate) fn io(
        what: &'static str,
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(std::io::Error) -> EvalError {
        let path = path.into();
        move |source| EvalError::Io { what, path, source }
    }

    pub(crate) fn failed<E: Into<Box<dyn std::error::Error + Send + Sync>>>(
        what: impl Into<String>,
    ) -> impl FnOnce(E) -> EvalError {
        let what = what.into();
        move |e| EvalError::Failed { what, source: e.into() }
    }
}

pub type Result<T, E = EvalError> = std::result::Result<T, E>;
