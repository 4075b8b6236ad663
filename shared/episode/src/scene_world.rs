//! The robot's view of a scene's geometry: collision obstacles with ids.
//!
//! Ids: [`ENVIRONMENT`] for floor, table and shelf plates; `PILE_BASE + i` for pile object `i`;
//! `SHELF_BASE + j` for shelf object `j`. The planner removes the target's id while the cup is on
//! it and while it is held (the held object is checked as [`robot::Attached`] instead).

use math::Pose;
use robot::{Attached, CollisionWorld};
use world::layout::environment;
use world::{Catalogue, ObjectModel, PlacedObject};

/// Id of every fixed part of the environment.
pub const ENVIRONMENT: u32 = 0;
/// Id of pile object 0.
pub const PILE_BASE: u32 = 1;
/// Id of shelf object 0.
pub const SHELF_BASE: u32 = 1000;

/// Obstacles: environment, pile objects at `pile` poses, shelf objects.
pub fn collision_world(
    catalogue: &Catalogue,
    pile: &[PlacedObject],
    shelf: &[PlacedObject],
) -> CollisionWorld {
    let mut w = CollisionWorld::new();
    for p in environment() {
        w.add(ENVIRONMENT, p.pose, p.shape);
    }
    for (base, objects) in [(PILE_BASE, pile), (SHELF_BASE, shelf)] {
        for (i, o) in objects.iter().enumerate() {
            for (pose, shape) in catalogue.model(o.class).parts_at(o.pose) {
                w.add(base + i as u32, pose, shape.clone());
            }
        }
    }
    w
}

/// `world` without its pile objects: the environment and the shelf's objects, which nothing the
/// arm does moves.
pub fn fixed_part(world: &CollisionWorld) -> CollisionWorld {
    let mut fixed = world.clone();
    fixed.retain(|id| !(PILE_BASE..SHELF_BASE).contains(&id));
    fixed
}

/// The object held with the tip at `tip` while the object is at `object`: its parts relative
/// to the tip frame.
pub fn attached(model: &ObjectModel, object: &Pose, tip: &Pose) -> Attached {
    model.held_at(object, tip)
}
