//! `models/manifest.toml`, written by `reorient-train manifest`.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};

use crate::ModelError;

/// The manifest schema this code reads.
pub const MANIFEST_SCHEMA: u32 = 1;

/// One input or output: name, shape (-1 = any size), element type.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct TensorSpec {
    pub name: String,
    pub shape: Vec<i64>,
    pub dtype: String,
}

/// One ONNX file.
#[derive(Debug, Clone, Deserialize)]
pub struct ModelEntry {
    pub name: String,
    pub file: String,
    pub sha256: String,
    pub bytes: u64,
    pub metadata: String,
    #[serde(default)]
    pub command: Option<String>,
    /// The commit that trained it, where it was trained alone (not by `reorient-train all`).
    #[serde(default)]
    pub training_commit: Option<String>,
    pub inputs: Vec<TensorSpec>,
    pub outputs: Vec<TensorSpec>,
}

#[derive(Debug, Deserialize)]
struct Document {
    schema: u32,
    training_commit: String,
    #[serde(default)]
    dataset: Option<toml::Table>,
    model: Vec<ModelEntry>,
    #[serde(default)]
    metrics: Option<toml::Table>,
}

/// The parsed manifest and the directory its files live in.
#[derive(Debug)]
pub struct Manifest {
    pub dir: PathBuf,
    pub path: PathBuf,
    pub training_commit: String,
    pub dataset: toml::Table,
    pub models: Vec<ModelEntry>,
    pub metrics: toml::Table,
}

impl Manifest {
    /// Reads `dir/manifest.toml`. Syntax errors name the line and column.
    pub fn load(dir: &Path) -> Result<Self, ModelError> {
        let path = dir.join("manifest.toml");
        let text =
            std::fs::read_to_string(&path).map_err(|error| ModelError::Io { path: path.clone(), error })?;
        Self::parse(dir, &path, &text)
    }

    fn parse(dir: &Path, path: &Path, text: &str) -> Result<Self, ModelError> {
        let err = |message: String| ModelError::Manifest { path: path.to_path_buf(), message };
        let doc: Document = toml::from_str(text).map_err(|e| err(e.to_string().trim_end().to_string()))?;
        if doc.schema != MANIFEST_SCHEMA {
            return Err(err(format!("schema {} (this build reads schema {MANIFEST_SCHEMA})", doc.schema)));
        }
        for (i, m) in doc.model.iter().enumerate() {
            if doc.model[..i].iter().any(|o| o.name == m.name) {
                return Err(err(format!("model {:?} listed twice", m.name)));
            }
        }
        Ok(Manifest {
            dir: dir.to_path_buf(),
            path: path.to_path_buf(),
            training_commit: doc.training_commit,
            dataset: doc.dataset.unwrap_or_default(),
            models: doc.model,
            metrics: doc.metrics.unwrap_or_default(),
        })
    }

    /// The entry called `name`.
    pub fn entry(&self, name: &str) -> Result<&ModelEntry, ModelError> {
        self.models.iter().find(|m| m.name == name).ok_or_else(|| ModelError::Manifest {
            path: self.path.clone(),
            message: format!(
                "no model {name:?} (listed: {})",
                self.models.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        })
    }

    /// The file of `entry`, checked to exist and to have the manifest's size and hash.
    pub fn verified_file(&self, entry: &ModelEntry) -> Result<PathBuf, ModelError> {
        let path = self.dir.join(&entry.file);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(ModelError::FileMissing {
                    path,
                    manifest: self.path.clone(),
                    name: entry.name.clone(),
                });
            }
            Err(error) => return Err(ModelError::Io { path, error }),
        };
        let actual = sha256_hex(&bytes);
        if actual != entry.sha256 || bytes.len() as u64 != entry.bytes {
            return Err(ModelError::HashMismatch { path, expected: entry.sha256.clone(), actual });
        }
        Ok(path)
    }

    /// What identifies these models: SHA-256 over the manifest (which holds every ONNX file's
    /// SHA-256) and the model cards it names (which hold the sampler's defaults), each file by
    /// name, length and bytes, as `sha256:<hex>`.
    pub fn fingerprint(&self) -> Result<String, ModelError> {
        let mut cards: Vec<&str> = self.models.iter().map(|m| m.metadata.as_str()).collect();
        cards.sort_unstable();
        cards.dedup();
        let mut hasher = Sha256::new();
        for path in std::iter::once(self.path.clone()).chain(cards.iter().map(|c| self.dir.join(c))) {
            let bytes = std::fs::read(&path).map_err(|error| ModelError::Io { path: path.clone(), error })?;
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            hasher.update(name.as_bytes());
            hasher.update((bytes.len() as u64).to_le_bytes());
            hasher.update(&bytes);
        }
        Ok(format!("sha256:{}", hex(&hasher.finalize())))
    }

    /// Metadata JSON of a model (e.g. `diffusion.json`), read from the manifest's directory.
    pub fn metadata(&self, entry: &ModelEntry) -> Result<serde_json::Value, ModelError> {
        let path = self.dir.join(&entry.metadata);
        let text =
            std::fs::read_to_string(&path).map_err(|error| ModelError::Io { path: path.clone(), error })?;
        serde_json::from_str(&text).map_err(|e| ModelError::Manifest { path, message: e.to_string() })
    }
}

impl Manifest {
    /// Why the models do not come from clean, documented training runs, if they do not: the
    /// training commit must be a full commit id of a clean tree (no `-dirty`), and every model
    /// must come from the one `reorient-train all` run or name the clean commit that trained it
    /// alone (ReorientBot's networks, `reorient-train reorientbot`).
    pub fn provenance_problem(&self) -> Option<String> {
        let unclean = |c: &str| {
            if c.ends_with("-dirty") {
                Some(format!("training_commit {c:?} had uncommitted changes: retrain from a clean commit"))
            } else if c.len() != 40 || !c.bytes().all(|b| b.is_ascii_hexdigit()) {
                Some(format!("training_commit {c:?} is not a full commit id"))
            } else {
                None
            }
        };
        let at = |why: String| format!("{}: {why}", self.path.display());
        if let Some(why) = unclean(&self.training_commit) {
            return Some(at(why));
        }
        for m in self.models.iter().filter(|m| m.name != "text_encoder") {
            if m.command.as_deref().is_some_and(|c| c.starts_with("reorient-train all")) {
                continue;
            }
            match &m.training_commit {
                Some(c) => {
                    if let Some(why) = unclean(c) {
                        return Some(at(format!("model {:?}: {why}", m.name)));
                    }
                }
                None => {
                    return Some(at(format!(
                        "model {:?} was trained by {:?}, not by the one `reorient-train all` run, and names no commit of its own",
                        m.name,
                        m.command.as_deref().unwrap_or("no recorded command")
                    )));
                }
            }
        }
        None
    }

    /// Every commit the models name: the manifest's and those of models trained alone.
    pub fn training_commits(&self) -> Vec<&str> {
        let mut all = vec![self.training_commit.as_str()];
        for c in self.models.iter().filter_map(|m| m.training_commit.as_deref()) {
            if !all.contains(&c) {
                all.push(c);
            }
        }
        all
    }
}

/// SHA-256 of `bytes` as lowercase hex, as the manifest writes it.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
schema = 1
training_commit = "abc"
[[model]]
name = "m1"
file = "m1.onnx"
sha256 = "00"
bytes = 1
metadata = "m1.json"
inputs = [{ name = "q", shape = [40, 7], dtype = "float32" }]
outputs = [{ name = "score", shape = [-1], dtype = "float32" }]
"#;

    #[test]
    fn provenance_needs_a_clean_full_commit_and_one_training_run() {
        let with = |commit: &str, command: &str| {
            let text = GOOD
                .replace("\"abc\"", &format!("{commit:?}"))
                .replace("metadata = \"m1.json\"", &format!("metadata = \"m1.json\"\ncommand = {command:?}"));
            Manifest::parse(Path::new("."), Path::new("manifest.toml"), &text).expect("parses")
        };
        let clean = "0123456789abcdef0123456789abcdef01234567";
        assert_eq!(with(clean, "reorient-train all --data DATA --out models/").provenance_problem(), None);
        let dirty =
            with(&format!("{clean}-dirty"), "reorient-train all").provenance_problem().expect("dirty");
        assert!(dirty.contains("-dirty") && dirty.contains("clean commit"), "{dirty}");
        let short = with("abc", "reorient-train all").provenance_problem().expect("short");
        assert!(short.contains("not a full commit id"), "{short}");
        let piecemeal =
            with(clean, "reorient-train feasibility --models m1").provenance_problem().expect("one model");
        assert!(piecemeal.contains("\"m1\"") && piecemeal.contains("feasibility"), "{piecemeal}");
        // Trained alone, naming its own clean commit: accepted, and its commit listed.
        let own = "fedcba9876543210fedcba9876543210fedcba98";
        let alone = |commit: &str| {
            let text = GOOD.replace("\"abc\"", &format!("{clean:?}")).replace(
                "metadata = \"m1.json\"",
                &format!("metadata = \"m1.json\"\ncommand = \"reorient-train reorientbot\"\ntraining_commit = {commit:?}"),
            );
            Manifest::parse(Path::new("."), Path::new("manifest.toml"), &text).expect("parses")
        };
        assert_eq!(alone(own).provenance_problem(), None);
        assert_eq!(alone(own).training_commits(), vec![clean, own]);
        let dirty_own = alone(&format!("{own}-dirty")).provenance_problem().expect("its own commit dirty");
        assert!(dirty_own.contains("\"m1\"") && dirty_own.contains("-dirty"), "{dirty_own}");
    }

    #[test]
    fn parses_and_finds_entries() {
        let m = Manifest::parse(Path::new("."), Path::new("manifest.toml"), GOOD).expect("parses");
        let e = m.entry("m1").expect("listed");
        assert_eq!(e.inputs[0].shape, vec![40, 7]);
        assert_eq!(e.outputs[0].shape, vec![-1]);
        let err = m.entry("m3").expect_err("not listed").to_string();
        assert!(err.contains("no model \"m3\"") && err.contains("m1"), "{err}");
    }

    #[test]
    fn syntax_errors_name_the_line() {
        let bad = GOOD.replace("bytes = 1", "bytes = one");
        let err =
            Manifest::parse(Path::new("."), Path::new("manifest.toml"), &bad).expect_err("bad").to_string();
        assert!(err.contains("manifest.toml") && err.contains("line 8"), "{err}");
    }

    #[test]
    fn wrong_schema_and_duplicates_are_errors() {
        let v2 = GOOD.replace("schema = 1", "schema = 2");
        let err = Manifest::parse(Path::new("."), Path::new("m.toml"), &v2).expect_err("schema").to_string();
        assert!(err.contains("schema 2"), "{err}");
        let dup = format!("{GOOD}{}", &GOOD[GOOD.find("[[model]]").unwrap_or(0)..]);
        let err = Manifest::parse(Path::new("."), Path::new("m.toml"), &dup).expect_err("dup").to_string();
        assert!(err.contains("listed twice"), "{err}");
    }

    #[test]
    fn missing_file_and_hash_mismatch() {
        let dir = std::env::temp_dir().join(format!("reorient-manifest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp dir");
        let m = Manifest::parse(&dir, &dir.join("manifest.toml"), GOOD).expect("parses");
        let e = m.entry("m1").expect("listed");
        let err = m.verified_file(e).expect_err("missing").to_string();
        assert!(err.contains("m1.onnx: missing"), "{err}");
        std::fs::write(dir.join("m1.onnx"), b"x").expect("write");
        let err = m.verified_file(e).expect_err("hash").to_string();
        assert!(err.contains("sha256") && err.contains("does not match"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
