//! Why two sides could not be compared; the message names the file, the line or the field.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// Inputs that cannot be compared, or arguments out of range, with the reason.
    #[error("{0}")]
    Refused(String),
    #[error("reading {}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// A file that is not what its name or place says (a `bench.json` that is not one).
    #[error("{}: {what}: {source}", path.display())]
    Format { path: PathBuf, what: &'static str, source: serde_json::Error },
    #[error(transparent)]
    Record(#[from] record::Error),
    #[error(transparent)]
    Profile(#[from] profile::ProfileError),
}

pub type Result<T, E = CompareError> = std::result::Result<T, E>;
