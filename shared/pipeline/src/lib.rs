//! The robot's stages of the process graph as library code, callable and testable without any
//! transport (the processes under `processes/` subscribe, call these and publish).
//!
//! - [`stages`]: the work of perception, grasp and the sampler on wire messages.
//! - [`robot`]: the executor's belief from the wire and the world behind the bus.
//! - [`convert`]: wire types to library types and back, every field checked.
//! - [`join`]: gathering an episode's messages from several topics.
//! - [`clock`]: the shared monotonic clock of the headers.
//!
//! Main items, one per process: [`stages::Perception`], [`stages::grasp_set`] (a function),
//! [`stages::Sampler`] and [`robot::act`]. Nothing here reads the scene's truth: the world's
//! stages (camera, simulator, oracle, the in-process graph) are in `simworld`.

pub mod clock;
pub mod convert;
pub mod join;
pub mod robot;
pub mod stages;

/// Why a stage could not do its work on a message.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("{field}: {problem}")]
    Field { field: &'static str, problem: String },
    #[error(transparent)]
    Msg(#[from] msgs::MsgError),
    #[error(transparent)]
    Planner(#[from] planner::PlannerError),
    #[error(transparent)]
    World(#[from] world::WorldError),
    #[error(transparent)]
    Episode(#[from] episode::EpisodeError),
    #[error("{0}")]
    Stage(String),
}
