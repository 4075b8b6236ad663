"""M1 training, ONNX export of score + grad_q, and determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from reorient_train.data import open_dataset
from reorient_train.feasibility import (EXPORT_BATCH, INPUT_NAMES, OUTPUT_NAMES, FeasibilityNet, TrainConfig,
                                        check_onnx, export_onnx, export_paths, full_inputs, head_inputs,
                                        model_tensors, split_by_scene, train_model, write_model_json)


def _quiet(_msg):
    pass


@pytest.fixture(scope="module")
def trained_m1(tiny_dir):
    ds = open_dataset(tiny_dir)
    res = train_model(ds, "m1", TrainConfig(epochs=3, batch_size=4, seed=0), log=_quiet)
    return ds, res


def test_split_by_scene(tiny_dir):
    ds = open_dataset(tiny_dir)
    tr, va = split_by_scene(ds, 0.1)
    assert len(tr) + len(va) == ds.num_candidates and len(va) == 4
    sc = ds["cand_scene"]
    assert set(sc[tr]).isdisjoint(set(sc[va]))
    # validation = the highest scene seed
    assert set(ds["scene_seed"][sc[va]].tolist()) == {1}


def test_forward_indexed_matches_forward(trained_m1):
    ds, res = trained_m1
    t = model_tensors(ds, "m1")
    idx = torch.arange(ds.num_candidates)
    a = res.model(*full_inputs(t, idx))
    uniq, inv = torch.unique(t.scene, return_inverse=True)
    b = res.model.forward_indexed(t.heightmaps[uniq], inv, t.class_onehot[t.scene], t.object_pose[t.scene],
                                  t.grasp, t.q)
    torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


def test_grasp_feature_is_point_and_point_minus_normal():
    net = FeasibilityNet()
    captured = {}
    net.mlp.register_forward_hook(lambda m, inp, out: captured.setdefault("x", inp[0]))
    B = 3
    grasp = torch.tensor([[0.1, 0.2, 0.3, 0.0, 0.0, 1.0]] * B)
    net(torch.zeros(B, 1, 128, 128), torch.zeros(B, 12), torch.zeros(B, 7), grasp, torch.zeros(B, 7))
    g = captured["x"][:, 64 + 12 + 7: 64 + 12 + 7 + 6]
    torch.testing.assert_close(g, torch.tensor([[0.1, 0.2, 0.3, 0.1, 0.2, -0.7]] * B))


def _real_batch(ds, model):
    t = model_tensors(ds, model)
    idx = [i % ds.num_candidates for i in range(EXPORT_BATCH)]
    inputs = list(full_inputs(t, idx))
    # vary q a little so the 40 rows are not just 8 repeated ones
    g = torch.Generator().manual_seed(1)
    inputs[4] = inputs[4] + 0.01 * torch.randn(inputs[4].shape, generator=g)
    return tuple(inputs)


def test_onnx_score_and_grad_match_torch(trained_m1, tmp_path):
    import onnx
    import onnxruntime as ort

    ds, res = trained_m1
    path = tmp_path / "m1.onnx"
    method = export_onnx(res.model, path, log=_quiet)
    assert method == "make_fx(grad_and_value)"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m1.onnx", "m1_encoder.onnx", "m1_score.onnx"]
    assert export_paths(path)["encoder"] == tmp_path / "m1_encoder.onnx"

    def dims(p):
        model = onnx.load(str(p))
        return {v.name: [d.dim_value or d.dim_param for d in v.type.tensor_type.shape.dim]
                for v in [*model.graph.input, *model.graph.output]}

    assert dims(path) == {"feature": [40, 64], "class_onehot": [40, 12], "object_pose": [40, 7],
                          "grasp": [40, 6], "q": [40, 7], "score": [40], "grad_q": [40, 7]}
    assert dims(tmp_path / "m1_encoder.onnx") == {"heightmap": [1, 1, 128, 128], "feature": [1, 64]}
    score_dims = dims(tmp_path / "m1_score.onnx")
    assert all(isinstance(v[0], str) for v in score_dims.values())  # any batch size

    inputs = _real_batch(ds, "m1")
    head = head_inputs(res.model, inputs)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    score_o, grad_o = sess.run(OUTPUT_NAMES, {n: x.numpy() for n, x in zip(INPUT_NAMES, head)})

    q = inputs[4].clone().requires_grad_(True)
    s = torch.sigmoid(res.model(*inputs[:4], q))
    (g,) = torch.autograd.grad(s.sum(), q)
    np.testing.assert_allclose(score_o, s.detach().numpy(), atol=1e-4, rtol=0)
    scale = max(float(g.abs().max()), 1e-6)
    assert float(np.abs(grad_o - g.numpy()).max()) <= 1e-4 * scale + 1e-7
    assert np.abs(grad_o).max() > 0  # the gradient is not trivially zero

    # a per-row gradient: changing one row's q leaves the others' gradients alone
    check = check_onnx(res.model, path, inputs)
    assert check["max_abs_score_diff"] < 1e-4 and check["max_rel_grad_diff"] < 1e-4
    assert check["max_abs_feature_diff"] < 1e-4 and check["max_abs_score_only_diff"] < 1e-4
    # the score-only graph at another batch size
    sess_s = ort.InferenceSession(str(tmp_path / "m1_score.onnx"), providers=["CPUExecutionProvider"])
    (s7,) = sess_s.run(["score"], {n: x[:7].numpy() for n, x in zip(INPUT_NAMES, head)})
    np.testing.assert_allclose(s7, s.detach().numpy()[:7], atol=1e-4, rtol=0)

    meta = write_model_json(tmp_path / "m1.json", "m1", res, ds.classes, method, None, check=check)
    doc = json.loads((tmp_path / "m1.json").read_text())
    assert doc == json.loads(json.dumps(meta))
    assert [i["name"] for i in doc["graphs"]["m1.onnx"]["inputs"]] == INPUT_NAMES and "f1" in doc["validation"]


def test_finite_difference_fallback(trained_m1, tmp_path):
    ds, res = trained_m1
    path = tmp_path / "m1_fd.onnx"
    assert export_onnx(res.model, path, method="finite_differences", log=_quiet) == "finite_differences"
    check = check_onnx(res.model, path, _real_batch(ds, "m1"))
    assert check["max_abs_score_diff"] < 1e-4
    # central differences in float32 (h = 1e-3, ReLU kinks): only a coarse match is possible
    assert check["max_rel_grad_diff"] < 0.2


def _weights_after(ds, seed, steps=3):
    res = train_model(ds, "m1", TrainConfig(epochs=5, batch_size=4, seed=seed, max_steps=steps), log=_quiet)
    return {k: v.clone() for k, v in res.model.state_dict().items()}


def test_same_seed_same_weights(tiny_dir):
    ds = open_dataset(tiny_dir)
    a, b = _weights_after(ds, 0), _weights_after(ds, 0)
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0)
    c = _weights_after(ds, 1)
    assert any(not torch.equal(a[k], c[k]) for k in a)


def test_cli_feasibility_writes_three_graphs(tiny_dir, tmp_path, capsys):
    from reorient_train.cli import main

    out = tmp_path / "models"
    assert main(["feasibility", "--data", str(tiny_dir), "--out", str(out), "--epochs", "1", "--models", "m2"]) == 0
    assert "summary" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["m2.history.json", "m2.json", "m2.onnx", "m2.pt",
                                                     "m2_encoder.onnx", "m2_score.onnx"]


def test_cli_bad_data(tmp_path, capsys):
    from reorient_train.cli import main

    assert main(["feasibility", "--data", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "index.json" in capsys.readouterr().err


@pytest.mark.parametrize("group", [1, 3, 8])
def test_epoch_order_is_a_permutation(group):
    from reorient_train.feasibility import epoch_order

    scene = np.repeat(np.arange(5), 7)
    idx = np.arange(35)[::2]
    order = epoch_order(np.random.default_rng(0), idx, scene, group)
    assert sorted(order.tolist()) == idx.tolist()
    if group > 1:
        # runs of one scene are at most `group` long... and contiguous
        runs = np.split(scene[order], np.flatnonzero(np.diff(scene[order])) + 1)
        assert all(len(r) <= 2 * group for r in runs)  # two adjacent runs of one scene may touch
