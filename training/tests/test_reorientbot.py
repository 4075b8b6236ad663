"""ReorientBot's networks: its labels read, its encoder's shape, training, and the pairs graphs
(every grasp with every pose) equal to the network row by row, through ONNX Runtime."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from reorient_train.data import open_dataset
from reorient_train.feasibility import TrainConfig
from reorient_train.reorientbot import (MODELS, Tensors, _Pairs, check_onnx, example_inputs, export_onnx,
                                        export_paths, new_net, pairs_reference, train, write_model_json)


def _quiet(_msg):
    pass


def test_labels_are_read_and_ordered(tiny_dir):
    ds = open_dataset(tiny_dir)
    c = ds.candidates
    for k in ("rb_pickable", "rb_graspable", "rb_placable", "rb_reorientable", "rb_length"):
        assert len(c[k]) == ds.num_candidates, k
    reorientable = c["rb_reorientable"].astype(bool)
    # A whole plan needs both holds, and only a whole plan has a length.
    assert np.all(c["rb_graspable"][reorientable] == 1) and np.all(c["rb_placable"][reorientable] == 1)
    assert np.array_equal(np.isfinite(c["rb_length"]), reorientable)


def test_encoder_is_reorientbots_six_convolutions_to_64():
    net = new_net("rb_reorientable")
    convs = [m for m in net.cnn if isinstance(m, torch.nn.Conv2d)]
    pools = [m for m in net.cnn if isinstance(m, torch.nn.MaxPool2d)]
    assert [c.out_channels for c in convs] == [4, 8, 16, 24, 32, 64] and len(pools) == 5
    assert net.encode(torch.zeros(2, 1, 128, 128)).shape == (2, 64)
    assert net.heads.out_features == 3 and net.length is not None
    assert new_net("rb_pickable").heads.out_features == 1 and new_net("rb_pickable").length is None


@pytest.mark.parametrize("model", list(MODELS))
def test_pairs_equal_the_network_row_by_row(model):
    torch.manual_seed(3)
    net = new_net(model).eval()
    hm, cls, pose, grasp, q = example_inputs(4, 9)
    with torch.no_grad():
        feat = net.encode(hm)
        got = _Pairs(net)(feat, cls, pose, grasp, q)
        want = pairs_reference(net, feat, cls, pose, grasp, q)
    got = got if isinstance(got, tuple) else (got,)
    assert [g.shape for g in got] == [w.shape for w in want]
    for g, w in zip(got, want):
        torch.testing.assert_close(g, w, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("model", list(MODELS))
def test_training_and_export(tiny_dir, tmp_path, model):
    ds = open_dataset(tiny_dir)
    cfg = TrainConfig(epochs=2, batch_size=4, seed=0)
    net, metrics, epoch, history, seconds, n_train, n_val = train(ds, model, cfg, log=_quiet)
    assert len(history) == 2 and 1 <= epoch <= 2 and n_train + n_val == ds.num_candidates
    assert 0.0 <= metrics["f1"] <= 1.0 and np.isfinite(metrics["loss"])
    export_onnx(net, tmp_path, model)
    paths = export_paths(tmp_path, model)
    assert paths["encoder"].is_file() and paths["pairs"].is_file()
    t = Tensors(ds, model)
    check = check_onnx(net, tmp_path, model, t, 0, np.arange(ds.num_candidates))
    assert all(v < 1e-4 for v in check.values()), check
    doc = write_model_json(tmp_path / f"{model}.json", model, ds.classes, metrics, epoch, seconds, n_train,
                           n_val, cfg, check)
    assert json.loads((tmp_path / f"{model}.json").read_text())["graphs"] == doc["graphs"]
    assert set(doc["graphs"]) == {paths["encoder"].name, paths["pairs"].name}


def test_training_is_deterministic(tiny_dir):
    ds = open_dataset(tiny_dir)
    cfg = TrainConfig(epochs=1, batch_size=4, seed=5)
    a = train(ds, "rb_pickable", cfg, log=_quiet)[0]
    b = train(ds, "rb_pickable", cfg, log=_quiet)[0]
    for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items()):
        assert ka == kb and torch.equal(va, vb), ka
