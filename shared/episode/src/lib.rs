//! Reorientation episodes: plan with a [`Planner`], execute in physics with the Panda, measure.
#![warn(missing_docs)]

pub mod candidates;
pub mod metrics;
pub mod scene_world;
