//! What is known of the world before anything is seen, and the physics to foresee with.
//!
//! Robot and world share this crate: the objects' models, the shelf map, the table and the
//! camera, the ray-cast renderer and rapier. Which objects lie where is the scene's truth and
//! lives in the `scene` crate, which the robot's crates do not depend on.
//!
//! - [`Catalogue`]: the twelve YCB objects as compound convex shapes (or V-HACD decompositions
//!   of real YCB meshes), each in a canonical upright frame with its label face along -y.
//! - [`Shelf`]: three compartments and the grid search for collision-free placements.
//! - [`instruction`]: the sentence templates tasks are asked in.
//! - [`layout`]: the table, the pile area, the cameras.
//! - [`SceneRenderer`]: the RGB-D camera, ray cast with parry into caller-owned buffers.
//! - [`Simulation`]: rapier with z up: add and remove bodies, suction attachments, settle; its
//!   [`sim::Physics`] and each body's [`sim::BodyPhysics`] nominal unless a world draws its own.
//! - [`sensor`]: what a real RGB-D camera does to a rendered frame.
//! - [`Realism`]: the realistic world or the ideal twin.
//! - [`seed`]: the named random streams every seeded part draws from.
//!
//! ```no_run
//! use world::{Catalogue, Face, Level, ObjectClass, Shelf};
//! let catalogue = Catalogue::builtin();
//! let mut shelf = Shelf::empty();
//! let spot = shelf.place(&catalogue, ObjectClass::SugarBox, Level::Middle, Face::Right).unwrap();
//! println!("the sugar box goes to {:?}", spot.translation);
//! ```
#![warn(missing_docs)]

pub mod catalogue;
mod error;
pub mod instruction;
pub mod layout;
pub mod mesh;
mod placed;
pub mod raycast;
mod realism;
pub mod render;
pub mod seed;
pub mod sensor;
pub mod shelf;
pub mod sim;

pub use catalogue::{Catalogue, Colour, ObjectClass, ObjectModel};
pub use error::WorldError;
pub use placed::{PlacedObject, pose_json};
pub use realism::Realism;
pub use render::{RgbdFrame, RgbdFrameMut, SceneRenderer};
pub use shelf::{Face, Level, Shelf};
pub use sim::Simulation;
