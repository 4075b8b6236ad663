//! How far a pile moves once an episode's physics take over, started as generated (settled with
//! the catalogue's physics) and started at rest in the episode's own (`Conditions::at_rest`,
//! where every episode starts): per validation scene and task, episode 0, the target's and the
//! largest displacement after 4 s in the world's executor, the arm at home.
//!
//! `cargo run --release -p simworld --example pile_shift [SCENES] [SEED_BASE]` (default 60
//! from 100,000).

use episode::execute::Executor;
use scene::{Conditions, Scene};
use world::{Catalogue, Realism};

#[derive(Default)]
struct Count {
    episodes: usize,
    target_5mm: usize,
    target_20mm: usize,
    any_20mm: usize,
    restless: usize,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scenes: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(60);
    let seed_base: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(100_000);
    let catalogue = Catalogue::builtin();
    let (mut generated, mut at_rest) = (Count::default(), Count::default());
    for seed in seed_base..seed_base + scenes {
        let scene = Scene::generate(&catalogue, seed)?;
        for t in 0..scene.tasks.len() {
            let target = scene.tasks[t].target_index;
            let c = Conditions::draw(Realism::Realistic, &catalogue, &scene, t, 0)?;
            for (start, count) in [(scene.clone(), &mut generated), (c.at_rest(&scene), &mut at_rest)] {
                let mut ex =
                    Executor::new(&catalogue, &start.objects, &start.shelf_objects, target, &c.physics)?;
                let rest = ex.wait_for_rest(960);
                let shift: Vec<f32> = start
                    .objects
                    .iter()
                    .zip(ex.pile_poses()?)
                    .map(|(a, b)| 1e3 * (a.pose.translation - b.pose.translation).length())
                    .collect();
                count.episodes += 1;
                count.target_5mm += (shift[target] > 5.0) as usize;
                count.target_20mm += (shift[target] > 20.0) as usize;
                count.any_20mm += shift.iter().any(|&s| s > 20.0) as usize;
                count.restless += (!rest) as usize;
            }
        }
    }
    println!(
        "| start | episodes | target moved > 5 mm | > 20 mm | any object > 20 mm | not at rest after 4 s |"
    );
    println!("|---|---|---|---|---|---|");
    for (name, c) in [("as generated", generated), ("at rest in the episode's physics", at_rest)] {
        println!(
            "| {name} | {} | {} | {} | {} | {} |",
            c.episodes, c.target_5mm, c.target_20mm, c.any_20mm, c.restless
        );
    }
    Ok(())
}
