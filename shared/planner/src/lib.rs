//! The learned planners behind `episode::Planner`, and the perception they start from.
//!
//! - `reorientdiff`: perception -> grasps -> guided diffusion sampling (40 drawn, the best 20
//!   by M1 * M2 kept: the model card's `sampler_defaults`) -> the episode plans the motions of
//!   the ranked poses in order.
//! - `reorientdiff-noguide`: the same sampler without feasibility guidance (the paper's ablation).
//! - `m1m2-grid`: ReorientBot's candidate grid scored with ReorientDiff's M1 and M2, best
//!   first (a ranking, not ReorientBot's two-stage selection with its own models).
//! - `reorientbot`: ReorientBot's own two-stage selection with its own networks
//!   ([`reorientbot`]); it pairs each pose with a pick grasp, which the graph's pose batch
//!   cannot carry, so it runs in one process only (`reorient eval`, `reorient episode`).
//!
//! What the planners see is what a robot sees: the camera frame, the prompt and the shelf map.
//! The prompt is read first ([`grounding`]: which object or relative reference, level and face,
//! in the text encoder's space) and restated as a training template for the network.
//! The target's pile pose comes from the `pose` crate's estimate on the predicted mask, not from
//! the simulator; the robot plans its motions on the same belief (`episode::Belief`).
//!
//! Main types: [`LearnedPlanner`] (one of the four [`Kind`]s, opened from a models
//! directory, behind `episode::Planner` for the planner benchmark and tests; the commands run
//! the same [`Sight`] and [`Ranker`] as the graph's stages, through `simworld::local`); [`Perceiver`] and its answer [`Perceived`] (a target, or the reason there is
//! none); [`Sight`], perception followed by the target's pose estimate (the perception
//! process); [`Ranker`], the feasibility models and the sampler (the sampler process).

pub mod grounding;
mod laps;
mod perception;

pub use laps::Laps;

pub use perception::{MIN_CONFIDENCE, MIN_MASK_PIXELS, Perceived, Perceiver, Unplaced, mask_above};

/// Why perception or a planner could not run (not "no target": that is a result).
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    #[error(transparent)]
    Model(#[from] models::ModelError),
    #[error("{0}")]
    Input(String),
}

mod learned;
pub mod reorientbot;

pub use learned::{
    Claim, Eyes, Kind, LearnedPlanner, M1M2_GRID_BUDGET, MASK_THRESHOLDS, MIN_PRESENT_IOU, Prepared,
    Proposal, REORIENTBOT_BUDGET, RankInput, Ranked, Ranker, SAME_OBJECT_OVERLAP, Seen, Sight, absence,
    belief_of, better_model, by_property, estimate_target, first_owner, first_owner_on_demand, grasps_for,
    mask_overlap, may_share_object,
};
