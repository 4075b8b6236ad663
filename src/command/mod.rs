//! One module per subcommand.

pub mod bench;
pub mod certs;
pub mod compare;
pub mod datagen;
pub mod episode;
pub mod eval;
pub mod language;
pub mod launch;
pub mod perceive;
pub mod play;
pub mod profile;
pub mod render;
pub mod replay;
pub mod scene;
pub mod scenes;
pub mod soak;

use anyhow::Context;
use world::Catalogue;

use crate::cli::{ModelArgs, SamplerArgs, WorldArgs};

/// The models directory: `--models`, else `$REORIENT_MODELS_DIR`, else the repository's.
pub fn models_dir(args: &ModelArgs) -> std::path::PathBuf {
    args.models.clone().unwrap_or_else(models::env_models_dir)
}

/// The in-process runner of planner `name` with the models and sampler the arguments ask for.
pub fn runner(
    name: &str,
    models: &ModelArgs,
    sampler: &SamplerArgs,
    regime: (::episode::Regime, world::Realism),
    catalogue: &Catalogue,
) -> anyhow::Result<evaluation::Runner> {
    let dir = models_dir(models);
    let settings = evaluation::ModelSettings { dir: &dir, threads: models.model_threads };
    Ok(evaluation::Runner::open(name, &settings, &sampler.settings(), regime, catalogue)?)
}

/// The object models the arguments ask for: built-in, or with real YCB meshes.
pub fn catalogue(args: &WorldArgs) -> anyhow::Result<Catalogue> {
    match &args.ycb_dir {
        None => Ok(Catalogue::builtin()),
        Some(dir) => {
            Catalogue::with_ycb_dir(dir).with_context(|| format!("loading YCB models from {}", dir.display()))
        }
    }
}

/// The scene of `args.seed`.
pub fn scene(args: &WorldArgs, catalogue: &Catalogue) -> anyhow::Result<::scene::Scene> {
    ::scene::Scene::generate(catalogue, args.seed).with_context(|| format!("generating scene {}", args.seed))
}

/// Writes `text` to standard output; a closed pipe (`reorient scene | head`) ends quietly.
pub fn print(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}
