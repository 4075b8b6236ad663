//! Shards: determinism, resumption, and clear errors for bad files.

use datagen::{DatasetSpec, finished_shard, generate_shard, shard_paths};
use simworld::label::LabelParams;
use world::Catalogue;

fn spec() -> DatasetSpec {
    DatasetSpec {
        scenes: 2,
        seed_base: 40,
        label: LabelParams { candidates: 3, execute_every: 0, realism: world::Realism::Realistic },
    }
}

#[test]
fn shards_are_bit_for_bit_reproducible_and_resumable() {
    let cat = Catalogue::builtin();
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let meta = generate_shard(&cat, a.path(), 0, &spec(), &|| {}).unwrap();
    assert_eq!((meta.scenes, meta.candidates, meta.seeds), (2, 6, [40, 42]));
    generate_shard(&cat, b.path(), 0, &spec(), &|| {}).unwrap();
    let (npz_a, json_a) = shard_paths(a.path(), 0);
    let (npz_b, _) = shard_paths(b.path(), 0);
    assert_eq!(std::fs::read(&npz_a).unwrap(), std::fs::read(&npz_b).unwrap());
    // A finished shard is recognised (and skipped by a rerun); a different seed range is not it.
    assert_eq!(finished_shard(a.path(), 0, &spec()).unwrap().unwrap().candidates, 6);
    let other = DatasetSpec { seed_base: 7, ..spec() };
    assert!(finished_shard(a.path(), 0, &other).unwrap().is_none());
    // The arrays read back with the documented shapes.
    let arrays = dataset::read_npz(&npz_a).unwrap();
    assert_eq!(arrays["rgb"].shape, vec![2, 240, 320, 3]);
    assert_eq!(arrays["heightmap"].shape, vec![2, 128, 128]);
    assert_eq!(arrays["cand_pose"].shape, vec![6, 7]);
    assert_eq!(arrays["m1"].len(), 6);
    let seeds = &arrays["scene_seed"].data;
    assert_eq!(u64::from_le_bytes(seeds[..8].try_into().unwrap()), 40);

    // A truncated archive with a complete sidecar is an error naming the file.
    let bytes = std::fs::read(&npz_a).unwrap();
    std::fs::write(&npz_a, &bytes[..bytes.len() / 3]).unwrap();
    let err = finished_shard(a.path(), 0, &spec()).unwrap_err().to_string();
    assert!(err.contains("shard-00000.npz"), "{err}");
    // A sidecar from another dataset version is refused by name.
    let this_version = format!("\"version\": {}", dataset::DATASET_VERSION);
    let text = std::fs::read_to_string(&json_a).unwrap().replace(&this_version, "\"version\": 99");
    std::fs::write(&json_a, text).unwrap();
    let err = finished_shard(a.path(), 0, &spec()).unwrap_err().to_string();
    assert!(err.contains("shard-00000.json") && err.contains("dataset version 99"), "{err}");
}
