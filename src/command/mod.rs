//! One module per subcommand.

pub mod datagen;
pub mod episode;
pub mod render;
pub mod scene;

use anyhow::Context;
use world::Catalogue;

use crate::cli::WorldArgs;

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
pub fn scene(args: &WorldArgs, catalogue: &Catalogue) -> anyhow::Result<world::Scene> {
    world::Scene::generate(catalogue, args.seed).with_context(|| format!("generating scene {}", args.seed))
}

/// Writes `text` to standard output; a closed pipe (`reorient scene | head`) ends quietly.
pub fn print(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}
