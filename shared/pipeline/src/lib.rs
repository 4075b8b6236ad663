//! The process graph's stages as library code, callable and testable without any transport
//! (the processes under `processes/` subscribe, call these and publish).
//!
//! - [`camera`]: a scene rendered straight into a frame message, its prompt and truth.
//! - [`stages`]: the work of perception, grasp, sampler and executor on wire messages.
//! - [`robot`]: the executor's belief from the wire and the world behind the bus.
//! - [`simulator`]: the world process's scene in physics, its answers and the outcome.
//! - [`convert`]: wire types to library types and back, every field checked.
//! - [`join`]: gathering an episode's messages from several topics.
//! - [`local`]: the stages run in one process in the graph's order (`reorient episode`, `eval`).
//! - [`clock`]: the shared monotonic clock of the headers.
//!
//! Main items, one per process: [`stages::Perception`], [`stages::grasp_set`] (a function),
//! [`stages::Sampler`] and [`stages::Executor`].

pub mod camera;
pub mod clock;
pub mod convert;
pub mod join;
pub mod local;
pub mod robot;
pub mod simulator;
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
