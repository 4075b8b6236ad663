//! Shard metadata: the JSON sidecar of every `.npz` shard.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::DatasetError;

/// Version of the arrays' layout and meaning (what a template index names); a reader refuses
/// other versions.
pub const DATASET_VERSION: u32 = 3;

/// `shard-00007` for shard 7.
pub fn shard_file_stem(index: usize) -> String {
    format!("shard-{index:05}")
}

/// What a shard holds. Nothing in it depends on when, where or beside what it was made, so a
/// data set generated in parts on several machines equals the one-process set byte for byte.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardMeta {
    /// Layout version ([`DATASET_VERSION`]).
    pub version: u32,
    /// Shard index.
    pub shard: usize,
    /// Scene seeds `[first, end)`.
    pub seeds: [u64; 2],
    /// Scenes in the shard.
    pub scenes: usize,
    /// Labelled candidates.
    pub candidates: usize,
    /// Candidates with M1 = 1.
    pub m1_positive: usize,
    /// Candidates with M2 = 1.
    pub m2_positive: usize,
    /// Candidates executed in full.
    pub executed: usize,
    /// Executed candidates whose cheap M1 agreed with execution.
    pub m1_agree: usize,
    /// Executed candidates that reached the regrasp, and whose cheap M2 agreed with execution.
    pub m2_agree: usize,
    /// Executed candidates that reached the regrasp.
    pub m2_compared: usize,
    /// Candidates ReorientBot's labels call pickable (its stage 1).
    pub rb_pickable: usize,
    /// Candidates ReorientBot's labels call reorientable (a whole plan).
    pub rb_reorientable: usize,
    /// The sentence of each scene's task.
    pub prompts: Vec<String>,
    /// Template indices of the family training leaves out (`world::instruction::HELD_OUT`).
    pub held_out_templates: Vec<usize>,
    /// Class names in one-hot order.
    pub classes: Vec<String>,
    /// The world the scenes were observed and labelled in: `realistic` or `ideal`.
    pub world: String,
}

impl ShardMeta {
    /// Reads a sidecar, checking its version.
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })?;
        let meta: ShardMeta = serde_json::from_str(&text).map_err(|e| DatasetError::Corrupt {
            path: path.to_path_buf(),
            message: format!("not a shard sidecar: {e}"),
        })?;
        if meta.version != DATASET_VERSION {
            return Err(DatasetError::Version {
                path: path.to_path_buf(),
                found: meta.version,
                expected: DATASET_VERSION,
            });
        }
        Ok(meta)
    }

    /// Writes the sidecar (temporary name, then rename).
    pub fn write(&self, path: &Path) -> Result<(), DatasetError> {
        let tmp = path.with_extension("json.tmp");
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| DatasetError::Corrupt { path: path.to_path_buf(), message: e.to_string() })?;
        std::fs::write(&tmp, text).map_err(|source| DatasetError::Io { path: tmp.clone(), source })?;
        std::fs::rename(&tmp, path).map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> ShardMeta {
        ShardMeta {
            version: DATASET_VERSION,
            shard: 3,
            seeds: [48, 64],
            scenes: 16,
            candidates: 1024,
            m1_positive: 10,
            m2_positive: 20,
            executed: 64,
            m1_agree: 60,
            m2_agree: 5,
            m2_compared: 6,
            rb_pickable: 30,
            rb_reorientable: 7,
            prompts: vec!["Place the sugar box on the top shelf facing left".into()],
            held_out_templates: vec![18, 19],
            classes: vec!["003_cracker_box".into()],
            world: "realistic".into(),
        }
    }

    #[test]
    fn sidecars_round_trip_and_versions_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("shard-00003.json");
        meta().write(&path).unwrap();
        assert_eq!(ShardMeta::read(&path).unwrap(), meta());
        let old = ShardMeta { version: 0, ..meta() };
        old.write(&path).unwrap();
        let err = ShardMeta::read(&path).unwrap_err().to_string();
        assert!(err.contains("shard-00003.json") && err.contains("dataset version 0"), "{err}");
        std::fs::write(&path, "{").unwrap();
        assert!(ShardMeta::read(&path).unwrap_err().to_string().contains("not a shard sidecar"));
    }
}
