//! How one planner's episodes run in this process.

use std::path::Path;

use world::Catalogue;

use crate::error::{EvalError, Result};
use crate::settings::SamplerSettings;

/// Every planner name the tool accepts.
pub const PLANNER_NAMES: &str =
    "random, random-ik, search, reorientdiff, reorientdiff-noguide, reorientbot, m1m2-grid";

/// How episodes of one planner run in this process. A learned planner runs the graph's own
/// stages (`simworld::local`: perception, grasp, sampler, then the robot against the world),
/// so an in-process episode is the graph's episode of the same scene, task and episode seed;
/// `random`, `random-ik` and `search` run in the episode library, seeing through the learned
/// perception in the belief regime; `reorientbot` runs there too, with its own perception (the
/// same networks) and networks, since it pairs each pose with a pick grasp.
pub enum Runner {
    Graph(Box<simworld::local::LocalGraph>),
    Library { planner: Box<dyn episode::Planner>, eyes: Option<Box<planner::Eyes>>, realism: world::Realism },
}

/// Where a run's models are and how they run.
#[derive(Clone, Debug)]
pub struct ModelSettings<'a> {
    pub dir: &'a Path,
    /// Intra-op threads per ONNX Runtime session.
    pub threads: usize,
}

impl Runner {
    /// The runner of planner `name`; the learned ones and the belief regime load their models.
    pub fn open(
        name: &str,
        models: &ModelSettings,
        sampler: &SamplerSettings,
        (regime, realism): (episode::Regime, world::Realism),
        catalogue: &Catalogue,
    ) -> Result<Self> {
        let Some(kind) = planner::Kind::by_name(name) else {
            let planner = episode::planner_by_name(name).map_err(|_| {
                EvalError::Refused(format!("unknown planner {name:?}; planners: {PLANNER_NAMES}"))
            })?;
            return Ok(Runner::Library { planner, eyes: eyes(regime, models)?.map(Box::new), realism });
        };
        let load = || format!("loading the models of planner {name} from {}", models.dir.display());
        if !kind.runs_in_graph() {
            let bot = planner::LearnedPlanner::open(kind, models.dir, models.threads)
                .map_err(EvalError::failed(load()))?;
            return Ok(Runner::Library { planner: Box::new(bot), eyes: None, realism });
        }
        let manifest = models::Manifest::load(models.dir).map_err(EvalError::failed(load()))?;
        let mut graph =
            simworld::local::LocalGraph::open(kind, &manifest, models.threads, catalogue, realism)
                .map_err(EvalError::failed(load()))?;
        let cfg = &mut graph.sampler.ranker.sampler;
        cfg.steps = sampler.steps;
        if let Some(n) = sampler.samples {
            cfg.samples = n;
        }
        if let Some(k) = sampler.keep {
            if k > msgs::MAX_POSES {
                return Err(EvalError::Refused(format!(
                    "--keep {k}: a pose batch holds at most {} poses",
                    msgs::MAX_POSES
                )));
            }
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

    /// Task `task_index` of `scene` with `episode_seed`, the robot knowing what `regime` says,
    /// in the world the runner was opened for.
    pub fn run(
        &mut self,
        catalogue: &Catalogue,
        scene: &scene::Scene,
        task_index: usize,
        episode_seed: u64,
        regime: episode::Regime,
    ) -> Result<episode::Outcome> {
        let context = || format!("running task {task_index} of scene {}", scene.seed);
        match self {
            Runner::Graph(graph) => graph
                .run(catalogue, scene, task_index, episode_seed, regime)
                .map_err(EvalError::failed(context())),
            Runner::Library { planner, eyes, realism } => {
                let observer = eyes.as_deref_mut().map(|e| e as &mut dyn episode::Observer);
                simworld::run_episode(
                    catalogue,
                    scene,
                    task_index,
                    planner.as_mut(),
                    episode_seed,
                    regime,
                    *realism,
                    observer,
                )
                .map_err(EvalError::failed(context()))
            }
        }
    }
}

/// Perception for a planner without its own in `regime`: in the belief regime the learned
/// perception of the models directory; the oracle regime reads the truth.
fn eyes(regime: episode::Regime, models: &ModelSettings) -> Result<Option<planner::Eyes>> {
    if regime == episode::Regime::Oracle {
        return Ok(None);
    }
    let what = || format!("loading the perception models from {}", models.dir.display());
    let manifest = models::Manifest::load(models.dir)
        .map_err(EvalError::failed(format!("{} (the belief regime needs them)", what())))?;
    let eyes = planner::Eyes::open(&manifest, models.threads).map_err(EvalError::failed(what()))?;
    Ok(Some(eyes))
}
