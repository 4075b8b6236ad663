//! Reorientation episodes: plan with a [`Planner`], execute in physics with the Panda, measure.
//!
//! - [`run_episode`]: one task of a scene, start to finish, with an [`Outcome`], in the
//!   [`Regime`] asked for.
//! - [`belief`]: what the robot knows ([`Belief`]), from perception or, for the oracle, truth.
//! - [`port`]: the world the robot acts in ([`WorldPort`]; [`SimWorld`] in this process).
//! - [`Planner`]: where to put the object down in between ([`RandomPlanner`], [`SearchPlanner`]).
//! - [`motion`]: pick, put-down and shelf-insertion plans (IK + RRT-Connect).
//! - [`execute`]: the arm as kinematic bodies in rapier, suction, settling.
//! - [`label`]: M1/M2 training labels for reorientation candidates.
//! - [`metrics`]: ReorientBot's nearest-neighbour AUC and the facing error.
#![warn(missing_docs)]

pub mod belief;
pub mod candidates;
pub mod execute;
pub mod failure;
pub mod label;
pub mod metrics;
pub mod motion;
pub mod planner;
pub mod port;
mod run;
pub mod scene_world;

pub use belief::{Belief, Regime};
pub use failure::Failure;
pub use planner::{
    GivenPlanner, PLANNERS, PlanContext, Planner, RandomPlanner, SearchPlanner, StageTimes, UnknownPlanner,
    planner_by_name,
};
pub use port::{Judgement, SimWorld, Truth, WorldPort};
pub use run::{EpisodeError, MAX_REORIENTATIONS, Observer, Outcome, Robot, run_episode};
