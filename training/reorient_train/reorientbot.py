"""ReorientBot's own two networks (Wada et al., ICRA 2022; its `pickable_train.py` and
`reorientable_train.py`), trained on its own labels that `reorient datagen` writes beside ours.

Both share one body:
- heightmap 1x128x128 -> six 3x3 convolutions (4, 8, 16, 24, 32, 64 channels, ReLU), a 2x2
  max-pool after each of the first five, the 4x4 map averaged -> 64-d;
- concatenated with the class one-hot (12), the object's pose in the pile (7), the grasp (6:
  object-frame point and a point one unit along the approach, `point - normal`) and the
  candidate pose (7) -> MLP 96-128-128-128 with ReLU.

Heads:
- `rb_pickable` (stage 1): one sigmoid, "the place grasp reaches the object once it settled at
  the candidate"; grasp = `cand_place`, label `rb_pickable`.
- `rb_reorientable` (stage 2): three sigmoids (graspable, placable, reorientable), grasp =
  `cand_pick`, labels `rb_graspable`, `rb_placable`, `rb_reorientable`; and a linear
  trajectory-length head (smooth L1 on `rb_length`, reorientable rows only).

Each model is exported as two graphs: `<name>_encoder.onnx` (heightmap -> 64-d, once per request)
and `<name>.onnx`, the network on every pair of G grasps and N poses of one request (`_Pairs`):
pickable gives each pose's score averaged over the grasps [N], reorientable the heads [G, N, 3]
and the length [G, N]. Training keeps the epoch with the best validation F1, as ReorientBot's code
does (for stage 2 a row is positive when all three heads are, against its reorientable label).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from torch import nn
import torch.nn.functional as F

from .data import Dataset, heightmap_input
from .feasibility import (FEATURE_DIM, INPUT_NAMES, NUM_CLASSES, Encoder, TrainConfig, binary_metrics,
                          epoch_order, split_by_scene)
from .onnx_io import export_checked

CHANNELS = (4, 8, 16, 24, 32, 64)
HIDDEN = 128
# model name -> (grasp array, label arrays)
MODELS = {
    "rb_pickable": ("cand_place", ("rb_pickable",)),
    "rb_reorientable": ("cand_pick", ("rb_graspable", "rb_placable", "rb_reorientable")),
}
ENCODER_INPUTS = ["heightmap"]
ENCODER_OUTPUTS = ["feature"]


def output_names(model: str) -> list[str]:
    return ["mean_score"] if model == "rb_pickable" else ["heads", "length"]


class ReorientBotNet(nn.Module):
    def __init__(self, heads: int, length: bool, num_classes: int = NUM_CLASSES):
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 1
        for i, c in enumerate(CHANNELS):
            layers += [nn.Conv2d(c_in, c, 3, padding=1), nn.ReLU()]
            if i < len(CHANNELS) - 1:
                layers.append(nn.MaxPool2d(2))
            c_in = c
        self.cnn = nn.Sequential(*layers)
        self.num_classes = num_classes
        d = CHANNELS[-1] + num_classes + 7 + 6 + 7
        self.mlp = nn.Sequential(nn.Linear(d, HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, HIDDEN), nn.ReLU(),
                                 nn.Linear(HIDDEN, HIDDEN), nn.ReLU())
        self.heads = nn.Linear(HIDDEN, heads)
        self.length = nn.Linear(HIDDEN, 1) if length else None

    def encode(self, heightmap: torch.Tensor) -> torch.Tensor:
        """[N,1,128,128] -> [N,64]."""
        return self.cnn(heightmap).mean(dim=(2, 3))

    def body(self, feat, class_onehot, object_pose, grasp, q) -> torch.Tensor:
        point, normal = grasp[:, :3], grasp[:, 3:]
        x = torch.cat([feat, class_onehot, object_pose, point, point - normal, q], dim=1)
        return self.mlp(x)

    def logits(self, feat, class_onehot, object_pose, grasp, q):
        """(head logits [B,H], length [B] or None)."""
        h = self.body(feat, class_onehot, object_pose, grasp, q)
        return self.heads(h), (self.length(h).squeeze(1) if self.length is not None else None)


def new_net(model: str, num_classes: int = NUM_CLASSES) -> ReorientBotNet:
    labels = MODELS[model][1]
    return ReorientBotNet(heads=len(labels), length=model == "rb_reorientable", num_classes=num_classes)


class Tensors:
    """Per-scene heightmaps and per-candidate rows of one model's inputs and labels."""

    def __init__(self, ds: Dataset, model: str):
        grasp_key, label_keys = MODELS[model]
        self.heightmaps = torch.from_numpy(heightmap_input(ds.scenes["heightmap"]))[:, None].contiguous()
        self.scene = torch.from_numpy(ds.candidates["cand_scene"].astype(np.int64))
        self.class_onehot = F.one_hot(torch.from_numpy(ds.scenes["target_class"].astype(np.int64)),
                                      ds.num_classes).float()
        self.object_pose = torch.from_numpy(ds.scenes["object_pose"].copy())
        self.grasp = torch.from_numpy(ds.candidates[grasp_key].copy())
        self.q = torch.from_numpy(ds.candidates["cand_pose"].copy())
        self.labels = torch.from_numpy(np.stack([ds.candidates[k] for k in label_keys], 1).astype(np.float32))
        length = ds.candidates["rb_length"].astype(np.float32)
        self.length = torch.from_numpy(np.nan_to_num(length, nan=0.0))
        self.has_length = torch.from_numpy(np.isfinite(length))

    def inputs(self, idx: torch.Tensor, indexed: bool = True):
        s = self.scene[idx]
        if indexed:
            uniq, inv = torch.unique(s, return_inverse=True)
            hm = (self.heightmaps[uniq], inv)
        else:
            hm = (self.heightmaps[s], None)
        return hm, (self.class_onehot[s], self.object_pose[s], self.grasp[idx], self.q[idx])


def forward(net: ReorientBotNet, t: Tensors, idx: torch.Tensor):
    (hm, inv), rest = t.inputs(idx)
    feat = net.encode(hm)[inv]
    return net.logits(feat, *rest)


def loss_of(model: str, logits, length, t: Tensors, idx: torch.Tensor) -> torch.Tensor:
    loss = F.binary_cross_entropy_with_logits(logits, t.labels[idx])
    if length is not None:
        keep = t.has_length[idx]
        if bool(keep.any()):
            loss = loss + F.smooth_l1_loss(length[keep], t.length[idx][keep])
    return loss


def decision(logits: torch.Tensor) -> torch.Tensor:
    """One logit per row whose sign is the model's decision: every head above 0.5."""
    return logits.min(dim=1).values


@torch.no_grad()
def evaluate(model: str, net: ReorientBotNet, t: Tensors, idx: np.ndarray, batch: int = 2048) -> dict:
    net.eval()
    logits, lengths = [], []
    for i in range(0, len(idx), batch):
        b = torch.from_numpy(idx[i:i + batch])
        lg, ln = forward(net, t, b)
        logits.append(lg)
        if ln is not None:
            lengths.append(ln)
    if not logits:
        return binary_metrics(torch.zeros(0), torch.zeros(0))
    lg = torch.cat(logits)
    ii = torch.from_numpy(idx)
    y = t.labels[ii]
    m = binary_metrics(decision(lg), y[:, -1])
    m["loss"] = float(F.binary_cross_entropy_with_logits(lg, y))
    names = MODELS[model][1]
    if len(names) > 1:
        for k, name in enumerate(names):
            m[name.removeprefix("rb_")] = binary_metrics(lg[:, k], y[:, k])
    if lengths:
        ln = torch.cat(lengths)
        keep = t.has_length[ii]
        if bool(keep.any()):
            m["length_mae_rad"] = float((ln[keep] - t.length[ii][keep]).abs().mean())
    return m


def train(ds: Dataset, model: str, cfg: TrainConfig, log=print):
    """(net, validation metrics of the kept epoch, kept epoch, history, seconds, n_train, n_val)."""
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    t = Tensors(ds, model)
    train_idx, val_idx = split_by_scene(ds, cfg.val_fraction)
    eval_idx = val_idx if len(val_idx) else train_idx
    net = new_net(model, ds.num_classes)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    best = None
    history = []
    steps = 0
    t0 = time.perf_counter()
    for epoch in range(1, cfg.epochs + 1):
        net.train()
        perm = epoch_order(rng, train_idx, t.scene.numpy(), cfg.scene_group)
        total, count = 0.0, 0
        for i in range(0, len(perm), cfg.batch_size):
            b = torch.from_numpy(perm[i:i + cfg.batch_size])
            lg, ln = forward(net, t, b)
            loss = loss_of(model, lg, ln, t, b)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
            count += len(b)
            steps += 1
            if cfg.max_steps is not None and steps >= cfg.max_steps:
                break
        m = evaluate(model, net, t, eval_idx)
        key = (m["f1"], -m["loss"])
        improved = best is None or key > best[0]
        if improved:
            best = (key, m, epoch, {k: v.detach().clone() for k, v in net.state_dict().items()})
        history.append({"epoch": epoch, "train_loss": total / max(count, 1), "val_f1": m["f1"],
                        "val_loss": m["loss"]})
        log(f"[{model}] epoch {epoch:3d}/{cfg.epochs}  train_loss {total / max(count, 1):.4f}  "
            f"val_loss {m['loss']:.4f}  P {m['precision']:.3f}  R {m['recall']:.3f}  F1 {m['f1']:.3f}"
            f"{'  *' if improved else ''}  ({time.perf_counter() - t0:.1f}s)")
        if cfg.max_steps is not None and steps >= cfg.max_steps:
            break
    _, metrics, epoch, state = best
    net.load_state_dict(state)
    net.eval()
    return net, metrics, epoch, history, time.perf_counter() - t0, len(train_idx), len(val_idx)


# ---------------------------------------------------------------------------------------------
# ONNX export


class _Pairs(nn.Module):
    """The network on every pair of G grasps and N candidate poses of one request: the first
    layer's product split by its inputs (request, grasp, pose), so each is multiplied once, not
    once per pair; the rest of the MLP on the [G, N, 128] pairs. Pickable: the sigmoid averaged
    over the grasps, [N] (its stage 1); reorientable: the heads' sigmoids [G, N, 3] and the
    length [G, N]."""

    def __init__(self, net: ReorientBotNet):
        super().__init__()
        self.net = net

    def forward(self, feature, class_onehot, object_pose, grasp, q):
        first = self.net.mlp[0]
        d_req = feature.shape[1] + class_onehot.shape[1] + object_pose.shape[1]
        w_req, w_grasp, w_q = first.weight[:, :d_req], first.weight[:, d_req:d_req + 6], first.weight[:, d_req + 6:]
        request = torch.cat([feature, class_onehot, object_pose], dim=1) @ w_req.T + first.bias  # [1,128]
        point, normal = grasp[:, :3], grasp[:, 3:]
        per_grasp = torch.cat([point, point - normal], dim=1) @ w_grasp.T  # [G,128]
        per_pose = q @ w_q.T  # [N,128]
        h = request[None] + per_grasp[:, None, :] + per_pose[None, :, :]  # [G,N,128]
        for layer in self.net.mlp[1:]:
            h = layer(h)
        logits = self.net.heads(h)  # [G,N,H]
        if self.net.length is None:
            return torch.sigmoid(logits[..., 0]).mean(dim=0)
        return torch.sigmoid(logits), self.net.length(h)[..., 0]


def pairs_reference(net: ReorientBotNet, feature, class_onehot, object_pose, grasp, q):
    """`_Pairs`'s outputs computed row by row with the training network, for the export check."""
    g, n = grasp.shape[0], q.shape[0]
    rep = lambda x: x.expand(g * n, -1)
    lg, ln = net.logits(rep(feature), rep(class_onehot), rep(object_pose), grasp.repeat_interleave(n, dim=0),
                        q.repeat(g, 1))
    if ln is None:
        return (torch.sigmoid(lg[:, 0]).reshape(g, n).mean(dim=0),)
    return torch.sigmoid(lg).reshape(g, n, -1), ln.reshape(g, n)


def export_paths(out: Path, model: str) -> dict[str, Path]:
    return {"encoder": Path(out) / f"{model}_encoder.onnx", "pairs": Path(out) / f"{model}.onnx"}


def example_inputs(grasps: int, poses: int, num_classes: int = NUM_CLASSES, seed: int = 0):
    """Request inputs ([1,...]: heightmap, class one-hot, object pose), grasps [G,6], poses [N,7]."""
    g = torch.Generator().manual_seed(seed)
    hm = torch.rand(1, 1, 128, 128, generator=g) * 0.2
    cls = F.one_hot(torch.randint(0, num_classes, (1,), generator=g), num_classes).float()
    pose = torch.randn(1, 7, generator=g)
    pose[:, 3:] = F.normalize(pose[:, 3:], dim=1)
    grasp = torch.randn(grasps, 6, generator=g) * 0.05
    q = torch.randn(poses, 7, generator=g)
    q[:, 3:] = F.normalize(q[:, 3:], dim=1)
    return hm, cls, pose, grasp, q


def export_onnx(net: ReorientBotNet, out: Path, model: str) -> None:
    net = net.eval()
    for p in net.parameters():
        p.requires_grad_(False)
    paths = export_paths(out, model)
    hm, cls, pose, grasp, q = example_inputs(5, 7, net.num_classes)
    export_checked(Encoder(net).eval(), (hm,), paths["encoder"], ENCODER_INPUTS, ENCODER_OUTPUTS)
    with torch.no_grad():
        feat = net.encode(hm)
    export_checked(_Pairs(net).eval(), (feat, cls, pose, grasp, q), paths["pairs"], INPUT_NAMES,
                   output_names(model), dynamic_shapes=[None, None, None, {0: "grasps"}, {0: "poses"}])


def check_onnx(net: ReorientBotNet, out: Path, model: str, t: Tensors, scene_row: int, idx: np.ndarray) -> dict:
    """ONNX Runtime's graphs against the training network row by row, on one validation scene's
    request and the grasps and poses of candidate rows `idx`: the largest differences."""
    import onnxruntime as ort

    paths = export_paths(out, model)
    sess = lambda p: ort.InferenceSession(str(p), providers=["CPUExecutionProvider"])
    hm = t.heightmaps[scene_row:scene_row + 1]
    cls, pose = t.class_onehot[scene_row:scene_row + 1], t.object_pose[scene_row:scene_row + 1]
    b = torch.from_numpy(idx)
    grasp, q = t.grasp[b], t.q[b]
    (feat_o,) = sess(paths["encoder"]).run(ENCODER_OUTPUTS, {"heightmap": hm.numpy()})
    feeds = {"feature": feat_o, "class_onehot": cls.numpy(), "object_pose": pose.numpy(),
             "grasp": grasp.numpy(), "q": q.numpy()}
    outs = sess(paths["pairs"]).run(output_names(model), feeds)
    with torch.no_grad():
        feat_t = net.encode(hm)
        expected = pairs_reference(net, feat_t, cls, pose, grasp, q)
    check = {"max_abs_feature_diff": float(np.abs(feat_o - feat_t.numpy()).max())}
    for name, o, e in zip(output_names(model), outs, expected):
        check[f"max_abs_{name}_diff"] = float(np.abs(o - e.numpy()).max())
    return check


def graphs_spec(model: str, num_classes: int = NUM_CLASSES) -> dict:
    """file name -> inputs/outputs ("grasps", "poses" = any size) of the two graphs."""
    shapes = {"feature": [1, FEATURE_DIM], "class_onehot": [1, num_classes], "object_pose": [1, 7],
              "grasp": ["grasps", 6], "q": ["poses", 7], "mean_score": ["poses"],
              "heads": ["grasps", "poses", 3], "length": ["grasps", "poses"]}
    io = lambda names: [{"name": n, "shape": shapes[n], "dtype": "float32"} for n in names]
    enc = {"inputs": [{"name": "heightmap", "shape": [1, 1, 128, 128], "dtype": "float32"}],
           "outputs": [{"name": "feature", "shape": [1, FEATURE_DIM], "dtype": "float32"}]}
    return {f"{model}_encoder.onnx": enc,
            f"{model}.onnx": {"inputs": io(INPUT_NAMES), "outputs": io(output_names(model))}}


def write_model_json(path: Path, model: str, classes: list[str], metrics: dict | None = None,
                     best_epoch: int | None = None, seconds: float | None = None, n_train: int | None = None,
                     n_val: int | None = None, cfg: TrainConfig | None = None, check: dict | None = None) -> dict:
    grasp_key, label_keys = MODELS[model]
    doc = {
        "model": model,
        "graphs": graphs_spec(model, len(classes)),
        "algorithm": "ReorientBot (Wada et al., ICRA 2022): "
                     + ("stage 1, pickable" if model == "rb_pickable" else "stage 2, reorientable"),
        "outputs": ("mean_score: per pose, the sigmoid probability that a place grasp reaches the object "
                    "settled at q, averaged over the grasps" if model == "rb_pickable" else
                    "heads [grasp, pose, 3]: sigmoid probabilities graspable, placable, reorientable; "
                    "length [grasp, pose]: the carry's joint-space length, rad (meaningful where reorientable)"),
        "conventions": {
            "heightmap": "metres above the table, NaN (unobserved) replaced by 0, [1,1,128,128]",
            "feature": f"{model}_encoder.onnx output for the request's heightmap",
            "class_onehot": "one-hot of the target object's class in the order of `classes`",
            "object_pose": "object pose in the pile, x,y,z,qx,qy,qz,qw",
            "grasp": f"[G,6] raw `{grasp_key}` rows: object-frame grasp point xyz + outward normal xyz",
            "q": "[N,7] candidate poses (`cand_pose`), x,y,z,qx,qy,qz,qw",
        },
        "labels": list(label_keys),
        "classes": classes,
    }
    if metrics is not None:
        doc.update({"validation": metrics, "best_epoch": best_epoch, "train_seconds": round(seconds, 2),
                    "n_train": n_train, "n_val": n_val})
    if cfg is not None:
        doc["train_config"] = asdict(cfg)
    if check is not None:
        doc["onnx_check"] = check
    Path(path).write_text(json.dumps(doc, indent=2) + "\n")
    return doc
