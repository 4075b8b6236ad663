//! The simulated world of the reorientation task.
//!
//! - [`Catalogue`]: the twelve YCB objects as compound convex shapes (or V-HACD decompositions
//!   of real YCB meshes), each in a canonical upright frame with its label face along -y.
//! - [`Scene::generate`]: a pile dropped in rapier, the shelf's contents and the tasks, all
//!   determined by one `u64` seed.
//! - [`Shelf`]: three compartments and the grid search for collision-free placements.
//! - [`SceneRenderer`]: the RGB-D camera, ray cast with parry into caller-owned buffers.
//! - [`Simulation`]: rapier with z up: add and remove bodies, suction attachments, settle.
//! - [`render_panel`]: a PNG of the camera frame, depth, segmentation, heightmap and shelf.
//!
//! ```no_run
//! use world::{Catalogue, Scene};
//! let catalogue = Catalogue::builtin();
//! let scene = Scene::generate(&catalogue, 7).unwrap();
//! let task = scene.task(0).unwrap();
//! println!("{}: {} on the {} shelf", task.prompt, task.target_class, task.level);
//! let frame = scene.camera_frame(&catalogue);
//! assert_eq!(frame.depth.len(), 320 * 240);
//! ```
#![warn(missing_docs)]

pub mod catalogue;
mod error;
pub mod layout;
pub mod mesh;
mod panel;
pub mod pile;
pub mod raycast;
pub mod render;
mod scene;
pub mod seed;
pub mod shelf;
pub mod sim;
pub mod task;

pub use catalogue::{Catalogue, Colour, ObjectClass, ObjectModel};
pub use error::WorldError;
pub use panel::{EpisodeDrawing, Image, render_panel};
pub use render::{RgbdFrame, RgbdFrameMut, SceneRenderer};
pub use scene::{PlacedObject, Scene, pose_json};
pub use shelf::{Face, Level, Shelf};
pub use sim::Simulation;
pub use task::{Reference, Task};
