//! Finding and loading ONNX Runtime's shared library (once per process).

use std::path::PathBuf;
use std::sync::OnceLock;

use crate::ModelError;

/// The ONNX Runtime release the models are exported for and `ort`'s `api-31` feature expects.
pub const ORT_VERSION: &str = "1.31.1";

/// Where the library is looked for: `ORT_DYLIB_PATH`, else the cache `scripts/setup-ort` fills
/// (`$REORIENT_CACHE_DIR`, else `$XDG_CACHE_HOME/reorient`, else `~/.cache/reorient`).
pub fn library_path() -> PathBuf {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let cache = std::env::var_os("REORIENT_CACHE_DIR").map(PathBuf::from).unwrap_or_else(|| {
        std::env::var_os("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
            .unwrap_or_else(|| PathBuf::from(".cache"))
            .join("reorient")
    });
    cache.join(format!("onnxruntime-{ORT_VERSION}")).join(format!("libonnxruntime.so.{ORT_VERSION}"))
}

static ENVIRONMENT: OnceLock<Result<ort::environment::Environment, String>> = OnceLock::new();

/// The process-wide ONNX Runtime environment, loading the library on first use.
pub fn environment() -> Result<&'static ort::environment::Environment, ModelError> {
    let path = library_path();
    let env = ENVIRONMENT.get_or_init(|| {
        if !path.is_file() {
            return Err(String::from("missing"));
        }
        ort::init_from(&path)
            .map_err(|e| e.to_string())?
            .with_name("reorient")
            .build()
            .map_err(|e| e.to_string())
    });
    match env {
        Ok(env) => Ok(env),
        Err(m) if m == "missing" => Err(ModelError::RuntimeMissing { path, version: ORT_VERSION }),
        Err(message) => Err(ModelError::RuntimeLoad { path, message: message.clone() }),
    }
}
