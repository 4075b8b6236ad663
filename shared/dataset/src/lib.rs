//! Training-data shards that Python reads with numpy alone.
//!
//! A shard is `shard-NNNNN.npz` (a zip of `.npy` arrays, deflated; `numpy.load` opens it) plus
//! `shard-NNNNN.json` (version, seed range, counts, the sentences and class names). A data set
//! directory holds the shards and `index.json`, the list of finished shards (rewritten under the
//! lock `index.lock` by each of the parts that may write one directory side by side). Files are
//! written to a temporary name and renamed, so a shard is either complete or absent, which is
//! what makes a generation run resumable.
//!
//! Main types: [`NpzWriter`] and [`read_npz`] for the arrays ([`Array`], [`Dtype`]),
//! [`ShardMeta`] for the sidecar.
//!
//! ```
//! use dataset::{Array, NpzWriter, read_npz};
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("a.npz");
//! let mut w = NpzWriter::create(&path).unwrap();
//! w.add("x", &Array::f32(vec![2, 2], vec![1.0, 2.0, 3.0, 4.0])).unwrap();
//! w.finish().unwrap();
//! let arrays = read_npz(&path).unwrap();
//! assert_eq!(arrays["x"].shape, vec![2, 2]);
//! ```
#![warn(missing_docs)]

mod npy;
mod shard;

pub use npy::{Array, Dtype, NpzWriter, read_npz};
pub use shard::{DATASET_VERSION, ShardMeta, shard_file_stem};

use std::path::PathBuf;

/// Reading or writing a shard failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// File system error.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a valid (or complete) archive or array.
    #[error("{path}: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A shard written by an incompatible version of the generator.
    #[error("{path}: dataset version {found}, this build reads version {expected}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Version this build writes and reads.
        expected: u32,
    },
    /// An array whose element count does not match its shape.
    #[error("array {name:?}: shape {shape:?} holds {expected} elements, {got} given")]
    Shape {
        /// Array name.
        name: String,
        /// Declared shape.
        shape: Vec<usize>,
        /// Elements the shape calls for.
        expected: usize,
        /// Elements given.
        got: usize,
    },
}
