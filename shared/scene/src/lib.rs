//! The scene's truth: a pile dropped in rapier, the shelf's contents and the tasks, all from one
//! `u64` seed.
//!
//! Only the world side reads this crate: the simulator and judge (`simworld`), the camera that
//! renders the frame, the recorder and the data generator. The robot's crates do not depend on
//! it; what the robot knows comes from its frames, the catalogue and the shelf map (`world`).
//!
//! - [`Scene::generate`]: the pile ([`pile`]), the shelf's objects and the tasks ([`task`]).
//! - [`Conditions`]: what the realistic world draws per episode and the robot does not know:
//!   the camera's noise and calibration, the physics.
//! - [`render_panel`]: a PNG of the camera frame, depth, segmentation, heightmap and shelf.
//!
//! ```no_run
//! use scene::Scene;
//! use world::Catalogue;
//! let catalogue = Catalogue::builtin();
//! let scene = Scene::generate(&catalogue, 7).unwrap();
//! let task = scene.task(0).unwrap();
//! println!("{}: {} on the {} shelf", task.prompt, task.target_class, task.level);
//! let frame = scene.camera_frame(&catalogue);
//! assert_eq!(frame.depth.len(), 320 * 240);
//! ```
#![warn(missing_docs)]

pub mod conditions;
mod panel;
pub mod pile;
mod scene;
pub mod task;

pub use conditions::Conditions;
pub use panel::{EpisodeDrawing, Image, render_panel};
pub use scene::Scene;
pub use task::{Reference, Task};
