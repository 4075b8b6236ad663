//! What a run asks for: its scene-task settings, the sampler's settings, and `settings.json`,
//! the record that makes a rerun with other settings a refusal instead of a mixed table.

use std::collections::BTreeMap;
use std::path::Path;

use scene::Scene;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use world::{Catalogue, ObjectClass};

use crate::error::{EvalError, Result};
use crate::shard::Shard;

/// One scene-task setting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Setting {
    pub seed: u64,
    pub task: usize,
}

/// `n` settings from scenes `seed_base..`: a task is taken while its target class and its face
/// are both under their even share (ceil(n / 6) per class, ceil(n / 4) per face).
pub fn balanced_settings(catalogue: &Catalogue, seed_base: u64, n: usize) -> Result<Vec<Setting>> {
    let per_class = n.div_ceil(ObjectClass::TARGETS.len());
    let per_face = n.div_ceil(world::Face::ALL.len());
    let mut by_class: BTreeMap<ObjectClass, usize> = BTreeMap::new();
    let mut by_face: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut out = Vec::with_capacity(n);
    let mut seed = seed_base;
    while out.len() < n {
        if seed > seed_base + 100 * n as u64 + 1000 {
            return Err(EvalError::Refused(format!(
                "found only {} of {n} balanced settings in scenes {seed_base}..{seed}",
                out.len()
            )));
        }
        let scene = Scene::generate(catalogue, seed).map_err(EvalError::failed(format!("scene {seed}")))?;
        for (i, t) in scene.tasks.iter().enumerate() {
            let c = by_class.entry(t.target_class).or_default();
            let f = by_face.entry(t.face.name()).or_default();
            if *c < per_class && *f < per_face && out.len() < n {
                *c += 1;
                *f += 1;
                out.push(Setting { seed, task: i });
            }
        }
        seed += 1;
    }
    Ok(out)
}

/// The diffusion sampler's settings a run may override (none: the model card's choice).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SamplerSettings {
    /// DDIM steps K.
    pub steps: usize,
    pub samples: Option<usize>,
    pub keep: Option<usize>,
    pub w_c: Option<f64>,
    /// w_1 = w_2.
    pub w_feas: Option<f64>,
    pub sigma_g: Option<f64>,
}

/// What determines a run's results, as `settings.json` records it. Two runs whose records agree
/// outside `models_dir` and `shard` give the same episodes on one machine.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunSettings {
    /// What the robot knew: `belief` or `oracle`.
    pub regime: String,
    pub planners: Vec<String>,
    pub tasks: usize,
    pub seeds: u64,
    pub seed_base: u64,
    /// Its fields at the top level of `settings.json`.
    #[serde(flatten)]
    pub sampler: SamplerSettings,
    /// Hash of the models' `manifest.toml` (every ONNX file's SHA-256) and the model cards it
    /// names (the sampler's defaults); null when no planner of the run loads models.
    pub models_manifest_hash: Option<String>,
    /// Intra-op threads per ONNX Runtime session (they can change the networks' outputs); null
    /// when no planner of the run loads models.
    pub model_threads: Option<usize>,
    /// Where the models were read from: recorded, not compared (the hash identifies them, and
    /// each machine may hold them elsewhere).
    pub models_dir: String,
    pub shard: Shard,
    /// The phrasings file the tasks were asked in (its name and SHA-256), or null for the
    /// generator's templates.
    pub sentences: Option<String>,
    /// The world the episodes ran in: `realistic` or `ideal`.
    pub world: String,
}

/// Fields of `settings.json` that may differ between runs whose episodes are the same.
pub const NOT_COMPARED: [&str; 1] = ["models_dir"];

impl RunSettings {
    /// The record of a run of `planners` over `tasks` x `seeds` from `seed_base`; the models'
    /// hash is taken when any planner (or the belief regime's perception) loads them.
    #[allow(clippy::too_many_arguments)]
    pub fn of(
        (regime, world): (episode::Regime, world::Realism),
        planners: &[String],
        (tasks, seeds, seed_base): (usize, u64, u64),
        sampler: &SamplerSettings,
        models_dir: &Path,
        model_threads: usize,
        shard: Shard,
        sentences: Option<&Path>,
    ) -> Result<Self> {
        // In the belief regime every planner perceives through the models.
        let learned =
            regime == episode::Regime::Belief || planners.iter().any(|p| planner::Kind::by_name(p).is_some());
        let sentences = sentences
            .map(|p| -> Result<String> {
                let bytes = std::fs::read(p).map_err(EvalError::io("reading", p))?;
                let name =
                    p.file_name().map_or(p.display().to_string(), |n| n.to_string_lossy().into_owned());
                Ok(format!("{name} sha256:{}", models::sha256_hex(&bytes)))
            })
            .transpose()?;
        Ok(RunSettings {
            regime: regime.name().to_string(),
            planners: planners.to_vec(),
            tasks,
            seeds,
            seed_base,
            sampler: sampler.clone(),
            models_manifest_hash: if learned { Some(manifest_hash(models_dir)?) } else { None },
            model_threads: learned.then_some(model_threads),
            models_dir: models_dir.display().to_string(),
            shard,
            sentences,
            world: world.name().to_string(),
        })
    }

    fn to_json(&self) -> Result<Value> {
        serde_json::to_value(self).map_err(EvalError::failed("recording the settings"))
    }
}

/// The models' fingerprint (`models::Manifest::fingerprint`) of `dir`.
pub fn manifest_hash(dir: &Path) -> Result<String> {
    let what = || format!("reading {}", dir.display());
    let manifest = models::Manifest::load(dir).map_err(EvalError::failed(what()))?;
    manifest.fingerprint().map_err(EvalError::failed(what()))
}

/// The fields (dotted inside objects) where JSON objects `a` and `b` differ, each with `a`'s and
/// `b`'s value (`absent` where one lacks it), leaving out the top-level fields in `skip`. On
/// JSON, not [`RunSettings`], so that a file of another version names its extra or missing
/// fields instead of failing to read.
pub fn differences(a: &Value, b: &Value, skip: &[&str]) -> Vec<(String, String, String)> {
    fn walk(path: &str, a: Option<&Value>, b: Option<&Value>, out: &mut Vec<(String, String, String)>) {
        if let (Some(Value::Object(x)), Some(Value::Object(y))) = (a, b) {
            let names: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for n in names {
                let p = if path.is_empty() { n.clone() } else { format!("{path}.{n}") };
                walk(&p, x.get(n), y.get(n), out);
            }
        } else if a != b {
            let show = |v: Option<&Value>| v.map_or_else(|| "absent".to_string(), Value::to_string);
            out.push((path.to_string(), show(a), show(b)));
        }
    }
    let mut out = Vec::new();
    walk("", Some(a), Some(b), &mut out);
    out.retain(|(p, _, _)| !skip.iter().any(|s| p == s || p.starts_with(&format!("{s}."))));
    out
}

/// `dir/settings.json` as JSON, or `None` when there is none.
pub fn read_settings(dir: &Path) -> Result<Option<Value>> {
    let path = dir.join("settings.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => Ok(Some(serde_json::from_str(&text).map_err(|source| EvalError::Json { path, source })?)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(EvalError::io("reading", path)(e)),
    }
}

/// Checks `dir/settings.json` against `record` (refused, naming each differing field, when it
/// differs) and writes it when there is none. `what` says what `record` is, for the message.
pub fn claim_dir(dir: &Path, record: &RunSettings, what: &str) -> Result<()> {
    let path = dir.join("settings.json");
    let mine = record.to_json()?;
    match read_settings(dir)? {
        Some(theirs) => {
            let diff = differences(&theirs, &mine, &NOT_COMPARED);
            if !diff.is_empty() {
                let list: Vec<String> =
                    diff.iter().map(|(f, a, b)| format!("{f}: {a} there, {b} in {what}")).collect();
                return Err(EvalError::Refused(format!(
                    "{} holds episodes of other settings than {what} ({}); use another --out, or the settings recorded there",
                    path.display(),
                    list.join("; ")
                )));
            }
            Ok(())
        }
        None => {
            if dir.join("episodes.jsonl").exists() {
                eprintln!(
                    "eval: {} has episodes.jsonl but no settings.json; its episodes are taken as run with these settings",
                    dir.display()
                );
            }
            let text =
                serde_json::to_string_pretty(&mine).map_err(EvalError::failed("recording the settings"))?;
            std::fs::write(&path, text + "\n").map_err(EvalError::io("writing", &path))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn differences_name_each_field_and_both_values() {
        let a = json!({ "steps": 20, "keep": null, "shard": { "index": 1, "count": 2 }, "models_dir": "x" });
        let b = json!({ "steps": 10, "keep": null, "shard": { "index": 2, "count": 2 }, "models_dir": "y", "new": 1 });
        let d = differences(&a, &b, &["models_dir"]);
        let want = [("new", "absent", "1"), ("shard.index", "1", "2"), ("steps", "20", "10")];
        assert_eq!(d, want.map(|(f, x, y)| (f.to_string(), x.to_string(), y.to_string())));
        assert_eq!(differences(&a, &b, &["models_dir", "shard", "steps", "new"]), []);
    }

    #[test]
    fn the_manifest_hash_follows_the_manifest_and_the_model_cards() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let manifest = "schema = 1\ntraining_commit = \"abc\"\n[[model]]\nname = \"m1\"\nfile = \"m1.onnx\"\n\
                        sha256 = \"00\"\nbytes = 1\nmetadata = \"m1.json\"\ninputs = []\noutputs = []\n";
        let write = |name: &str, text: &str| {
            std::fs::write(dir.path().join(name), text).unwrap_or_else(|e| panic!("{e}"))
        };
        write("manifest.toml", manifest);
        write("m1.json", "{\"keep\": 5}");
        let first = manifest_hash(dir.path()).unwrap_or_else(|e| panic!("{e}"));
        assert!(first.starts_with("sha256:") && first.len() == 7 + 64, "{first}");
        assert_eq!(manifest_hash(dir.path()).ok(), Some(first.clone()));
        write("m1.json", "{\"keep\": 6}");
        let second = manifest_hash(dir.path()).unwrap_or_else(|e| panic!("{e}"));
        assert_ne!(first, second, "a model card changed");
        write("manifest.toml", &manifest.replace("abc", "abd"));
        assert_ne!(manifest_hash(dir.path()).ok(), Some(second), "the manifest changed");
    }
}
