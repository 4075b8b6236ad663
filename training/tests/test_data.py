"""The data-set reader on data written by `reorient datagen`."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from reorient_train.data import FORMAT_VERSION, DatasetError, heightmap_input, open_dataset


def test_shapes_dtypes_values(tiny_dir):
    ds = open_dataset(tiny_dir)
    S, C = 2, 8
    assert ds.num_scenes == S and ds.num_candidates == C
    assert len(ds.classes) == 12 and len(ds.prompts) == S
    expect = {
        "scene_seed": (np.uint64, (S,)), "task_index": (np.int32, (S,)), "target_class": (np.int32, (S,)),
        "level": (np.int32, (S,)), "face": (np.int32, (S,)), "reference": (np.int32, (S,)),
        "template": (np.int32, (S,)), "object_pose": (np.float32, (S, 7)), "placement": (np.float32, (S, 7)),
        "rgb": (np.uint8, (S, 240, 320, 3)), "depth": (np.float32, (S, 240, 320)),
        "mask": (np.uint8, (S, 240, 320)), "heightmap": (np.float32, (S, 128, 128)),
        "intrinsics": (np.float32, (S, 4)), "camera_pose": (np.float32, (S, 7)),
        "cand_scene": (np.int32, (C,)), "cand_pose": (np.float32, (C, 7)), "cand_pick": (np.float32, (C, 6)),
        "cand_place": (np.float32, (C, 6)), "cand_settled": (np.float32, (C, 7)),
        "m1": (np.uint8, (C,)), "m2": (np.uint8, (C,)), "executed": (np.uint8, (C,)),
        "exec_m1": (np.uint8, (C,)), "exec_m2": (np.uint8, (C,)),
    }
    for name, (dtype, shape) in expect.items():
        a = ds[name]
        assert a.dtype == dtype, name
        assert a.shape == shape, name

    assert sorted(ds["scene_seed"].tolist()) == [0, 1]
    assert set(np.unique(ds["mask"]).tolist()) <= {0, 1}
    for flag in ("m1", "m2", "executed", "exec_m1", "exec_m2"):
        assert set(np.unique(ds[flag]).tolist()) <= {0, 1}, flag
    assert not ds["executed"].any()  # --execute-every 0
    assert np.all((ds["cand_scene"] >= 0) & (ds["cand_scene"] < S))
    np.testing.assert_array_equal(np.bincount(ds["cand_scene"], minlength=S), [4, 4])
    assert np.all((ds["target_class"] >= 0) & (ds["target_class"] < 12))
    assert np.all(np.isin(ds["level"], [0, 1, 2])) and np.all(np.isin(ds["face"], [0, 1, 2, 3]))
    for pose in ("object_pose", "placement", "camera_pose", "cand_pose", "cand_settled"):
        norms = np.linalg.norm(ds[pose][:, 3:], axis=1)
        np.testing.assert_allclose(norms, 1.0, atol=1e-4, err_msg=pose)
    for g in ("cand_pick", "cand_place"):
        np.testing.assert_allclose(np.linalg.norm(ds[g][:, 3:], axis=1), 1.0, atol=1e-4, err_msg=g)
    hm = ds["heightmap"]
    assert np.nanmin(hm) >= -1e-3 and np.nanmax(hm) < 2.0
    assert np.all(np.isfinite(ds["depth"]) | np.isnan(ds["depth"]))
    assert np.all(ds["intrinsics"][:, :2] > 0)
    # NaNs survive the reader and are replaced only by the model input function.
    x = heightmap_input(hm)
    assert x.dtype == np.float32 and np.isfinite(x).all()
    np.testing.assert_array_equal(x[~np.isnan(hm)], hm[~np.isnan(hm)])


def _add_second_shard(d):
    """Turn a 1-shard data set into 2 shards by copying shard 0 (same contents, new file)."""
    shutil.copy(d / "shard-00000.npz", d / "shard-00001.npz")
    side = json.loads((d / "shard-00000.json").read_text())
    side["shard"] = 1
    (d / "shard-00001.json").write_text(json.dumps(side))
    index = json.loads((d / "index.json").read_text())
    entry = dict(index["shards"][0], shard=1, file="shard-00001.npz")
    index["shards"].append(entry)
    index["shard_count"] = 2
    (d / "index.json").write_text(json.dumps(index))


def test_concatenates_shards_and_reindexes_cand_scene(tiny_copy):
    one = open_dataset(tiny_copy)
    _add_second_shard(tiny_copy)
    two = open_dataset(tiny_copy)
    assert two.num_scenes == 2 * one.num_scenes and two.num_candidates == 2 * one.num_candidates
    np.testing.assert_array_equal(two["cand_scene"], np.concatenate([one["cand_scene"], one["cand_scene"] + one.num_scenes]))
    # each candidate still points at its own scene's heightmap
    np.testing.assert_array_equal(two["heightmap"][two["cand_scene"][one.num_candidates:]],
                                  one["heightmap"][one["cand_scene"]])
    assert len(two.prompts) == two.num_scenes


def _raises_naming(path, match=None):
    class Ctx:
        def __enter__(self):
            self.cm = pytest.raises(DatasetError, match=match)
            self.info = self.cm.__enter__()
            return self.info

        def __exit__(self, *exc):
            r = self.cm.__exit__(*exc)
            assert str(path) in str(self.info.value), f"{self.info.value!s} does not name {path}"
            return r

    return Ctx()


def test_missing_index(tmp_path):
    with _raises_naming(tmp_path / "index.json", "missing"):
        open_dataset(tmp_path)


def test_missing_shard(tiny_copy):
    (tiny_copy / "shard-00000.npz").unlink()
    with _raises_naming(tiny_copy / "shard-00000.npz", "missing"):
        open_dataset(tiny_copy)


def test_missing_sidecar(tiny_copy):
    (tiny_copy / "shard-00000.json").unlink()
    with _raises_naming(tiny_copy / "shard-00000.json", "missing"):
        open_dataset(tiny_copy)


@pytest.mark.parametrize("keep", [0.5, 0.9, 0.0])
def test_truncated_shard(tiny_copy, keep):
    p = tiny_copy / "shard-00000.npz"
    data = p.read_bytes()
    p.write_bytes(data[: int(len(data) * keep)])
    with _raises_naming(p, "corrupt"):
        open_dataset(tiny_copy)


def test_garbage_shard(tiny_copy):
    p = tiny_copy / "shard-00000.npz"
    p.write_bytes(b"not a zip file at all" * 100)
    with _raises_naming(p, "corrupt"):
        open_dataset(tiny_copy)


def test_sidecar_version_mismatch(tiny_copy):
    p = tiny_copy / "shard-00000.json"
    side = json.loads(p.read_text())
    side["version"] = FORMAT_VERSION + 1
    p.write_text(json.dumps(side))
    with _raises_naming(p, "version"):
        open_dataset(tiny_copy)


def test_sidecar_without_the_held_out_family(tiny_copy):
    p = tiny_copy / "shard-00000.json"
    side = json.loads(p.read_text())
    del side["held_out_templates"]
    p.write_text(json.dumps(side))
    with _raises_naming(p, "held_out_templates"):
        open_dataset(tiny_copy)


def test_index_version_mismatch(tiny_copy):
    p = tiny_copy / "index.json"
    index = json.loads(p.read_text())
    index["version"] = 0
    p.write_text(json.dumps(index))
    with _raises_naming(p, "version"):
        open_dataset(tiny_copy)


def test_count_mismatch(tiny_copy):
    p = tiny_copy / "shard-00000.json"
    side = json.loads(p.read_text())
    side["candidates"] += 1
    p.write_text(json.dumps(side))
    # the index still says the old count: the sidecar disagrees with it
    with _raises_naming(p, "candidates"):
        open_dataset(tiny_copy)
    index = json.loads((tiny_copy / "index.json").read_text())
    index["shards"][0]["candidates"] += 1
    (tiny_copy / "index.json").write_text(json.dumps(index))
    # now index and sidecar agree, but the arrays have fewer rows
    with _raises_naming(tiny_copy / "shard-00000.npz", "sidecar says"):
        open_dataset(tiny_copy)
