//! `reorient perceive`: perception alone on a scene's camera frame.

use anyhow::Context;
use serde_json::json;
use world::{Shelf, pose_json};

use crate::cli::PerceiveArgs;

pub fn run(args: &PerceiveArgs) -> anyhow::Result<()> {
    let catalogue = super::catalogue(&args.world)?;
    let scene = super::scene(&args.world, &catalogue)?;
    let task = scene.task(args.task_index)?;
    let prompt = args.prompt.clone().unwrap_or_else(|| task.prompt.clone());
    let dir = super::models_dir(&args.models);
    let manifest = models::Manifest::load(&dir).with_context(|| format!("models in {}", dir.display()))?;
    let mut perceiver = planner::Perceiver::new(
        models::TextEncoder::open(&manifest, args.models.model_threads)?,
        models::SceneTask::open(&manifest, args.models.model_threads)?,
    );
    let frame = scene.camera_frame(&catalogue);
    let shelf = Shelf::with_objects(&catalogue, &scene.shelf_objects);
    let t0 = std::time::Instant::now();
    let p = perceiver.perceive(&frame.rgb, &frame.depth, &frame.camera, &prompt, &shelf, &catalogue)?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    if args.json {
        let doc = json!({
            "prompt": prompt,
            "target": p.target.map(|c| c.ycb_id()),
            "predicted": p.predicted.ycb_id(),
            "confidence": p.confidence,
            "level": p.level.name(),
            "face": p.face.name(),
            "mask_pixels": p.mask_pixels,
            "placement": p.placement.as_ref().map(pose_json),
            "reason": p.reason,
            "perception_ms": ms,
        });
        return super::print(&format!("{}\n", serde_json::to_string_pretty(&doc)?));
    }
    let what = match (p.target, &p.reason) {
        (Some(c), _) => format!(
            "{} (p = {:.2}), {} shelf, facing {}",
            c.ycb_id(),
            p.confidence,
            p.level.name(),
            p.face.name()
        ),
        (None, reason) => format!("no target: {}", reason.clone().unwrap_or_default()),
    };
    super::print(&format!("\"{prompt}\": {what} [{ms:.1} ms]\n"))
}
