//! The robot's side of a reorientation episode: plan with a [`Planner`] from what it
//! believes, execute through the world, account for the [`Outcome`].
//!
//! This crate does not depend on the scene's truth (the `scene` crate) or the simulator's
//! state: the world behind [`WorldPort`] (`simworld::SimWorld` in one process, the world process
//! over the bus) executes the robot's plans, renders the frames it asks for and judges.
//!
//! - [`Robot`]: one task, start to finish, against a [`WorldPort`], in the [`Regime`] asked for.
//! - [`belief`]: what the robot knows ([`Belief`]), from perception or, for the oracle, truth
//!   handed over by the world side.
//! - [`port`]: the world the robot acts in ([`WorldPort`]).
//! - [`Planner`]: where to put the object down in between ([`RandomPlanner`], [`SearchPlanner`]).
//! - [`motion`]: pick, put-down and shelf-insertion plans (IK + RRT-Connect).
//! - [`execute`]: the arm as kinematic bodies in rapier, suction, settling.
//! - [`metrics`]: ReorientBot's nearest-neighbour AUC and the facing error.
#![warn(missing_docs)]

pub mod belief;
pub mod candidates;
pub mod execute;
pub mod failure;
pub mod metrics;
pub mod motion;
pub mod planner;
pub mod port;
mod run;
pub mod scene_world;

pub use belief::{Belief, Regime, Reobserver};
pub use failure::Failure;
pub use planner::{
    GivenPlanner, PLANNERS, PlanContext, Planner, RandomPlanner, SearchPlanner, StageTimes, UnknownPlanner,
    planner_by_name,
};
pub use port::{Judgement, Logged, Truth, WorldPort};
pub use run::{EpisodeError, MAX_REORIENTATIONS, Observer, Outcome, Robot};
