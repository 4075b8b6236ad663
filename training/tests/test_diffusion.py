"""Diffusion score network, the reference sampler, `reorient-train all` and the manifest."""

from __future__ import annotations

import json
import shutil
import tomllib

import numpy as np
import pytest
import torch

from reorient_train.data import open_dataset
from reorient_train.diffusion import (INPUT_NAMES, PHI_DIM, PHI_TOKENS, DiffusionConfig, PoseNorm, ScoreNet,
                                      alpha_bar, canonical_quaternion, check_onnx, ddim_timesteps, example_inputs,
                                      export_onnx, pose_data, positives, train_diffusion)
from reorient_train.manifest import sha256_file
from reorient_train.sampler import SamplerConfig, draw_noise, sample

from conftest import REPO_ROOT, datagen


def _quiet(_msg):
    pass


@pytest.fixture(scope="session")
def small_dir(tmp_path_factory):
    """4 scenes x 16 candidates from seed 0: scenes 2 (training) and 3 (validation) have a
    successful candidate each."""
    return datagen(tmp_path_factory.mktemp("small"), scenes=4, candidates=16)


def _phi(ds, seed=0):
    g = np.random.default_rng(seed)
    return g.standard_normal((ds.num_scenes, PHI_TOKENS, PHI_DIM)).astype(np.float32)


CFG = DiffusionConfig(steps=6, scenes_per_batch=2, rows_per_scene=4, d=32, heads=2, layers=1, eval_every=3)


def test_schedule():
    abar = alpha_bar(200)
    assert abar[0] == 1.0 and len(abar) == 201
    assert np.all(np.diff(abar) < 0) and 0 < abar[-1] < 1e-3
    assert ddim_timesteps(20, 200) == list(range(10, 201, 10))
    assert ddim_timesteps(10, 200)[-1] == 200
    with pytest.raises(ValueError, match="DDIM steps"):
        ddim_timesteps(0)


def test_pose_norm_and_double_cover():
    q = np.array([[0.4, -0.4, 0.1, 0.0, 0.0, 0.6, -0.8], [0.3, -0.5, 0.12, 0.5, 0.5, 0.5, 0.5]])
    norm = PoseNorm.fit(q)
    x = norm.encode(q)
    assert (x[:, 6] >= 0).all()
    # -q is the same rotation: it encodes to the same x
    flipped = q.copy()
    flipped[:, 3:] *= -1
    np.testing.assert_allclose(norm.encode(flipped), x, atol=1e-6)
    back = norm.decode(x.astype(np.float64))
    np.testing.assert_allclose(back[:, :3], q[:, :3], atol=1e-6)
    np.testing.assert_allclose(back[:, 3:], canonical_quaternion(q[:, 3:]), atol=1e-6)


# (pool, pose_tokens): the committed design, the first (unpooled) one, pooled with self-attention
DESIGNS = [(16, 1), (0, 3), (4, 3)]


@pytest.mark.parametrize("pool,tokens", DESIGNS)
def test_unconditional_rows_ignore_phi(pool, tokens):
    torch.manual_seed(0)
    net = ScoreNet(d=32, heads=2, layers=2, pool=pool, pose_tokens=tokens).eval()
    x, t, phi, cond = example_inputs(6)
    with torch.no_grad():
        a = net(x, t, phi, cond)
        b = net(x, t, phi + 1.0, cond)
    unc = cond == 0
    torch.testing.assert_close(a[unc], b[unc], rtol=0, atol=1e-6)
    assert (a[~unc] - b[~unc]).abs().max() > 1e-4


@pytest.mark.parametrize("pool,tokens", DESIGNS)
def test_rows_are_independent(pool, tokens):
    """Each pose attends only to its own tokens and Phi: changing one row changes no other."""
    torch.manual_seed(0)
    net = ScoreNet(d=32, heads=2, layers=2, pool=pool, pose_tokens=tokens).eval()
    x, t, phi, cond = example_inputs(5)
    x2 = x.clone()
    x2[0] += 1.0
    with torch.no_grad():
        a, b = net(x, t, phi, cond), net(x2, t, phi, cond)
    torch.testing.assert_close(a[1:], b[1:], rtol=0, atol=1e-6)
    assert (a[0] - b[0]).abs().max() > 1e-4


@pytest.mark.parametrize("pool,tokens", DESIGNS)
def test_grouped_matches_per_group_forward(pool, tokens):
    torch.manual_seed(0)
    net = ScoreNet(d=32, heads=2, layers=1, pool=pool, pose_tokens=tokens).eval()
    x = torch.randn(2, 3, 7)
    t = torch.tensor([[5.0, 50.0, 150.0], [1.0, 100.0, 200.0]])
    phi = torch.randn(2, PHI_TOKENS, PHI_DIM)
    cond = torch.tensor([[1.0, 0.0, 1.0], [1.0, 1.0, 0.0]])
    with torch.no_grad():
        g = net.grouped(x, t, phi, cond)
        for s in range(2):
            torch.testing.assert_close(g[s], net(x[s], t[s], phi[s:s + 1], cond[s]), rtol=1e-5, atol=1e-6)


def test_pose_tokens_must_be_one_or_three():
    with pytest.raises(ValueError, match="pose_tokens must be 1 or 3, got 2"):
        ScoreNet(d=32, heads=2, layers=1, pose_tokens=2)


@pytest.mark.parametrize("pool,tokens", [(16, 17), (4, 5), (0, 1 + PHI_TOKENS)])
def test_each_pose_attends_to_the_null_token_and_the_pooled_phi(pool, tokens):
    """The context is [null, pool summary tokens] (pool 0: all of Phi), built from Phi alone."""
    torch.manual_seed(0)
    net = ScoreNet(d=32, heads=2, layers=1, pool=pool).eval()
    phi = torch.randn(1, PHI_TOKENS, PHI_DIM)
    with torch.no_grad():
        ctx = net.context(phi)
        other = net.context(phi + 1.0)
    assert ctx.shape == (1, tokens, 32)
    torch.testing.assert_close(ctx[:, 0], other[:, 0], rtol=0, atol=0)   # the null token
    assert (ctx[:, 1:] - other[:, 1:]).abs().max() > 1e-4


@pytest.fixture(scope="module")
def trained(small_dir):
    torch.set_num_threads(2)
    ds = open_dataset(small_dir)
    assert len(positives(ds)) > 0, "the small data set must hold a successful candidate"
    data = pose_data(ds, _phi(ds))
    return ds, data, train_diffusion(data, CFG, log=_quiet)


def test_training_and_onnx_parity(trained, tmp_path):
    import onnx

    ds, data, res = trained
    assert np.isfinite(res.metrics["val_loss"]) and len(res.history) == 2
    path = tmp_path / "diffusion.onnx"
    export_onnx(res.model, path)
    model = onnx.load(str(path))
    assert [i.name for i in model.graph.input] == INPUT_NAMES
    # one graph, any batch: the 2N rows of a CFG step and a single row
    for b in (80, 7, 1):
        assert check_onnx(res.model, path, example_inputs(b, seed=b)) < 1e-4


def test_same_seed_same_weights(trained):
    _, data, res = trained
    again = train_diffusion(data, CFG, log=_quiet)
    for k, v in res.model.state_dict().items():
        torch.testing.assert_close(again.model.state_dict()[k], v, rtol=0, atol=0)
    other = train_diffusion(data, DiffusionConfig(**{**CFG.__dict__, "seed": 1}), log=_quiet)
    assert any(not torch.equal(other.model.state_dict()[k], v) for k, v in res.model.state_dict().items())


# ---------------------------------------------------------------------------------------------
# `all` on the small data set: every model, the manifest, and the reference sampler on its output


@pytest.fixture(scope="module")
def all_out(small_dir, tmp_path_factory):
    from reorient_train.cli import main

    out = tmp_path_factory.mktemp("models")
    for f in ("text_encoder.onnx", "tokenizer.json", "text_encoder.json"):
        shutil.copy(REPO_ROOT / "models" / f, out / f)
    rc = main(["all", "--data", str(small_dir), "--out", str(out), "--epochs", "1", "--scene-task-epochs", "1",
               "--diffusion-steps", "4", "--eval-scenes", "2", "--batch-size", "8"])
    assert rc == 0
    return out


def test_all_writes_every_model_and_the_manifest(all_out):
    names = ["text_encoder", "scene_task", "m1_encoder", "m1", "m1_score", "m2_encoder", "m2", "m2_score", "diffusion",
             "rb_pickable_encoder", "rb_pickable", "rb_reorientable_encoder", "rb_reorientable"]
    manifest = tomllib.loads((all_out / "manifest.toml").read_text())
    assert [m["name"] for m in manifest["model"]] == names
    for m in manifest["model"]:
        path = all_out / m["file"]
        assert path.is_file(), m["file"]
        assert m["sha256"] == sha256_file(path) and m["bytes"] == path.stat().st_size
        assert m["inputs"] and m["outputs"]
    assert manifest["dataset"]["scenes"] == 4 and manifest["dataset"]["candidates"] == 64
    # Each trained model names the data set it came from (the text encoder is not trained).
    for m in manifest["model"]:
        assert m.get("dataset") == (None if m["name"] == "text_encoder" else manifest["dataset"]), m["name"]
    diff = next(m for m in manifest["model"] if m["name"] == "diffusion")
    assert [i["name"] for i in diff["inputs"]] == INPUT_NAMES
    assert diff["inputs"][0]["shape"] == [-1, 7] and diff["inputs"][2]["shape"] == [1, PHI_TOKENS, PHI_DIM]
    meta = json.loads((all_out / "diffusion.json").read_text())
    assert "guided" in meta["sampler"] and "unguided" in meta["sampler"]
    assert (all_out / "fixtures" / "sampler.npz").is_file()


def test_reference_sampler_deterministic_on_fixed_noise(all_out, small_dir):
    from reorient_train.sampler import OnnxModels, request_from_dataset

    ds = open_dataset(small_dir)
    models = OnnxModels(all_out)
    phi = _phi(ds)
    cfg = SamplerConfig(steps=5, samples=12, keep=4, w_c=1.5, w1=2.0, w2=2.0, sigma_g=0.5)
    req = request_from_dataset(ds, phi, 1, cfg.samples)
    x0, z = draw_noise(cfg, 3)
    a = sample(models, req, cfg, x0, z)
    b = sample(models, req, cfg, x0.copy(), z.copy())
    np.testing.assert_array_equal(a.poses, b.poses)
    np.testing.assert_array_equal(a.order, b.order)
    assert a.poses.shape == (12, 7) and len(a.order) == 4
    np.testing.assert_allclose(np.linalg.norm(a.poses[:, 3:], axis=1), 1.0, atol=1e-5)
    assert (a.poses[:, 6] >= 0).all()
    prod = a.m1 * a.m2
    assert np.all(np.diff(prod[a.order]) <= 0)  # ranked best first
    # other noise, other samples; no guidance, other samples
    x1, z1 = draw_noise(cfg, 4)
    assert not np.array_equal(sample(models, req, cfg, x1, z1).poses, a.poses)
    ng = SamplerConfig(**{**cfg.__dict__, "guidance": False})
    assert not np.array_equal(sample(models, req, ng, x0, z).poses, a.poses)
    with pytest.raises(ValueError, match="noise shapes"):
        sample(models, req, cfg, x0[:3], z)


def test_guidance_term_is_the_gradient_of_the_paper_objective(all_out, small_dir):
    """g_k of one step equals -beta * grad_{x_k} sum_i w_i [1 - M_i]^2 by central differences
    (eps~ held fixed, so x0^ moves by dx_k / sqrt(abar))."""
    from reorient_train.sampler import OnnxModels, request_from_dataset

    ds = open_dataset(small_dir)
    models = OnnxModels(all_out)
    req = request_from_dataset(ds, _phi(ds), 1, 40)
    feats = {m: models.feature(m, req.heightmap) for m in ("m1", "m2")}
    w = {"m1": 2.0, "m2": 0.5}
    etas = {"m1": req.eta1, "m2": req.eta2}
    x0 = models.norm.encode(ds.candidates["cand_pose"][:40].astype(np.float64)).astype(np.float64)
    a = 0.5

    def objective(x0v):
        q = models.norm.decode(x0v).astype(np.float32)
        return sum(w[m] * (1 - models.score(m, feats[m], req.class_index, req.object_pose, etas[m], q)
                           .astype(np.float64)) ** 2 for m in ("m1", "m2"))

    acc = np.zeros((40, 7))
    for m in ("m1", "m2"):
        q = models.norm.decode(x0).astype(np.float32)
        s, gq = models.score_and_grad(m, feats[m], req.class_index, req.object_pose, etas[m], q)
        acc += w[m] * 2 * (1 - s)[:, None] * gq * models.norm.dq_dx()
    analytic = acc / np.sqrt(a)  # g / beta
    h = 1e-3
    fd = np.zeros((40, 7))
    for j in range(7):
        d = np.zeros(7)
        d[j] = h
        fd[:, j] = -(objective(x0 + d / np.sqrt(a)) - objective(x0 - d / np.sqrt(a))) / (2 * h)
    scale = max(np.abs(analytic).max(), 1e-6)
    assert np.abs(fd - analytic).max() < 0.05 * scale
