//! The world crate's one error type.

use std::path::PathBuf;

use crate::catalogue::ObjectClass;
use crate::mesh::MeshError;
use crate::shelf::{Face, Level};

/// Everything that can go wrong building, simulating or rendering the world.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WorldError {
    /// An object name that is not in the catalogue.
    #[error("unknown object {name:?}; known objects: {known}")]
    UnknownObject {
        /// The name as given.
        name: String,
        /// Comma-separated list of the catalogue's ids.
        known: String,
    },
    /// The `--ycb-dir` folder cannot be read.
    #[error("cannot read the YCB directory {path}: {source}")]
    YcbDir {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A YCB directory that holds none of the catalogue's objects.
    #[error("the YCB directory {path} holds no <id>_<name>/textured_simple.obj for any of: {known}")]
    YcbDirEmpty {
        /// The folder.
        path: PathBuf,
        /// The ids looked for.
        known: String,
    },
    /// A mesh file that cannot be loaded or decomposed.
    #[error("object {class}: {source}")]
    Mesh {
        /// The object the mesh was for.
        class: ObjectClass,
        /// What went wrong.
        source: MeshError,
    },
    /// A task index beyond the scene's task list.
    #[error("task index {index} is out of range: scene {seed} has {count} tasks (0..{count})")]
    TaskIndex {
        /// Requested index.
        index: usize,
        /// Tasks the scene has.
        count: usize,
        /// Scene seed.
        seed: u64,
    },
    /// No collision-free spot in the compartment.
    #[error("no collision-free placement for {class} on the {level} shelf facing {face}")]
    NoPlacement {
        /// Object to place.
        class: ObjectClass,
        /// Compartment.
        level: Level,
        /// Facing.
        face: Face,
    },
    /// Every pile attempt for this seed failed to settle or lacked a visible, unambiguous target.
    #[error(
        "scene {seed}: none of {attempts} piles settled with a target object at least 95% visible and unique by name"
    )]
    NoUsablePile {
        /// Scene seed.
        seed: u64,
        /// Piles tried.
        attempts: u32,
    },
    /// A caller-provided image buffer of the wrong size.
    #[error("{buffer} buffer holds {got} elements, the camera needs {expected}")]
    BufferSize {
        /// Which buffer.
        buffer: &'static str,
        /// Its length.
        got: usize,
        /// Required length.
        expected: usize,
    },
    /// A pose that is not finite.
    #[error("{what} has a non-finite pose")]
    NonFinitePose {
        /// Which body.
        what: String,
    },
    /// What only the oracle regime may ask of the world, asked in the belief regime.
    #[error(
        "{what} is the oracle's to ask for: a robot acting on its belief gets neither the truth nor a reset"
    )]
    OracleOnly {
        /// What was asked for.
        what: &'static str,
    },
    /// A body handle that does not belong to this simulation (or was removed).
    #[error("body {0:?} is not in the simulation")]
    NoSuchBody(crate::sim::BodyId),
    /// A heightmap or camera problem.
    #[error(transparent)]
    Vision(#[from] vision::VisionError),
    /// Writing an image failed.
    #[error("cannot write {path}: {message}")]
    Image {
        /// Destination.
        path: PathBuf,
        /// Why.
        message: String,
    },
}
