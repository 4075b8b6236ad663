"""Scene-task network: a few training steps on the tiny data set, ONNX export parity, determinism."""

from __future__ import annotations

import json

import numpy as np
import onnx
import pytest
import torch

from reorient_train.data import open_dataset
from reorient_train.scene_task import (INPUT_NAMES, OUTPUT_NAMES, SceneTaskConfig, _image_batch, check_onnx,
                                       export_onnx, make_image, sentence_embeddings, split_scenes,
                                       train_scene_task, write_metrics_json)


def _quiet(_msg):
    pass


CFG = dict(epochs=3, batch_size=2, seed=0, val_fraction=0.0, holdout_templates=(), max_steps=3)


@pytest.fixture(scope="module")
def tiny(tiny_dir, tmp_path_factory):
    torch.set_num_threads(2)
    ds = open_dataset(tiny_dir)
    out = tmp_path_factory.mktemp("scene_task")
    emb = sentence_embeddings(ds, out, log=_quiet)
    return ds, emb, out


@pytest.fixture(scope="module")
def trained(tiny):
    ds, emb, _ = tiny
    return train_scene_task(ds, emb, SceneTaskConfig(**CFG), log=_quiet)


def test_embeddings_cached(tiny):
    ds, emb, out = tiny
    assert emb.shape == (ds.num_scenes, 384) and emb.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-3)
    assert (out / "text_embeddings.npy").is_file()
    again = sentence_embeddings(ds, out, log=_quiet)
    np.testing.assert_array_equal(again, emb)


def test_make_image(tiny):
    ds, _, _ = tiny
    img = make_image(ds["rgb"][:1], ds["depth"][:1])
    assert img.shape == (1, 4, 240, 320) and img.dtype == np.float32 and np.isfinite(img).all()


def test_split_holds_out_template(tiny):
    ds, _, _ = tiny
    tr, va = split_scenes(ds, 0.1, holdout_templates=())
    assert len(tr) == 1 and len(va) == 1
    assert int(ds["scene_seed"][va[0]]) == int(ds["scene_seed"].max())
    t = int(ds["template"][tr[0]])
    tr2, _ = split_scenes(ds, 0.1, holdout_templates=(t,))
    assert len(tr2) == 0
    # By default, the family the generator names in the sidecars.
    assert ds.held_out_templates and all(s["held_out_templates"] == list(ds.held_out_templates)
                                         for s in ds.sidecars)
    tr3, _ = split_scenes(ds, 0.1)
    assert len(tr3) == (0 if t in ds.held_out_templates else 1)


def test_training_steps_finite(tiny, trained):
    ds, emb, _ = tiny
    assert trained.steps == 3
    for row in trained.history:
        assert np.isfinite(row["loss_total"])
    out = trained.model.eval()(_image_batch(ds, np.array([0])), torch.from_numpy(emb[:1]))
    shapes = [tuple(o.shape) for o in out]
    assert shapes == [(1, 301, 64), (1, 240, 320), (1, 12), (1, 3), (1, 4)]
    assert all(torch.isfinite(o).all() for o in out)


def test_onnx_matches_torch(tiny, trained, tmp_path):
    ds, emb, _ = tiny
    path = tmp_path / "scene_task.onnx"
    example = (_image_batch(ds, np.array([0])), torch.from_numpy(emb[:1]))
    export_onnx(trained.model, path, example)
    assert path.stat().st_size < 5_000_000
    m = onnx.load(str(path))
    assert [i.name for i in m.graph.input] == INPUT_NAMES
    assert [o.name for o in m.graph.output] == OUTPUT_NAMES
    check = check_onnx(trained.model, path, example)
    assert max(check.values()) < 1e-4, check
    doc = write_metrics_json(tmp_path / "scene_task.json", trained, ds.classes, SceneTaskConfig(**CFG), check)
    assert json.loads((tmp_path / "scene_task.json").read_text())["outputs"][0]["shape"] == [1, 301, 64]
    assert doc["pretrained_image_weights"] is False


def test_same_seed_same_weights(tiny, trained):
    ds, emb, _ = tiny
    again = train_scene_task(ds, emb, SceneTaskConfig(**CFG), log=_quiet)
    a, b = trained.model.state_dict(), again.model.state_dict()
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_cli_scene_task(tiny_dir, tmp_path):
    from reorient_train.cli import main

    out = tmp_path / "out"
    assert main(["scene-task", "--data", str(tiny_dir), "--out", str(out), "--epochs", "1",
                 "--batch-size", "2", "--holdout-templates", "none"]) == 0
    doc = json.loads((out / "scene_task.json").read_text())
    assert doc["n_train"] == 1 and doc["n_val"] == 1
    assert max(doc["onnx_check_max_abs_diff"].values()) < 1e-4
    assert set(doc["validation"]["all"]) >= {"class_accuracy", "mask_pixel_error", "level_accuracy",
                                             "face_accuracy", "height_error_m", "yaw_error_rad"}
    assert (out / "scene_task.onnx").is_file() and (out / "text_embeddings.npy").is_file()
