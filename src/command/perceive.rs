//! `reorient perceive`: perception on a scene's camera frame, as the perception process does it
//! (the scene-task network, relative references resolved by name, the target's pose estimate),
//! or the network alone.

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
    let mut sight = planner::Sight::open(&manifest, args.models.model_threads)?;
    // The camera's first frame of the task's episode 0, without the world's segmentation.
    let conditions = ::scene::Conditions::draw(args.realism, &catalogue, &scene, args.task_index, 0)?;
    let frame = conditions.camera_frame(&catalogue, &scene).without_segmentation();
    let shelf = Shelf::with_objects(&catalogue, &scene.shelf_objects);
    let t0 = std::time::Instant::now();
    let seen = if args.network_only {
        let perceived =
            sight.perceiver.perceive(&frame.rgb, &frame.depth, &frame.camera, &prompt, &shelf, &catalogue)?;
        let reason = perceived.reason.clone();
        planner::Seen { perceived, estimate: None, reason, refuted: None }
    } else {
        sight.see(&frame.rgb, &frame.depth, &frame.camera, &prompt, &shelf, &catalogue)?
    };
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let p = &seen.perceived;
    // A target without a pose is no target for the planners; the network-only answer has none.
    let target = if args.network_only || seen.estimate.is_some() { p.target } else { None };
    if args.json {
        let doc = json!({
            "prompt": prompt,
            "asked": p.asked,
            "target": target.map(|c| c.ycb_id()),
            "predicted": p.predicted.ycb_id(),
            "confidence": p.confidence,
            "level": p.level.name(),
            "face": p.face.name(),
            "mask_pixels": p.mask_pixels,
            "placement": p.placement.as_ref().map(pose_json),
            "pose": seen.estimate.as_ref().map(|e| pose_json(&e.pose)),
            "mask_iou": seen.estimate.as_ref().map(|e| e.mask_iou),
            "inlier_fraction": seen.estimate.as_ref().map(|e| e.inlier_fraction),
            "see_through": seen.estimate.as_ref().map(|e| e.see_through),
            "reason": seen.reason,
            "perception_ms": ms,
        });
        return super::print(&format!("{}\n", serde_json::to_string_pretty(&doc)?));
    }
    let what = match (target, &seen.reason) {
        (Some(c), _) => {
            let pose = seen.estimate.as_ref().map_or(String::new(), |e| {
                let t = e.pose.translation;
                format!(" at ({:.3}, {:.3}, {:.3}) m, mask IoU {:.2}", t.x, t.y, t.z, e.mask_iou)
            });
            format!(
                "{} (p = {:.2}){pose}, {} shelf, facing {}",
                c.ycb_id(),
                p.confidence,
                p.level.name(),
                p.face.name()
            )
        }
        (None, reason) => format!("no target: {}", reason.clone().unwrap_or_default()),
    };
    super::print(&format!("\"{prompt}\" (read as \"{}\"): {what} [{ms:.1} ms]\n", p.asked))
}
