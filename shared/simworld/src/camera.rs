//! The camera's side: a scene's frame rendered straight into a frame message (in shared memory
//! when the message is a loaned sample), and its task prompt and scene truth.

use msgs::{RgbdFrame, SceneTruth, TaskPrompt};
use scene::{Conditions, Scene};
use world::Catalogue;
use world::layout::pile_camera;
use world::render::RgbdFrameMut;

use pipeline::PipelineError;
use pipeline::convert::{fill_prompt, set_camera};

/// Renders `scene`'s top-down frame, the episode's first, into `out` as the camera takes it in
/// the world `conditions` describe (its errors, its true pose), labelled with the camera the
/// robot assumes; `segmentation` is scratch space (the segmentation is ground truth and does
/// not go on the wire).
pub fn render_frame(
    catalogue: &Catalogue,
    scene: &Scene,
    conditions: &Conditions,
    out: &mut RgbdFrame,
    segmentation: &mut Vec<u16>,
) -> Result<(), PipelineError> {
    let camera = pile_camera();
    segmentation.resize(msgs::FRAME_PIXELS, 0);
    set_camera(out, &camera)?;
    let out = RgbdFrameMut { rgb: &mut out.rgb, depth: &mut out.depth, segmentation };
    conditions.observe_into(&conditions.renderer(catalogue, scene), &camera, out, 0)?;
    Ok(())
}

/// The task prompt of task `task_index`: its sentence and the scene's shelf map.
pub fn task_prompt(scene: &Scene, task_index: usize, out: &mut TaskPrompt) -> Result<(), PipelineError> {
    let task = scene.task(task_index)?;
    fill_prompt(out, &task.prompt, &scene.shelf_objects)
}

/// The scene truth: the seed the executor regenerates the scene from, and the task.
pub fn scene_truth(scene: &Scene, task_index: usize, out: &mut SceneTruth) -> Result<(), PipelineError> {
    scene.task(task_index)?;
    out.scene_seed = scene.seed;
    out.task_index = task_index as u32;
    Ok(())
}
