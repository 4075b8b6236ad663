use episode::execute::Executor;
use world::{Catalogue, Scene};
fn main() {
    let cat = Catalogue::builtin();
    let args: Vec<u64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let mut moving = 0;
    for seed in args[0]..args[1] {
        let Ok(scene) = Scene::generate(&cat, seed) else { continue };
        let mut exec = Executor::new(&cat, &scene, 0).unwrap();
        let before = exec.pile_poses().unwrap();
        let rest = exec.wait_for_rest(2400);
        let after = exec.pile_poses().unwrap();
        let worst = before
            .iter()
            .zip(&after)
            .map(|(a, b)| (a.pose.translation - b.pose.translation).length())
            .fold(0.0f32, f32::max);
        if worst > 0.005 {
            moving += 1;
            println!("seed {seed} rest {rest} worst {worst:.3}");
        }
    }
    println!("moving {moving}");
}
