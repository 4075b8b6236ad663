//! sampler: `scene_task` + `grasp_set` -> `pose_batch`: ReorientDiff's guided diffusion
//! sampler (or the ablation, or the M1 x M2 ranking of ReorientBot's grid),
//! `pipeline::stages::Sampler`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use graph::{GraphError, Process, serve};
use msgs::{GraspSet, PoseBatch, SceneTask, Topic};
use pipeline::stages::Sampler;
use planner::{Kind, Ranker};

#[derive(Parser)]
#[command(about = "The sampler process (started by `reorient launch`)")]
struct Args {
    /// reorientdiff, reorientdiff-noguide or m1m2-grid.
    #[arg(long, default_value = "reorientdiff")]
    planner: String,
    /// Model directory with manifest.toml [default: $REORIENT_MODELS_DIR, else the repository's models/]
    #[arg(long)]
    models: Option<PathBuf>,
    /// ONNX Runtime intra-op threads per model.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// DDIM steps [default: the model card's].
    #[arg(long)]
    steps: Option<usize>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    graph::main_with("sampler", || run(&args))
}

fn run(args: &Args) -> Result<(), GraphError> {
    let kind = Kind::by_name(&args.planner).filter(|k| k.runs_in_graph()).ok_or_else(|| {
        GraphError::Other(format!(
            "--planner {:?}: the sampler runs reorientdiff, reorientdiff-noguide or m1m2-grid",
            args.planner
        ))
    })?;
    let process = Process::from_env()?;
    let dir = args.models.clone().unwrap_or_else(models::env_models_dir);
    let manifest = models::Manifest::load(&dir).map_err(|e| GraphError::Other(e.to_string()))?;
    let mut ranker =
        Ranker::open(kind, &manifest, args.threads).map_err(|e| GraphError::Other(e.to_string()))?;
    if let Some(steps) = args.steps {
        ranker.sampler.steps = steps;
    }
    let mut stage = Sampler { ranker, catalogue: world::Catalogue::builtin() };
    let served =
        serve(&process, Topic::PoseBatch, |task: &SceneTask, grasps: &GraspSet, out: &mut PoseBatch| {
            match stage.run(task, grasps, task.header.seed, out) {
                Ok(None) => None,
                Ok(Some(_)) if task.target_class < 0 => None,
                Ok(Some(why)) => Some(format!("empty batch: {why}")),
                Err(e) => Some(format!("sampling failed: {e}")),
            }
        })?;
    eprintln!("sampler: {} episodes served", served.episodes);
    Ok(())
}
