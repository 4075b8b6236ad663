//! The committed models come from clean training runs (one `reorient-train all`, ReorientBot's
//! networks by `reorient-train reorientbot`) of this history, on the data set the current
//! `reorient datagen` produces.

use std::path::Path;
use std::process::Command;

use models::{Manifest, sha256_hex};

fn manifest() -> Manifest {
    Manifest::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("models")).expect("models/manifest.toml")
}

fn dataset_field<'a>(m: &'a Manifest, key: &str) -> &'a toml::Value {
    m.dataset.get(key).unwrap_or_else(|| panic!("{}: [dataset] has no {key}", m.path.display()))
}

#[test]
fn the_models_name_a_clean_commit_of_this_history() {
    let m = manifest();
    assert_eq!(m.provenance_problem(), None);
    for commit in m.training_commits() {
        let ancestor = Command::new("git")
            .args(["merge-base", "--is-ancestor", commit, "HEAD"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status()
            .expect("git");
        assert!(ancestor.success(), "training_commit {commit} is not in this checkout's history");
    }
}

#[test]
fn the_current_generator_reproduces_the_models_first_shard() {
    let m = manifest();
    let int = |key: &str| {
        dataset_field(&m, key).as_integer().unwrap_or_else(|| panic!("[dataset] {key}")).to_string()
    };
    let shard = dataset_field(&m, "first_shard").as_str().expect("[dataset] first_shard");
    let expected = dataset_field(&m, "first_shard_sha256").as_str().expect("[dataset] first_shard_sha256");
    let dir = tempfile::tempdir().unwrap();
    // The first shard's scenes alone: a shard's content does not depend on how many follow it.
    let scenes = datagen::SHARD_SCENES.to_string();
    let named = m.dataset.get("world").map(|w| w.as_str().expect("[dataset] world is a string"));
    let world = world::Realism::of_metadata(named).expect("[dataset] world");
    let out = Command::new(env!("CARGO_BIN_EXE_reorient"))
        .args(["datagen", "--scenes", &scenes, "--seed-base", &int("seed_base"), "--world", world.name()])
        .args(["--candidates", &int("candidates_per_scene"), "--execute-every", &int("execute_every")])
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("reorient datagen");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(dir.path().join(shard)).expect("the first shard");
    assert_eq!(
        sha256_hex(&bytes),
        expected,
        "{shard} no longer regenerates bit for bit: the models were trained on data the current \
         generator does not produce; retrain them (models/README.md, \"Reproducing\")"
    );
}
