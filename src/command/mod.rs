//! One module per subcommand.

pub mod bench;
pub mod compare;
pub mod datagen;
pub mod episode;
pub mod eval;
pub mod launch;
pub mod perceive;
pub mod play;
pub mod profile;
pub mod render;
pub mod replay;
pub mod scene;
pub mod scenes;

use anyhow::Context;
use world::Catalogue;

use crate::cli::{ModelArgs, SamplerArgs, WorldArgs};

/// Every planner name the tool accepts.
pub const PLANNER_NAMES: &str = "random, random-ik, search, reorientdiff, reorientdiff-noguide, reorientbot";

/// The models directory: `--models`, else `$REORIENT_MODELS_DIR`, else the repository's.
pub fn models_dir(args: &ModelArgs) -> std::path::PathBuf {
    args.models.clone().unwrap_or_else(models::env_models_dir)
}

/// The planner called `name`; the learned ones load their models.
pub fn planner(
    name: &str,
    args: &ModelArgs,
    sampler: &SamplerArgs,
) -> anyhow::Result<Box<dyn ::episode::Planner>> {
    if let Some(kind) = planner::Kind::by_name(name) {
        let dir = models_dir(args);
        let mut p = planner::LearnedPlanner::open(kind, &dir, args.model_threads)
            .with_context(|| format!("loading the models of planner {name} from {}", dir.display()))?;
        let cfg = &mut p.ranker.sampler;
        cfg.steps = sampler.steps;
        if let Some(n) = sampler.samples {
            cfg.samples = n;
        }
        if let Some(k) = sampler.keep {
            cfg.keep = k;
        }
        if let Some(w) = sampler.w_c {
            cfg.w_c = w;
        }
        if let Some(w) = sampler.w_feas {
            cfg.w1 = w;
            cfg.w2 = w;
        }
        if let Some(s) = sampler.sigma_g {
            cfg.sigma_g = s;
        }
        return Ok(Box::new(p));
    }
    ::episode::planner_by_name(name)
        .map_err(|_| anyhow::anyhow!("unknown planner {name:?}; planners: {PLANNER_NAMES}"))
}

/// Perception for planner `name` in `regime`: in the belief regime a planner without its own
/// (`random`, `search`) sees through the learned perception of the models directory; the
/// learned planners perceive themselves, and the oracle regime reads the truth.
pub fn eyes(
    name: &str,
    regime: ::episode::Regime,
    args: &ModelArgs,
) -> anyhow::Result<Option<planner::Eyes>> {
    if regime == ::episode::Regime::Oracle || planner::Kind::by_name(name).is_some() {
        return Ok(None);
    }
    let dir = models_dir(args);
    let manifest = models::Manifest::load(&dir).with_context(|| {
        format!("loading the perception models from {} (the belief regime needs them)", dir.display())
    })?;
    let eyes = planner::Eyes::open(&manifest, args.model_threads)
        .with_context(|| format!("loading the perception models from {}", dir.display()))?;
    Ok(Some(eyes))
}

/// One episode in `regime`, the planner seeing through `eyes` where it has no perception.
pub fn run_episode(
    catalogue: &Catalogue,
    scene: &world::Scene,
    task_index: usize,
    planner: &mut dyn ::episode::Planner,
    episode_seed: u64,
    regime: ::episode::Regime,
    eyes: Option<&mut planner::Eyes>,
) -> Result<::episode::Outcome, ::episode::EpisodeError> {
    let observer = eyes.map(|e| e as &mut dyn ::episode::Observer);
    ::episode::run_episode(catalogue, scene, task_index, planner, episode_seed, regime, observer)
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
