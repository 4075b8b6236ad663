"""ReorientBot-style feasibility networks M1 (pick) and M2 (place).

Architecture (docs/reference.md, section 8): heightmap 1x128x128 -> CNN of 3x3 convolutions (4, 8, 16,
32, 64 channels, each followed by ReLU and a 2x2 max-pool) -> global average pool -> 64-d;
concatenated with the object class one-hot (12), the object pose in the pile (7), the grasp
feature (6) and the candidate pose q (7) -> MLP 128-128-128 -> logit; score = sigmoid(logit).

Grasp convention: the model INPUT `grasp` is the raw data-set row (object-frame grasp point xyz,
outward surface normal xyz), exactly `cand_pick` (M1) or `cand_place` (M2). Inside the network
it becomes ReorientBot's feature: the point and a point one unit along the approach axis, i.e.
`point - normal` (the gripper approaches against the outward normal). Callers (Rust included)
feed the raw 6 numbers.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, asdict
from pathlib import Path

import numpy as np
import torch
from torch import nn
import torch.nn.functional as F

from .data import Dataset, heightmap_input
from .onnx_io import export_checked

NUM_CLASSES = 12
EXPORT_BATCH = 40
FEATURE_DIM = 64
INPUT_NAMES = ["feature", "class_onehot", "object_pose", "grasp", "q"]
OUTPUT_NAMES = ["score", "grad_q"]
ENCODER_INPUTS = ["heightmap"]
ENCODER_OUTPUTS = ["feature"]

# model name -> (grasp array, label array)
MODELS = {
    "m1": ("cand_pick", "m1"),
    "m2": ("cand_place", "m2"),
}


class FeasibilityNet(nn.Module):
    def __init__(self, num_classes: int = NUM_CLASSES, channels=(4, 8, 16, 32, 64), hidden: int = 128):
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 1
        for c in channels:
            layers += [nn.Conv2d(c_in, c, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2)]
            c_in = c
        self.cnn = nn.Sequential(*layers)
        self.num_classes = num_classes
        d = channels[-1] + num_classes + 7 + 6 + 7
        self.mlp = nn.Sequential(
            nn.Linear(d, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, 1),
        )

    def encode(self, heightmap: torch.Tensor) -> torch.Tensor:
        """[N,1,128,128] -> [N,64]."""
        return self.cnn(heightmap).mean(dim=(2, 3))

    def head(self, feat, class_onehot, object_pose, grasp, q) -> torch.Tensor:
        point, normal = grasp[:, :3], grasp[:, 3:]
        g = torch.cat([point, point - normal], dim=1)
        x = torch.cat([feat, class_onehot, object_pose, g, q], dim=1)
        return self.mlp(x).squeeze(1)

    def forward(self, heightmap, class_onehot, object_pose, grasp, q) -> torch.Tensor:
        """Logits [B]; heightmap [B,1,H,W] with NaN already replaced."""
        return self.head(self.encode(heightmap), class_onehot, object_pose, grasp, q)

    def forward_indexed(self, scene_heightmaps, scene_idx, class_onehot, object_pose, grasp, q):
        """Same as forward, but heightmaps are given once per distinct scene (training speed-up)."""
        feat = self.encode(scene_heightmaps)[scene_idx]
        return self.head(feat, class_onehot, object_pose, grasp, q)


# ---------------------------------------------------------------------------------------------
# Data preparation


@dataclass
class Tensors:
    """Per-scene heightmaps plus per-candidate rows of one model's inputs."""

    heightmaps: torch.Tensor  # [S,1,H,W] float32, NaN -> 0
    scene: torch.Tensor  # [C] long, row into heightmaps / per-scene arrays
    class_onehot: torch.Tensor  # [S,12]
    object_pose: torch.Tensor  # [S,7]
    grasp: torch.Tensor  # [C,6]
    q: torch.Tensor  # [C,7]
    label: torch.Tensor  # [C] float32


def model_tensors(ds: Dataset, model: str) -> Tensors:
    grasp_key, label_key = MODELS[model]
    hm = torch.from_numpy(heightmap_input(ds.scenes["heightmap"]))[:, None]
    onehot = F.one_hot(torch.from_numpy(ds.scenes["target_class"].astype(np.int64)), ds.num_classes).float()
    return Tensors(
        heightmaps=hm.contiguous(),
        scene=torch.from_numpy(ds.candidates["cand_scene"].astype(np.int64)),
        class_onehot=onehot,
        object_pose=torch.from_numpy(ds.scenes["object_pose"].copy()),
        grasp=torch.from_numpy(ds.candidates[grasp_key].copy()),
        q=torch.from_numpy(ds.candidates["cand_pose"].copy()),
        label=torch.from_numpy(ds.candidates[label_key].astype(np.float32)),
    )


def split_by_scene(ds: Dataset, val_fraction: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Candidate indices (train, val): the scenes with the highest seeds form the validation set."""
    seeds = ds.scenes["scene_seed"]
    order = np.argsort(seeds, kind="stable")
    n = len(order)
    n_val = max(1, int(round(n * val_fraction))) if n >= 2 else 0
    val_scenes = np.zeros(n, dtype=bool)
    if n_val:
        val_scenes[order[n - n_val:]] = True
    cand_val = val_scenes[ds.candidates["cand_scene"]]
    idx = np.arange(ds.num_candidates)
    return idx[~cand_val], idx[cand_val]


def batch_inputs(t: Tensors, idx: torch.Tensor):
    """Inputs for forward_indexed for candidate rows `idx`."""
    scenes = t.scene[idx]
    uniq, inv = torch.unique(scenes, return_inverse=True)
    return (t.heightmaps[uniq], inv, t.class_onehot[scenes], t.object_pose[scenes], t.grasp[idx], t.q[idx])


def full_inputs(t: Tensors, idx) -> tuple[torch.Tensor, ...]:
    """Per-row inputs for `forward` (and for the exported graph)."""
    idx = torch.as_tensor(idx, dtype=torch.long)
    s = t.scene[idx]
    return (t.heightmaps[s], t.class_onehot[s], t.object_pose[s], t.grasp[idx], t.q[idx])


# ---------------------------------------------------------------------------------------------
# Training


def binary_metrics(logits: torch.Tensor, labels: torch.Tensor) -> dict:
    pred = logits > 0
    y = labels > 0.5
    tp = int((pred & y).sum())
    fp = int((pred & ~y).sum())
    fn = int((~pred & y).sum())
    tn = int((~pred & ~y).sum())
    n = tp + fp + fn + tn
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {
        "n": n, "positives": tp + fn, "tp": tp, "fp": fp, "fn": fn, "tn": tn,
        "accuracy": (tp + tn) / n if n else 0.0,
        "precision": precision, "recall": recall, "f1": f1,
    }


@dataclass
class TrainConfig:
    epochs: int = 20
    batch_size: int = 256
    lr: float = 1e-3
    seed: int = 0
    val_fraction: float = 0.1
    max_steps: int | None = None  # stop after this many optimiser steps in total (tests)
    # Candidates of one scene share a heightmap, and the CNN runs once per distinct scene in a
    # batch. scene_group > 1 shuffles candidates in runs of up to this many from one scene
    # (runs themselves shuffled), so a batch of 256 holds ~256/scene_group scenes: ~that many
    # times less CNN work per step. 1 = plain uniform shuffling.
    scene_group: int = 8
    threads: int = 2


@dataclass
class TrainResult:
    model: FeasibilityNet
    metrics: dict  # validation metrics of the kept checkpoint
    best_epoch: int
    history: list
    seconds: float
    n_train: int
    n_val: int


@torch.no_grad()
def evaluate(net: FeasibilityNet, t: Tensors, idx: np.ndarray, batch: int = 1024) -> tuple[dict, float]:
    net.eval()
    logits = []
    for i in range(0, len(idx), batch):
        b = torch.from_numpy(idx[i:i + batch])
        logits.append(net.forward_indexed(*batch_inputs(t, b)))
    if not logits:
        return binary_metrics(torch.zeros(0), torch.zeros(0)), float("nan")
    lg = torch.cat(logits)
    y = t.label[torch.from_numpy(idx)]
    loss = float(F.binary_cross_entropy_with_logits(lg, y))
    m = binary_metrics(lg, y)
    m["loss"] = loss
    return m, loss


def epoch_order(rng: np.random.Generator, idx: np.ndarray, scene: np.ndarray, group: int) -> np.ndarray:
    """A shuffled order of candidate rows `idx`, in runs of up to `group` rows of one scene."""
    if group <= 1:
        return rng.permutation(idx)
    idx = rng.permutation(idx)
    idx = idx[np.argsort(scene[idx], kind="stable")]  # by scene, shuffled within a scene
    runs = []
    sc = scene[idx]
    bounds = np.flatnonzero(np.diff(sc)) + 1
    for seg in np.split(idx, bounds):
        runs.extend(seg[i:i + group] for i in range(0, len(seg), group))
    order = rng.permutation(len(runs))
    return np.concatenate([runs[i] for i in order]) if runs else idx


def train_model(ds: Dataset, model: str, cfg: TrainConfig, log=print) -> TrainResult:
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    t = model_tensors(ds, model)
    train_idx, val_idx = split_by_scene(ds, cfg.val_fraction)
    eval_idx = val_idx if len(val_idx) else train_idx
    net = FeasibilityNet(num_classes=ds.num_classes)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)

    best_key, best_state, best_metrics, best_epoch = None, None, None, -1
    history = []
    steps = 0
    t0 = time.perf_counter()
    for epoch in range(1, cfg.epochs + 1):
        net.train()
        perm = epoch_order(rng, train_idx, t.scene.numpy(), cfg.scene_group)
        total, count = 0.0, 0
        for i in range(0, len(perm), cfg.batch_size):
            b = torch.from_numpy(perm[i:i + cfg.batch_size])
            logits = net.forward_indexed(*batch_inputs(t, b))
            loss = F.binary_cross_entropy_with_logits(logits, t.label[b])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
            count += len(b)
            steps += 1
            if cfg.max_steps is not None and steps >= cfg.max_steps:
                break
        m, vloss = evaluate(net, t, eval_idx)
        key = (m["f1"], -vloss)
        improved = best_key is None or key > best_key
        if improved:
            best_key, best_metrics, best_epoch = key, m, epoch
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        history.append({"epoch": epoch, "train_loss": total / max(count, 1), **{f"val_{k}": v for k, v in m.items()}})
        log(f"[{model}] epoch {epoch:3d}/{cfg.epochs}  train_loss {total / max(count, 1):.4f}  "
            f"val_loss {vloss:.4f}  acc {m['accuracy']:.3f}  P {m['precision']:.3f}  R {m['recall']:.3f}  "
            f"F1 {m['f1']:.3f}{'  *' if improved else ''}  ({time.perf_counter() - t0:.1f}s)")
        if cfg.max_steps is not None and steps >= cfg.max_steps:
            break
    net.load_state_dict(best_state)
    net.eval()
    return TrainResult(net, best_metrics, best_epoch, history, time.perf_counter() - t0,
                       len(train_idx), len(val_idx))


# ---------------------------------------------------------------------------------------------
# ONNX export: three graphs per model
#
# The heightmap is the same for every candidate of one request, and the CNN is by far the
# largest part of the network, so the export splits it off:
#   <name>_encoder.onnx  heightmap [1,1,128,128] -> feature [1,64]           (once per request)
#   <name>.onnx          (feature, class_onehot, object_pose, grasp, q) -> (score, grad_q)
#                        for a fixed batch of EXPORT_BATCH rows (the sampler's guidance)
#   <name>_score.onnx    the same inputs -> score, any batch size (grid scoring, no gradient)


class Encoder(nn.Module):
    def __init__(self, net: FeasibilityNet):
        super().__init__()
        self.net = net

    def forward(self, heightmap):
        return self.net.encode(heightmap)


class ScoreHead(nn.Module):
    def __init__(self, net: FeasibilityNet):
        super().__init__()
        self.net = net

    def forward(self, feature, class_onehot, object_pose, grasp, q):
        return torch.sigmoid(self.net.head(feature, class_onehot, object_pose, grasp, q))


def score_and_grad_fn(net: FeasibilityNet):
    """(feature, class_onehot, object_pose, grasp, q) -> (score [B], grad_q [B,7]).

    Rows are independent, so the gradient of sum(score) with respect to q is the per-row
    gradient of each row's score.
    """

    def total_score(q, feature, class_onehot, object_pose, grasp):
        s = torch.sigmoid(net.head(feature, class_onehot, object_pose, grasp, q))
        return s.sum(), s

    gv = torch.func.grad_and_value(total_score, argnums=0, has_aux=True)

    def f(feature, class_onehot, object_pose, grasp, q):
        grad_q, (_, score) = gv(q, feature, class_onehot, object_pose, grasp)
        return score, grad_q

    return f


class _FiniteDifference(nn.Module):
    """Fallback: central differences over q's 7 components (14 extra rows per input row)."""

    def __init__(self, net: FeasibilityNet, h: float = 1e-3):
        super().__init__()
        self.net = net
        self.h = h

    def forward(self, feature, class_onehot, object_pose, grasp, q):
        b = q.shape[0]
        eye = torch.eye(7, dtype=q.dtype) * self.h
        dq = torch.cat([eye, -eye], 0)  # [14,7]
        qs = torch.cat([q, (q[:, None, :] + dq[None]).reshape(b * 14, 7)], 0)
        rep = lambda x: torch.cat([x, x.repeat_interleave(14, dim=0)], 0)
        s = torch.sigmoid(self.net.head(rep(feature), rep(class_onehot), rep(object_pose), rep(grasp), qs))
        score = s[:b]
        d = s[b:].reshape(b, 14)
        grad = (d[:, :7] - d[:, 7:]) / (2 * self.h)
        return score, grad


def example_inputs(batch: int = EXPORT_BATCH, num_classes: int = NUM_CLASSES, seed: int = 0):
    """Full-network inputs (heightmap, class_onehot, object_pose, grasp, q) for tests and export."""
    g = torch.Generator().manual_seed(seed)
    hm = torch.rand(batch, 1, 128, 128, generator=g) * 0.2
    cls = F.one_hot(torch.randint(0, num_classes, (batch,), generator=g), num_classes).float()
    pose = torch.randn(batch, 7, generator=g)
    pose[:, 3:] = F.normalize(pose[:, 3:], dim=1)
    grasp = torch.randn(batch, 6, generator=g) * 0.05
    q = torch.randn(batch, 7, generator=g)
    q[:, 3:] = F.normalize(q[:, 3:], dim=1)
    return (hm, cls, pose, grasp, q)


@torch.no_grad()
def head_inputs(net: FeasibilityNet, inputs) -> tuple[torch.Tensor, ...]:
    """Full-network inputs -> head inputs (the heightmap replaced by its CNN feature)."""
    hm, *rest = inputs
    return (net.encode(hm), *rest)


def export_paths(path: str | Path) -> dict[str, Path]:
    """`.../m1.onnx` -> the three files of model m1."""
    path = Path(path)
    stem = path.with_suffix("")
    return {"grad": path, "encoder": Path(f"{stem}_encoder.onnx"), "score": Path(f"{stem}_score.onnx")}


def export_onnx(net: FeasibilityNet, path: str | Path, batch: int = EXPORT_BATCH,
                method: str = "make_fx", log=print) -> str:
    """Export the three graphs (see above); returns the gradient method actually used."""
    from torch.fx.experimental.proxy_tensor import make_fx

    paths = export_paths(path)
    net = net.eval()
    for p in net.parameters():
        p.requires_grad_(False)
    full = example_inputs(batch, net.num_classes)
    export_checked(Encoder(net).eval(), (full[0][:1],), paths["encoder"], ENCODER_INPUTS, ENCODER_OUTPUTS)
    args = head_inputs(net, full)
    export_checked(ScoreHead(net).eval(), args, paths["score"], INPUT_NAMES, ["score"],
                   dynamic_shapes=[{0: "batch"}] * len(INPUT_NAMES))
    if method == "make_fx":
        try:
            gm = make_fx(score_and_grad_fn(net), tracing_mode="real")(*args)
            gm.eval()
            export_checked(gm, args, paths["grad"], INPUT_NAMES, OUTPUT_NAMES)
            return "make_fx(grad_and_value)"
        except Exception as e:  # pragma: no cover - only if the recipe breaks
            log(f"make_fx export failed ({type(e).__name__}: {e}); falling back to finite differences")
    export_checked(_FiniteDifference(net).eval(), args, paths["grad"], INPUT_NAMES, OUTPUT_NAMES)
    return "finite_differences"


def io_spec(batch: int = EXPORT_BATCH, num_classes: int = NUM_CLASSES) -> dict:
    """Inputs and outputs of the gradient graph (`<name>.onnx`); see `graphs_spec` for all three."""
    shapes = {
        "feature": [batch, FEATURE_DIM], "class_onehot": [batch, num_classes],
        "object_pose": [batch, 7], "grasp": [batch, 6], "q": [batch, 7],
        "score": [batch], "grad_q": [batch, 7],
    }
    return {
        "inputs": [{"name": n, "shape": shapes[n], "dtype": "float32"} for n in INPUT_NAMES],
        "outputs": [{"name": n, "shape": shapes[n], "dtype": "float32"} for n in OUTPUT_NAMES],
    }


def graphs_spec(model: str, batch: int = EXPORT_BATCH, num_classes: int = NUM_CLASSES) -> dict:
    """file name -> inputs/outputs with shapes ("batch" = any size) of the three graphs."""
    grad = io_spec(batch, num_classes)
    score = io_spec("batch", num_classes)
    score["outputs"] = [o for o in score["outputs"] if o["name"] == "score"]
    enc = {"inputs": [{"name": "heightmap", "shape": [1, 1, 128, 128], "dtype": "float32"}],
           "outputs": [{"name": "feature", "shape": [1, FEATURE_DIM], "dtype": "float32"}]}
    return {f"{model}_encoder.onnx": enc, f"{model}.onnx": grad, f"{model}_score.onnx": score}


def write_model_json(path: str | Path, model: str, result: TrainResult | None, classes: list[str],
                     grad_method: str, cfg: TrainConfig | None, batch: int = EXPORT_BATCH,
                     check: dict | None = None) -> dict:
    grasp_key, label_key = MODELS[model]
    doc = {
        "model": model,
        "graphs": graphs_spec(model, batch, len(classes)),
        "batch": batch,
        "score": "sigmoid probability that the candidate succeeds",
        "gradient": grad_method,
        "conventions": {
            "heightmap": "metres above the table, NaN (unobserved) replaced by 0, [1,1,128,128]",
            "feature": f"{model}_encoder.onnx output for the request's heightmap, repeated per row",
            "class_onehot": "one-hot of the target object's class in the order of `classes`",
            "object_pose": "object pose in the pile, x,y,z,qx,qy,qz,qw",
            "grasp": f"raw `{grasp_key}` row: object-frame grasp point xyz + outward normal xyz "
                     "(the network forms point and point - normal internally)",
            "q": "candidate pose (`cand_pose`), x,y,z,qx,qy,qz,qw; grad_q = d score / d q",
        },
        "label": label_key,
        "classes": classes,
    }
    if result is not None:
        doc["validation"] = result.metrics
        doc["best_epoch"] = result.best_epoch
        doc["train_seconds"] = round(result.seconds, 2)
        doc["n_train"] = result.n_train
        doc["n_val"] = result.n_val
    if cfg is not None:
        doc["train_config"] = asdict(cfg)
    if check is not None:
        doc["onnx_check"] = check
    Path(path).write_text(json.dumps(doc, indent=2) + "\n")
    return doc


def check_onnx(net: FeasibilityNet, onnx_path: str | Path, inputs: tuple[torch.Tensor, ...]) -> dict:
    """Run ONNX Runtime's three graphs on full-network `inputs` (batch EXPORT_BATCH) and compare
    with PyTorch's score and autograd gradient."""
    import onnxruntime as ort

    paths = export_paths(onnx_path)
    sess = lambda p: ort.InferenceSession(str(p), providers=["CPUExecutionProvider"])
    hm = inputs[0].detach().numpy().astype(np.float32)
    enc = sess(paths["encoder"])
    feat_o = np.concatenate([enc.run(ENCODER_OUTPUTS, {"heightmap": hm[i:i + 1]})[0] for i in range(len(hm))])
    feeds = {"feature": feat_o, **{n: x.detach().numpy().astype(np.float32)
                                   for n, x in zip(INPUT_NAMES[1:], inputs[1:])}}
    score_o, grad_o = sess(paths["grad"]).run(OUTPUT_NAMES, feeds)
    (score_only,) = sess(paths["score"]).run(["score"], feeds)
    q = inputs[4].detach().clone().requires_grad_(True)
    with torch.no_grad():
        feat_t = net.encode(inputs[0])
    s = torch.sigmoid(net.head(feat_t, *inputs[1:4], q))
    (g,) = torch.autograd.grad(s.sum(), q)
    score_t, grad_t = s.detach().numpy(), g.numpy()
    scale = max(float(np.abs(grad_t).max()), 1e-6)
    return {
        "max_abs_feature_diff": float(np.abs(feat_o - feat_t.numpy()).max()),
        "max_abs_score_diff": float(np.abs(score_o - score_t).max()),
        "max_abs_score_only_diff": float(np.abs(score_only - score_t).max()),
        "max_abs_grad_diff": float(np.abs(grad_o - grad_t).max()),
        "max_rel_grad_diff": float(np.abs(grad_o - grad_t).max() / scale),
        "max_abs_grad": scale,
    }
