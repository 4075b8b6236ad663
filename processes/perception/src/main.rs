//! perception: `rgbd_frame` + `task_prompt` -> `scene_task` (target, mask, placement, the
//! target's pose estimate, heightmap, Phi), through `pipeline::stages::Perception`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use graph::{GraphError, Process, serve};
use msgs::{RgbdFrame, SceneTask, TaskPrompt, Topic};
use pipeline::convert::text_lossy;
use pipeline::stages::Perception;

#[derive(Parser)]
#[command(about = "The perception process (started by `reorient launch`)")]
struct Args {
    /// Model directory with manifest.toml [default: $REORIENT_MODELS_DIR, else the repository's models/]
    #[arg(long)]
    models: Option<PathBuf>,
    /// ONNX Runtime intra-op threads per model.
    #[arg(long, default_value_t = 1)]
    threads: usize,
}

fn main() -> ExitCode {
    let args = Args::parse();
    graph::main_with("perception", || run(&args))
}

fn run(args: &Args) -> Result<(), GraphError> {
    let process = Process::from_env()?;
    let dir = args.models.clone().unwrap_or_else(models::env_models_dir);
    let manifest = models::Manifest::load(&dir).map_err(|e| GraphError::Other(e.to_string()))?;
    let sight =
        planner::Sight::open(&manifest, args.threads).map_err(|e| GraphError::Other(e.to_string()))?;
    let mut stage = Perception { sight, catalogue: world::Catalogue::builtin() };
    let served =
        serve(&process, Topic::SceneTask, |frame: &RgbdFrame, prompt: &TaskPrompt, out: &mut SceneTask| {
            match stage.run(frame, prompt, out) {
                Ok(()) => None,
                Err(e) => {
                    // The episode still gets an answer, so that it ends with this reason.
                    out.target_class = -1;
                    out.reason = text_lossy(&format!("perception failed: {e}"));
                    Some(format!("perception failed: {e}"))
                }
            }
        })?;
    eprintln!("perception: {} episodes served", served.episodes);
    Ok(())
}
