use std::path::PathBuf;

/// Why a model could not be loaded or run. Every variant names the file (or the command to run).
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(
        "ONNX Runtime {version} library not found at {path} (set ORT_DYLIB_PATH, or run `scripts/setup-ort`, \
         which fetches it from the PyPI wheel onnxruntime=={version})"
    )]
    RuntimeMissing { path: PathBuf, version: &'static str },
    #[error("ONNX Runtime library {path}: {message}")]
    RuntimeLoad { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Manifest { path: PathBuf, message: String },
    #[error("{path}: missing (listed in {manifest} as model {name:?})")]
    FileMissing { path: PathBuf, manifest: PathBuf, name: String },
    #[error(
        "{path}: sha256 {actual} does not match the manifest's {expected} (retrained? rerun `reorient-train manifest`)"
    )]
    HashMismatch { path: PathBuf, expected: String, actual: String },
    #[error("{path}: {message}")]
    Signature { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Run { path: PathBuf, message: String },
    #[error("tokenizer {path}: {message}")]
    Tokenizer { path: PathBuf, message: String },
    #[error("{0}")]
    Input(String),
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
}
