//! How `MIN_PRESENT_IOU` was checked: on validation scenes (seeds 20000 up, never evaluated
//! on), every relative-reference task's target chosen by name with each of a few IoU
//! thresholds, against the network's own answer.
//!
//! `cargo run --release -p planner --example relative_threshold [SCENES]` (default 40).

use planner::grounding::{Extreme, Referent};
use planner::{Claim, Perceiver, by_property, estimate_target, first_owner};
use scene::{Reference, Scene};
use world::{Catalogue, ObjectClass, Shelf};

const THRESHOLDS: [f32; 6] = [0.0, 0.2, 0.3, 0.35, 0.4, 0.5];

fn main() -> anyhow::Result<()> {
    let scenes: u64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(40);
    let catalogue = Catalogue::builtin();
    let manifest = models::Manifest::load(&models::env_models_dir())?;
    let mut perceiver =
        Perceiver::new(models::TextEncoder::open(&manifest, 2)?, models::SceneTask::open(&manifest, 2)?)?;
    let estimator = pose::Estimator::new();
    let (mut tasks, mut network) = (0, 0);
    let mut right = [0usize; THRESHOLDS.len()];
    for seed in 20_000..20_000 + scenes {
        let scene = Scene::generate(&catalogue, seed)?;
        let frame = scene.camera_frame(&catalogue);
        let shelf = Shelf::with_objects(&catalogue, &scene.shelf_objects);
        for task in scene.tasks.iter().filter(|t| t.reference != Reference::Name) {
            let reading = perceiver.read(&task.prompt)?;
            let Some(Referent::Extreme(extreme @ (Extreme::Heaviest | Extreme::Lightest))) = reading.referent
            else {
                continue;
            };
            tasks += 1;
            let own = perceiver.perceive(
                &frame.rgb,
                &frame.depth,
                &frame.camera,
                &task.prompt,
                &shelf,
                &catalogue,
            )?;
            network += usize::from(own.target == Some(task.target_class));
            let classes = by_property(extreme, &catalogue);
            // Every class the network finds by name and a pose explains, in the order asked.
            let mut found: Vec<(ObjectClass, Vec<bool>, f32, f32)> = Vec::new();
            for class in classes {
                let named = reading.restated_for(class);
                let mut p = perceiver.perceive(
                    &frame.rgb,
                    &frame.depth,
                    &frame.camera,
                    &named,
                    &shelf,
                    &catalogue,
                )?;
                if p.target != Some(class) {
                    continue;
                }
                let model = catalogue.model(class);
                if let Ok(e) =
                    estimate_target(&estimator, model, &frame.rgb, &frame.depth, &frame.camera, &mut p)
                {
                    found.push((class, p.mask, e.mask_iou, e.mask_iou * e.inlier_fraction));
                }
            }
            let claims: Vec<Claim> = found
                .iter()
                .map(|(_, mask, iou, fit)| Claim { mask: mask.clone(), iou: *iou, fit: *fit })
                .collect();
            for (k, &threshold) in THRESHOLDS.iter().enumerate() {
                let chosen = first_owner(&claims, threshold).map(|i| found[i].0);
                right[k] += usize::from(chosen == Some(task.target_class));
            }
        }
    }
    println!("{tasks} relative-reference tasks in validation scenes 20000..{}", 20_000 + scenes);
    println!("| chosen by | right |\n|---|---|");
    println!("| the network alone | {network} |");
    for (t, r) in THRESHOLDS.iter().zip(right) {
        println!("| name, IoU >= {t} | {r} |");
    }
    Ok(())
}
