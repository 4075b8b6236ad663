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
pub mod phrasings;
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

/// How episodes of one planner run in this process. A learned planner runs the graph's own
/// stages (`simworld::local`: perception, grasp, sampler, then the robot against the world),
/// so an in-process episode is the graph's episode of the same scene, task and episode seed;
/// `random`, `random-ik` and `search` run in the episode library, seeing through the learned
/// perception in the belief regime.
pub enum Runner {
    Graph(Box<simworld::local::LocalGraph>),
    Library { planner: Box<dyn ::episode::Planner>, eyes: Option<Box<planner::Eyes>> },
}

impl Runner {
    /// The runner of planner `name`; the learned ones and the belief regime load their models.
    pub fn open(
        name: &str,
        args: &ModelArgs,
        sampler: &SamplerArgs,
        regime: ::episode::Regime,
        catalogue: &Catalogue,
    ) -> anyhow::Result<Self> {
        let Some(kind) = planner::Kind::by_name(name) else {
            let planner = ::episode::planner_by_name(name)
                .map_err(|_| anyhow::anyhow!("unknown planner {name:?}; planners: {PLANNER_NAMES}"))?;
            return Ok(Runner::Library { planner, eyes: eyes(regime, args)?.map(Box::new) });
        };
        let dir = models_dir(args);
        let load = || format!("loading the models of planner {name} from {}", dir.display());
        let manifest = models::Manifest::load(&dir).with_context(load)?;
        let mut graph = simworld::local::LocalGraph::open(kind, &manifest, args.model_threads, catalogue)
            .with_context(load)?;
        let cfg = &mut graph.sampler.ranker.sampler;
        cfg.steps = sampler.steps;
        if let Some(n) = sampler.samples {
            cfg.samples = n;
        }
        if let Some(k) = sampler.keep {
            anyhow::ensure!(
                k <= msgs::MAX_POSES,
                "--keep {k}: a pose batch holds at most {} poses",
                msgs::MAX_POSES
            );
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
        Ok(Runner::Graph(Box::new(graph)))
    }

    /// Task `task_index` of `scene` with `episode_seed`, the robot knowing what `regime` says.
    pub fn run(
        &mut self,
        catalogue: &Catalogue,
        scene: &::scene::Scene,
        task_index: usize,
        episode_seed: u64,
        regime: ::episode::Regime,
    ) -> anyhow::Result<::episode::Outcome> {
        let context = || format!("running task {task_index} of scene {}", scene.seed);
        match self {
            Runner::Graph(graph) => {
                graph.run(catalogue, scene, task_index, episode_seed, regime).with_context(context)
            }
            Runner::Library { planner, eyes } => {
                let observer = eyes.as_deref_mut().map(|e| e as &mut dyn ::episode::Observer);
                ::simworld::run_episode(
                    catalogue,
                    scene,
                    task_index,
                    planner.as_mut(),
                    episode_seed,
                    regime,
                    observer,
                )
                .with_context(context)
            }
        }
    }
}

/// Perception for a planner without its own in `regime`: in the belief regime the learned
/// perception of the models directory; the oracle regime reads the truth.
fn eyes(regime: ::episode::Regime, args: &ModelArgs) -> anyhow::Result<Option<planner::Eyes>> {
    if regime == ::episode::Regime::Oracle {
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
