//! Pile generation: the ReorientBot procedure in rapier, fully determined by a seed.
//!
//! 1. A temporary bin (0.4 x 0.4 x 0.25 m inside, 0.01 m walls) stands on the table around the
//!    pile centre.
//! 2. Eight objects, classes drawn uniformly with replacement from the catalogue, drop one at a
//!    time from z = 0.5 at a uniform xy in the bin's square with a uniformly random orientation;
//!    each falls until everything sleeps. One that comes to rest outside the bin (on a wall top
//!    or over the edge) is removed and dropped again at a new spot (at most
//!    [`MAX_REDROPS`] times, then the pile goes on without it).
//! 3. The bin sinks 1 mm per step until it is below the table top and is then removed, so the
//!    pile relaxes slowly; the pile then settles.
//! 4. Objects that have left the pile area ([`in_pile_area`]: rolled away on the table, or fallen
//!    to the floor) are removed from the scene, as ReorientBot drops objects that leave its pile
//!    area; the rest settle again.

use math::{Pose, Rotation, Vector};
use parry3d::shape::SharedShape;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use world::catalogue::{Catalogue, ObjectClass};
use world::layout::{
    BIN_HEIGHT, BIN_INNER, BIN_WALL, DROP_Z, PILE_CENTER, PILE_HALF, TABLE_TOP_Z, environment, in_pile_area,
};
use world::sim::{BodyId, ScenePhysics, Simulation};
use world::{PlacedObject, WorldError};

/// Objects per pile.
pub const PILE_SIZE: usize = 8;
/// Times one object may be dropped again before the pile goes on without it.
pub const MAX_REDROPS: usize = 10;
/// Step cap while one dropped object settles (2 s).
const DROP_SETTLE_STEPS: usize = 480;
/// Step cap for one round of the final settle (3 s).
const FINAL_SETTLE_STEPS: usize = 720;
/// Rounds of settling and removing what left the table.
const SETTLE_ROUNDS: usize = 4;
/// Rebuild-and-settle rounds before a pile counts as unsettled.
const RESEAT_ROUNDS: usize = 4;
/// A rebuilt pile is at rest when no object moves more than this, m.
const RESEAT_TOLERANCE: f32 = 0.002;

/// What happened while a pile was built.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PileReport {
    /// Drops that landed outside the bin and were repeated.
    pub redrops: usize,
    /// Objects that never landed in the bin and were left out.
    pub abandoned: usize,
    /// Objects removed because they left the pile area (see [`in_pile_area`]).
    pub left_pile: usize,
    /// Physics steps taken.
    pub steps: u64,
    /// Rebuild-and-settle rounds taken (see [`generate_pile`], step 5).
    pub reseat_rounds: usize,
    /// Whether the pile ended at rest: asleep, and still (within 2 mm) when rebuilt from its poses.
    pub settled: bool,
}

/// A generated pile: the objects at rest on the table and how it went.
#[derive(Clone, Debug)]
pub struct Pile {
    /// Objects in drop order.
    pub objects: Vec<PlacedObject>,
    /// Generation statistics.
    pub report: PileReport,
}

/// A uniformly distributed random rotation (Shoemake's method).
pub fn random_rotation(rng: &mut ChaCha8Rng) -> Rotation {
    use std::f32::consts::TAU;
    let (u1, u2, u3): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    Rotation::from_xyzw(
        a * (TAU * u2).sin(),
        a * (TAU * u2).cos(),
        b * (TAU * u3).sin(),
        b * (TAU * u3).cos(),
    )
    .normalize()
}

fn bin_walls() -> Vec<(Pose, SharedShape)> {
    let h = 0.5 * BIN_HEIGHT;
    let off = 0.5 * (BIN_INNER + BIN_WALL);
    let long = 0.5 * (BIN_INNER + 2.0 * BIN_WALL);
    let wall_x = SharedShape::cuboid(0.5 * BIN_WALL, long, h);
    let wall_y = SharedShape::cuboid(long, 0.5 * BIN_WALL, h);
    vec![
        (Pose::from_translation(Vector::new(off, 0.0, 0.0)), wall_x.clone()),
        (Pose::from_translation(Vector::new(-off, 0.0, 0.0)), wall_x),
        (Pose::from_translation(Vector::new(0.0, off, 0.0)), wall_y.clone()),
        (Pose::from_translation(Vector::new(0.0, -off, 0.0)), wall_y),
    ]
}

fn inside_bin(p: Vector) -> bool {
    let half = 0.5 * BIN_INNER;
    (p.x - PILE_CENTER[0]).abs() < half
        && (p.y - PILE_CENTER[1]).abs() < half
        && p.z < TABLE_TOP_Z + BIN_HEIGHT
}

/// Builds a pile from `rng` (the caller derives it from the scene seed).
pub fn generate_pile(catalogue: &Catalogue, rng: &mut ChaCha8Rng) -> Result<Pile, WorldError> {
    let mut sim = Simulation::new();
    sim.add_static(&environment());
    let bin_pose = |dz: f32| {
        Pose::from_translation(Vector::new(
            PILE_CENTER[0],
            PILE_CENTER[1],
            TABLE_TOP_Z + 0.5 * BIN_HEIGHT + dz,
        ))
    };
    let bin = sim.add_kinematic(&bin_walls(), bin_pose(0.0));
    let mut report = PileReport::default();
    let mut bodies: Vec<(ObjectClass, BodyId)> = Vec::with_capacity(PILE_SIZE);

    for _ in 0..PILE_SIZE {
        let class = ObjectClass::ALL[rng.random_range(0..ObjectClass::ALL.len())];
        let model = catalogue.model(class);
        let mut landed = false;
        for attempt in 0..=MAX_REDROPS {
            let x = PILE_CENTER[0] + rng.random_range(-PILE_HALF..PILE_HALF);
            let y = PILE_CENTER[1] + rng.random_range(-PILE_HALF..PILE_HALF);
            let pose = Pose::from_parts(Vector::new(x, y, DROP_Z), random_rotation(rng));
            let id = sim.add_object(model, pose)?;
            sim.step_until_asleep(DROP_SETTLE_STEPS);
            if inside_bin(sim.pose(id)?.translation) {
                bodies.push((class, id));
                landed = true;
                break;
            }
            sim.remove(id)?;
            if attempt < MAX_REDROPS {
                report.redrops += 1;
            }
        }
        if !landed {
            report.abandoned += 1;
        }
    }

    // Lower the bin 1 mm per step until its top is below the table top.
    let sink_steps = ((BIN_HEIGHT + 0.01) / 0.001).ceil() as usize;
    for i in 1..=sink_steps {
        sim.set_kinematic_target(bin, bin_pose(-0.001 * i as f32))?;
        sim.step();
    }
    sim.remove(bin)?;

    // Settle; whatever has left the pile area is removed and the rest settle again, so an object
    // rolling off the edge cannot leave the pile awake.
    let mut kept = bodies;
    for _ in 0..SETTLE_ROUNDS {
        report.settled = sim.step_until_asleep(FINAL_SETTLE_STEPS).asleep;
        let before = kept.len();
        let mut still = Vec::with_capacity(before);
        for (class, id) in kept {
            if in_pile_area(sim.pose(id)?.translation) {
                still.push((class, id));
            } else {
                sim.remove(id)?;
            }
        }
        report.left_pile += before - still.len();
        kept = still;
        if report.settled && kept.len() == before {
            break;
        }
    }
    report.steps = sim.steps();
    let mut objects: Vec<PlacedObject> = kept
        .into_iter()
        .map(|(class, id)| Ok(PlacedObject { class, pose: sim.pose(id)? }))
        .collect::<Result<_, WorldError>>()?;
    report.settled = false;
    for _ in 0..RESEAT_ROUNDS {
        report.reseat_rounds += 1;
        let (moved, asleep, steps) = reseat(catalogue, &mut objects)?;
        report.steps += steps;
        // A rebuild can set a round object rolling out of the pile area, too.
        let before = objects.len();
        objects.retain(|o| in_pile_area(o.pose.translation));
        report.left_pile += before - objects.len();
        if asleep && moved < RESEAT_TOLERANCE && objects.len() == before {
            report.settled = true;
            break;
        }
    }
    Ok(Pile { objects, report })
}

/// Rebuilds a simulation from the poses alone (no velocities, no contact history) and lets it
/// settle; returns the largest displacement, whether it fell asleep, and the steps taken. Every
/// later simulation of the scene starts this way, so a pile is done only when a rebuild leaves
/// it where it is.
fn reseat(catalogue: &Catalogue, objects: &mut [PlacedObject]) -> Result<(f32, bool, u64), WorldError> {
    reseat_with(catalogue, objects, &ScenePhysics::nominal())
}

/// Where a pile generated with the catalogue's physics comes to rest in `physics` (pile object
/// `i` with `physics.pile(i)`): rebuilt and settled ([`reseat_with`]) until a rebuild leaves it
/// where it is, at most [`RESEAT_ROUNDS`] times. Every object stays, where it went (the task
/// indices are the pile's); returns whether it came to rest.
pub(crate) fn settle_in(
    catalogue: &Catalogue,
    objects: &mut [PlacedObject],
    physics: &ScenePhysics,
) -> Result<bool, WorldError> {
    for _ in 0..RESEAT_ROUNDS {
        let (moved, asleep, _) = reseat_with(catalogue, objects, physics)?;
        if asleep && moved < RESEAT_TOLERANCE {
            return Ok(true);
        }
    }
    Ok(false)
}

/// [`reseat`] in `physics` (pile object `i` with `physics.pile(i)`).
pub(crate) fn reseat_with(
    catalogue: &Catalogue,
    objects: &mut [PlacedObject],
    physics: &ScenePhysics,
) -> Result<(f32, bool, u64), WorldError> {
    let mut sim = Simulation::with_physics(physics.contacts);
    sim.add_static(&environment());
    let ids = objects
        .iter()
        .enumerate()
        .map(|(i, o)| sim.add_object_with(catalogue.model(o.class), o.pose, physics.pile(i)))
        .collect::<Result<Vec<_>, _>>()?;
    let asleep = sim.step_until_asleep(FINAL_SETTLE_STEPS).asleep;
    let mut moved = 0.0f32;
    for (o, id) in objects.iter_mut().zip(ids) {
        let pose = sim.pose(id)?;
        moved = moved.max((pose.translation - o.pose.translation).length());
        o.pose = pose;
    }
    Ok((moved, asleep, sim.steps()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::seed::{Stream, rng_for};

    #[test]
    fn random_rotations_are_unit_and_spread() {
        let mut rng = rng_for(1, Stream::Pile, 0);
        let qs: Vec<_> = (0..200).map(|_| random_rotation(&mut rng)).collect();
        assert!(qs.iter().all(|q| (q.length() - 1.0).abs() < 1e-5));
        // The mean of uniformly random up-vectors is near zero.
        let mean = qs.iter().map(|q| *q * Vector::Z).sum::<Vector>() / qs.len() as f32;
        assert!(mean.length() < 0.15, "{mean:?}");
    }
}
