//! Where the arm can place on the shelf: for a few classes, every compartment and facing, the
//! number of 32 place grasps (entering front-first) that have a collision-free hold at the spot
//! and a reachable, collision-free pre-place pose 0.3 m in front of it, on a 5 cm grid of
//! object positions (x across, y into the compartment). IK and collision checks only, on an empty
//! shelf. It shows why a placement can fail whatever the planner: the bottom compartment is
//! reachable only left of x = 0.1, the far corners barely at all. (`world::Shelf::find_placement`
//! does not consult it: two fixed search orders tried instead of the current one did worse.)
//!
//! `cargo run --release -p episode --example shelf_reach` (about a minute). Seeded with 0.

use episode::motion::{INSERT_CLEARANCE, Motion, PRE_PLACE};
use episode::scene_world::{attached, collision_world};
use grasp::{Grasp, GraspParams, place_grasps};
use math::{Pose, Rotation, Vector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot::panda;
use world::shelf::HOLD_YAWS;
use world::{Catalogue, Face, Level, ObjectClass, ObjectModel};

fn main() {
    let catalogue = Catalogue::builtin();
    let world = collision_world(&catalogue, &[], &[]);
    let mut motion = Motion::new();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let xs: Vec<f32> = (0..11).map(|i| -0.25 + 0.05 * i as f32).collect();
    for class in [ObjectClass::SugarBox, ObjectClass::CrackerBox, ObjectClass::PowerDrill] {
        let model = catalogue.model(class);
        for level in Level::ALL {
            for face in Face::ALL {
                println!("{} {level} shelf, facing {face}; x = {xs:.2?}", class.ycb_id());
                let rotation = Rotation::from_rotation_z(face.yaw());
                let z = level.floor_z() + model.rest_height() + 0.001;
                for y in [0.60, 0.65, 0.70, 0.75, 0.80] {
                    let counts: Vec<String> = xs
                        .iter()
                        .map(|&x| {
                            let spot = Pose::from_parts(Vector::new(x, y, z), rotation);
                            let grasps = place_grasps(model, &spot, &GraspParams::default(), &mut rng)
                                .unwrap_or_default();
                            let n = grasps
                                .iter()
                                .filter(|g| placeable(&mut motion, &world, model, &spot, g, &mut rng))
                                .count();
                            format!("{n:3}")
                        })
                        .collect();
                    println!("  y {y:.2}: {}", counts.join(""));
                }
            }
        }
    }
}

/// Whether `grasp` (object frame) enters front-first and has a hold at `spot` whose pre-place
/// pose is reachable too.
fn placeable(
    motion: &mut Motion,
    world: &robot::CollisionWorld,
    model: &ObjectModel,
    spot: &Pose,
    grasp: &Grasp,
    rng: &mut ChaCha8Rng,
) -> bool {
    let at = grasp.transformed(spot);
    if at.approach().y < std::f32::consts::FRAC_1_SQRT_2 {
        return false;
    }
    let base = Rotation::from_rotation_arc(Vector::Z, at.approach());
    let before = Pose::from_parts(spot.translation - Vector::Y * PRE_PLACE, spot.rotation);
    (0..HOLD_YAWS).any(|k| {
        let yaw = Rotation::from_rotation_z(k as f32 * std::f32::consts::TAU / HOLD_YAWS as f32);
        let tip = Pose::from_parts(at.point + Vector::Z * INSERT_CLEARANCE, base * yaw);
        let Ok(q) = motion.ik_pose(&tip, &panda::HOME, rng) else { return false };
        if !motion.contact_ok(&q, world, Some(&attached(model, spot, &tip))) {
            return false;
        }
        let pre = Pose::from_parts(tip.translation - Vector::Y * PRE_PLACE, tip.rotation);
        motion
            .ik_pose(&pre, &q, rng)
            .is_ok_and(|q_pre| motion.free_ok(&q_pre, world, Some(&attached(model, &before, &pre))))
    })
}
