//! How far the perception stage's pose estimate is from the truth, by object, in both worlds
//! (a judge's measurement, so on the world's side): each validation scene's task 0, the camera's first frame of its episode 0 as the world gives
//! it (without the segmentation), perceived as the perception process does (`Sight::see`).
//! Translation and rotation errors (the rotation's up to the object's symmetries,
//! `pose::metrics`), p50 and p90, over the episodes where the right object got a pose. Then the
//! realistic world with one of its parts made exact (the camera's pose, its depth, its RGB), so
//! each part's share of the error can be read off.
//!
//! `cargo run --release -p simworld --example pose_error [SCENES] [SEED_BASE]` (default 60 from
//! 100,000, validation seeds).

use std::collections::BTreeMap;

use pose::metrics::{position_error, rotation_error};
use scene::{Conditions, Scene};
use world::sensor::{DepthNoise, SensorModel};
use world::{Catalogue, ObjectClass, Realism, Shelf};

/// A depth channel without errors: no noise, no lost returns, steps far below a millimetre.
const EXACT_DEPTH: DepthNoise = DepthNoise {
    axial_base_m: 0.0,
    axial_quadratic: 0.0,
    axial_tilt: 0.0,
    lateral_base_px: 0.0,
    lateral_tilt_px: 0.0,
    grazing_deg: 90.0,
    edge_dropout: 0.0,
    quantum_m: 1e-6,
    ..DepthNoise::STRUCTURED_LIGHT
};

#[derive(Default)]
struct Errors {
    asked: usize,
    translation_mm: Vec<f32>,
    rotation_deg: Vec<f32>,
}

fn quantile(values: &[f32], q: f64) -> f32 {
    let mut v = values.to_vec();
    v.sort_by(f32::total_cmp);
    if v.is_empty() {
        return f32::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scenes: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(60);
    let seed_base: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(100_000);
    let catalogue = Catalogue::builtin();
    let manifest = models::Manifest::load(&models::env_models_dir())?;
    let mut sight = planner::Sight::open(&manifest, 1)?;
    println!("| world | object | asked | posed | translation p50 / p90, mm | rotation p50 / p90, deg |");
    println!("|---|---|---|---|---|---|");
    type Variant = (&'static str, fn(&mut Conditions));
    let variants: [Variant; 5] = [
        ("ideal", |_| {}),
        ("realistic", |_| {}),
        ("realistic, camera pose exact", |c| c.calibration = math::Pose::IDENTITY),
        ("realistic, depth exact", |c| c.sensor = c.sensor.map(|s| SensorModel { depth: EXACT_DEPTH, ..s })),
        ("realistic, RGB exact", |c| {
            c.sensor = c.sensor.map(|s| SensorModel { rgb_sigma: 0.0, gain: 1.0, ..s })
        }),
    ];
    for (i, (name, change)) in variants.into_iter().enumerate() {
        let realism = if i == 0 { Realism::Ideal } else { Realism::Realistic };
        let mut by_class: BTreeMap<String, Errors> = BTreeMap::new();
        let mut all = Errors::default();
        for seed in seed_base..seed_base + scenes {
            let scene = Scene::generate(&catalogue, seed)?;
            let task = scene.task(0)?;
            let mut conditions = Conditions::draw(realism, &catalogue, &scene, 0, 0)?;
            change(&mut conditions);
            let frame = conditions.camera_frame(&catalogue, &scene).without_segmentation();
            let shelf = Shelf::with_objects(&catalogue, &scene.shelf_objects);
            let seen =
                sight.see(&frame.rgb, &frame.depth, &frame.camera, &task.prompt, &shelf, &catalogue)?;
            // Where the target really lies: its pile at rest in the episode's physics.
            let truth = conditions.at_rest(&scene).objects[task.target_index].pose;
            let class: ObjectClass = task.target_class;
            let entry = by_class.entry(class.ycb_id().to_string()).or_default();
            entry.asked += 1;
            all.asked += 1;
            let Some(estimate) = seen.estimate.filter(|_| seen.perceived.target == Some(class)) else {
                continue;
            };
            let t = 1e3 * position_error(&truth, &estimate.pose);
            let r = rotation_error(class, truth.rotation, estimate.pose.rotation).to_degrees();
            for e in [&mut *entry, &mut all] {
                e.translation_mm.push(t);
                e.rotation_deg.push(r);
            }
        }
        // The parts made exact are compared over all objects only.
        if i >= 2 {
            by_class.clear();
        }
        by_class.insert("all".into(), all);
        for (object, e) in &by_class {
            println!(
                "| {name} | {object} | {} | {} | {:.1} / {:.1} | {:.1} / {:.1} |",
                e.asked,
                e.translation_mm.len(),
                quantile(&e.translation_mm, 0.5),
                quantile(&e.translation_mm, 0.9),
                quantile(&e.rotation_deg, 0.5),
                quantile(&e.rotation_deg, 0.9),
            );
        }
    }
    Ok(())
}
