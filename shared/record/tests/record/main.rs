//! Integration tests of the record crate: one binary, themed modules.

mod common;
mod compare;
mod errors;
mod foxglove;
mod round_trip;
mod scene;
mod scene_set;
mod truncated;
