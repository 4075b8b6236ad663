//! The world side of the reorientation task: the simulator and judge, the only side that reads
//! the scene's truth.
//!
//! - [`SimWorld`]: the scene in physics behind the robot's [`episode::WorldPort`]: executes its
//!   plans, renders the frames it asks for, judges the outcome on the true poses ([`judge`]).
//! - [`simulator`]: the world process's stage, [`SimWorld`] answering `motion_plan` requests.
//! - [`camera`]: a scene rendered into a frame message, its prompt and its truth.
//! - [`oracle`]: the oracle regime's executor, planning on the truth (an upper bound).
//! - [`local`]: the graph's stages in one process, robot and world on either side of a direct
//!   link (`reorient episode`, `eval`).
//! - [`run_episode`]: the robot against [`SimWorld`] without the graph's messages (benchmarks,
//!   tests), and [`oracle_belief`].
//! - [`label`]: M1/M2 training labels for reorientation candidates, executed in physics.
//!
//! The robot's crates (`episode`, `pipeline`, `planner` and the processes other than `world`,
//! `camera-replay` and `recorder`) do not depend on this crate or on `scene`; a test of the
//! workspace's dependency graph holds them to it.
#![warn(missing_docs)]

pub mod camera;
pub mod label;
pub mod local;
pub mod oracle;
mod run;
mod sim_world;
pub mod simulator;

pub use run::{oracle_belief, outcome_for_task, run_episode};
pub use sim_world::{SimWorld, judge};
