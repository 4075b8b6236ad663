//! grasp: `rgbd_frame` + `scene_task` -> `grasp_set`: pick grasps on the depth under the
//! predicted mask, place grasps at the placement (`pipeline::stages::grasp_set`).

use std::process::ExitCode;

use clap::Parser;
use graph::{GraphError, Process, serve};
use msgs::{GraspSet, RgbdFrame, SceneTask, Topic};

#[derive(Parser)]
#[command(about = "The grasp process (started by `reorient launch`)")]
struct Args {}

fn main() -> ExitCode {
    let _ = Args::parse();
    graph::main_with("grasp", run)
}

fn run() -> Result<(), GraphError> {
    let process = Process::from_env()?;
    let catalogue = world::Catalogue::builtin();
    let served =
        serve(&process, Topic::GraspSet, |frame: &RgbdFrame, task: &SceneTask, out: &mut GraspSet| {
            match pipeline::stages::grasp_set(&catalogue, frame, task, frame.header.seed, out) {
                Ok(None) => None,
                Ok(Some(why)) if task.target_class < 0 => {
                    let _ = why;
                    None
                }
                Ok(Some(why)) => Some(format!("no grasps: {why}")),
                Err(e) => Some(format!("grasps failed: {e}")),
            }
        })?;
    eprintln!("grasp: {} episodes served", served.episodes);
    Ok(())
}
