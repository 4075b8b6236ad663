//! The learned models in ONNX Runtime, and the guided diffusion sampler that uses them.
//!
//! Every graph is opened through `models/manifest.toml` ([`Manifest`]): the file's SHA-256 is
//! checked, and its inputs and outputs must match both the manifest and what this code feeds
//! ([`Signature`]), so a retrained or swapped model fails at load time with the file and the
//! mismatch named, not later with a wrong answer. ONNX Runtime itself is loaded at run time
//! (`ort`'s `load-dynamic`) from `ORT_DYLIB_PATH` or the cache `scripts/setup-ort` fills
//! ([`runtime`]).
//!
//! - [`TextEncoder`]: tokenizer (`tokenizers`, the exported `tokenizer.json`) + all-MiniLM-L6-v2.
//! - [`SceneTask`]: RGB-D + sentence embedding -> Phi, target mask, class, level, face.
//! - [`Feasibility`]: M1 / M2 as heightmap encoder, score-and-gradient graph, score-only graph.
//! - [`reorientbot`]: ReorientBot's own pickable and reorientable networks.
//! - [`ScoreModel`]: the diffusion score network eps(x, t, Phi, cond).
//! - [`sampler`]: DDIM with classifier-free guidance and feasibility guidance, the paper's
//!   equations (the same as `training/reorient_train/diffusion.py`, checked against its
//!   reference sampler on fixed noise).

mod diffusion;
mod error;
mod feasibility;
mod graph;
mod manifest;
pub mod reorientbot;
pub mod runtime;
pub mod sampler;
mod scene_task;
mod text;

pub use diffusion::{PoseNorm, ScoreModel};
pub use error::ModelError;
pub use feasibility::{Feasibility, FeasibilityInput, GRAD_BATCH};
pub use graph::{Graph, Input, Signature};
pub use manifest::{Manifest, ModelEntry, TensorSpec, sha256_hex};
pub use scene_task::{IMAGE_HEIGHT, IMAGE_WIDTH, PHI_DIM, PHI_TOKENS, SceneTask, SceneTaskOutput};
pub use text::{EMBED_DIM, TextEncoder, Warming};

/// The repository's committed models directory (`models/` at the workspace root).
pub fn default_models_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

/// `$REORIENT_MODELS_DIR` where set, else [`default_models_dir`]: the default of every command,
/// process, test and bench that loads models, so another directory can be compared with the
/// committed one.
pub fn env_models_dir() -> std::path::PathBuf {
    std::env::var_os("REORIENT_MODELS_DIR").map(Into::into).unwrap_or_else(default_models_dir)
}

/// Everything the planners need, opened from one manifest with one thread count.
pub struct Models {
    pub manifest: Manifest,
    pub text: TextEncoder,
    pub scene_task: SceneTask,
    pub m1: Feasibility,
    pub m2: Feasibility,
    pub diffusion: ScoreModel,
}

impl Models {
    /// Opens every model listed for the planners; each ONNX Runtime session gets `threads`
    /// intra-op threads.
    pub fn open(dir: &std::path::Path, threads: usize) -> Result<Self, ModelError> {
        let manifest = Manifest::load(dir)?;
        Ok(Models {
            text: TextEncoder::open(&manifest, threads)?,
            scene_task: SceneTask::open(&manifest, threads)?,
            m1: Feasibility::open(&manifest, "m1", threads)?,
            m2: Feasibility::open(&manifest, "m2", threads)?,
            diffusion: ScoreModel::open(&manifest, threads)?,
            manifest,
        })
    }
}
