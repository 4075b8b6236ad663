//! How many pick-grasp candidates the camera's depth leaves on the target, by world and by the
//! grasp sampler's depth smoothing, edge threshold and crease turn on smoothed depth: each validation scene's task 0, the
//! camera's first frame of episode 0, the target's true mask (a judge's measurement: the
//! robot's own mask is predicted, but this asks what the depth alone allows). A target with no
//! candidate is a `not_perceived` episode whatever the mask.
//!
//! `cargo run --release -p simworld --example grasp_candidates [SCENES] [SEED_BASE]` (default
//! 60 from 100,000, validation seeds).

use grasp::{GraspParams, mask_of_segment, pick_grasps};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scene::{Conditions, Scene};
use world::render::segment_of_pile_object;
use world::{Catalogue, Realism};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scenes: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(60);
    let seed_base: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(100_000);
    let catalogue = Catalogue::builtin();
    let mut frames = Vec::new();
    for realism in [Realism::Ideal, Realism::Realistic] {
        for seed in seed_base..seed_base + scenes {
            let scene = Scene::generate(&catalogue, seed)?;
            let task = scene.task(0)?;
            let conditions = Conditions::draw(realism, &catalogue, &scene, 0, 0)?;
            let frame = conditions.camera_frame(&catalogue, &scene);
            let mask = mask_of_segment(&frame.segmentation, segment_of_pile_object(task.target_index));
            frames.push((realism, frame, mask));
        }
    }
    println!(
        "| world | smoothing px | edge threshold | crease turn, deg | targets without a candidate | candidates / mask pixels, p10 / p50 |"
    );
    println!("|---|---|---|---|---|---|");
    let settings =
        [(0, 0.5, 0.0), (2, 0.5, 20.0), (2, 0.8, 30.0), (2, 0.8, 45.0), (2, 0.8, 90.0), (3, 0.8, 45.0)];
    for realism in [Realism::Ideal, Realism::Realistic] {
        for (smoothing, threshold, turn) in settings {
            let params = GraspParams {
                smoothing,
                smoothed_edge_threshold: threshold,
                crease_turn_deg: turn,
                ..GraspParams::default()
            }
            .count(usize::MAX);
            let mut none = 0;
            let mut shares = Vec::new();
            for (_, frame, mask) in frames.iter().filter(|(r, _, _)| *r == realism) {
                let pixels = mask.iter().filter(|&&m| m).count().max(1);
                let mut rng = ChaCha8Rng::seed_from_u64(0);
                let n =
                    pick_grasps(&frame.depth, &frame.camera, mask, &params, &mut rng).map_or(0, |g| g.len());
                if n == 0 {
                    none += 1;
                }
                shares.push(n as f32 / pixels as f32);
            }
            shares.sort_by(f32::total_cmp);
            let at = |q: f32| shares[((shares.len() - 1) as f32 * q).round() as usize];
            let turn = if smoothing == 0 { "-".to_string() } else { format!("{turn}") };
            println!(
                "| {} | {smoothing} | {threshold} | {turn} | {none} of {} | {:.2} / {:.2} |",
                realism.name(),
                shares.len(),
                at(0.1),
                at(0.5)
            );
        }
    }
    Ok(())
}
