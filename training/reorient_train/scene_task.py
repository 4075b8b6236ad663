"""Scene-task network: RGB-D image + sentence embedding -> Phi, with segmentation / class / placement heads.

Trained FROM SCRATCH. The paper freezes CLIP text and image towers and trains an RGB-D ResNet;
no pretrained image weights exist in this environment (PyPI only, no model hub), so the image
encoder here is a small randomly initialised CNN. Language comes from the frozen committed text
encoder (`models/text_encoder.onnx`, all-MiniLM-L6-v2, 384-d unit embeddings) via `TextEncoder`;
sentence embeddings are computed once per data set and cached in the output directory.

Inputs (preprocessing happens outside the network, see `make_image`):
    image           [B, 4, 240, 320] f32: (rgb/255 - 0.5)/0.25 for channels 0..2,
                                          (depth_m - 0.5)/0.1 for channel 3 (non-finite depth -> 0.5 m)
    text_embedding  [B, 384] f32 (unit norm, from the committed text encoder)
Architecture:
    4 stride-2 stages (16, 32, 64, 64 channels; 240x320 -> 15x20), conv -> BatchNorm -> FiLM -> ReLU,
    FiLM (per-channel scale 1+g and shift b, both linear in the embedding) in stages 2, 3 and 4
    and in the extra 15x20 conv; Phi = 300 spatial tokens (15x20 map flattened row-major, plus a
    learned positional embedding) followed by one language token (Linear 384 -> 64): [B, 301, 64].
Outputs:
    phi           [B, 301, 64]
    mask_logits   [B, 240, 320] target segmentation (1x1 conv on 15x20 features upsampled to 60x80
                  concatenated with the 60x80 stage-2 features, bilinearly upsampled x4)
    class_logits  [B, 12]  target object class (order of the data set's `classes`)
    level_logits  [B, 3]   shelf level ("height snapped to the shelf")
    face_logits   [B, 4]   face ("yaw snapped to the face")
The placement's position inside the compartment is not predicted: the shelf is outside the
camera's view, and the free spot depends on what already stands there, so it comes from the
shelf map (the world crate's placement search), not from the image. A first version had an xy
head; it learned nothing better than the mean (57 mm error), so it was removed.
The class / level / face heads read an attention pool over the 300 spatial tokens (query from
the language token) concatenated with the language token.

Losses: mask BCE + dice, class CE, level CE, face CE.
Split: the scenes with the highest seeds (last `val_fraction`) are validation; scenes whose prompt
template is one of `holdout_templates` (by default the data set's held-out family, which the
generator names in every shard's sidecar) are never trained on, and validation metrics are also
reported separately for that family (an unseen sentence shape) and the others.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from .data import Dataset
from .onnx_io import export_checked

H, W = 240, 320
FH, FW = 15, 20
EMBED_DIM = 384
D = 64
NUM_CLASSES = 12
NUM_LEVELS = 3
NUM_FACES = 4
RGB_MEAN, RGB_STD = 0.5, 0.25
DEPTH_MEAN, DEPTH_STD = 0.5, 0.1
INPUT_NAMES = ["image", "text_embedding"]
OUTPUT_NAMES = ["phi", "mask_logits", "class_logits", "level_logits", "face_logits"]
# Shelf compartment floors (bottom, middle, top; world z, m) and face yaws (front, back, left,
# right; rad), as in shared/world: the placement height and yaw each head snaps to.
LEVEL_FLOOR_Z = (0.02, 0.33, 0.64)
FACE_YAW = (0.0, np.pi, -np.pi / 2, np.pi / 2)
EMB_CACHE = "text_embeddings.npy"


# ---------------------------------------------------------------------------------------------
# Preprocessing


def make_image(rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """rgb [..., H, W, 3] u8 + depth [..., H, W] f32 (m) -> normalised image [..., 4, H, W] f32."""
    rgb_f = (rgb.astype(np.float32) / 255.0 - RGB_MEAN) / RGB_STD
    d = np.where(np.isfinite(depth), depth, DEPTH_MEAN).astype(np.float32)
    d = (d - DEPTH_MEAN) / DEPTH_STD
    img = np.concatenate([rgb_f, d[..., None]], axis=-1)
    return np.moveaxis(img, -1, -3).copy()


def _image_batch(ds: Dataset, idx: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(make_image(ds.scenes["rgb"][idx], ds.scenes["depth"][idx]))


def sentence_embeddings(ds: Dataset, out_dir: Path | str | None, encoder=None, log=print) -> np.ndarray:
    """[S, 384] embeddings of the data set's prompts, cached as `out_dir/text_embeddings.npy`.

    The cache is keyed by a hash of the prompts and of the encoder file; a stale cache is recomputed.
    """
    from .text_encoder import TextEncoder, sha256_file

    enc = encoder if encoder is not None else TextEncoder()
    key = hashlib.sha256(("\n".join(ds.prompts) + "|" + sha256_file(enc.onnx_path)).encode()).hexdigest()
    if out_dir is not None:
        out_dir = Path(out_dir)
        npy, meta = out_dir / EMB_CACHE, out_dir / (EMB_CACHE + ".json")
        if npy.is_file() and meta.is_file():
            try:
                if json.loads(meta.read_text()).get("key") == key:
                    emb = np.load(npy)
                    if emb.shape == (ds.num_scenes, EMBED_DIM):
                        log(f"sentence embeddings: cache {npy}")
                        return emb.astype(np.float32)
            except (OSError, ValueError):
                pass
    t0 = time.perf_counter()
    emb = enc(ds.prompts).astype(np.float32)
    log(f"sentence embeddings: {len(ds.prompts)} prompts embedded in {time.perf_counter() - t0:.1f}s")
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        np.save(npy, emb)
        meta.write_text(json.dumps({"key": key, "encoder": str(enc.onnx_path), "n": len(ds.prompts)}) + "\n")
    return emb


# ---------------------------------------------------------------------------------------------
# Network


class FiLM(nn.Module):
    """x * (1 + gamma(e)) + beta(e), per channel; zero-initialised so it starts as the identity."""

    def __init__(self, channels: int, emb_dim: int = EMBED_DIM):
        super().__init__()
        self.lin = nn.Linear(emb_dim, 2 * channels)
        nn.init.zeros_(self.lin.weight)
        nn.init.zeros_(self.lin.bias)

    def forward(self, x, e):
        g, b = self.lin(e).chunk(2, dim=1)
        return x * (1.0 + g[:, :, None, None]) + b[:, :, None, None]


class ConvBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int, film: bool):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False)
        self.bn = nn.BatchNorm2d(cout)
        self.film = FiLM(cout) if film else None

    def forward(self, x, e):
        x = self.bn(self.conv(x))
        if self.film is not None:
            x = self.film(x, e)
        return F.relu(x)


class SceneTaskNet(nn.Module):
    def __init__(self, channels=(16, 32, 64, D), width: int = D, num_classes: int = NUM_CLASSES):
        super().__init__()
        c1, c2, c3, c4 = channels
        assert c4 == width
        self.s1 = ConvBlock(4, c1, 2, film=False)          # 120x160
        self.s2 = ConvBlock(c1, c2, 2, film=True)          # 60x80
        self.s2b = ConvBlock(c2, c2, 1, film=False)
        self.s3 = ConvBlock(c2, c3, 2, film=True)          # 30x40
        self.s3b = ConvBlock(c3, c3, 1, film=False)
        self.s4 = ConvBlock(c3, c4, 2, film=True)          # 15x20
        self.s4b = ConvBlock(c4, c4, 1, film=True)
        self.pos = nn.Parameter(torch.zeros(1, FH * FW, width))
        nn.init.normal_(self.pos, std=0.02)
        self.lang = nn.Linear(EMBED_DIM, width)
        self.seg_deep = nn.Conv2d(c4, 16, 1)
        self.seg_out = nn.Conv2d(16 + c2, 1, 1)
        self.q = nn.Linear(width, width)
        self.k = nn.Linear(width, width)
        self.trunk = nn.Sequential(nn.Linear(2 * width, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU())
        self.class_head = nn.Linear(128, num_classes)
        self.level_head = nn.Linear(128, NUM_LEVELS)
        self.face_head = nn.Linear(128, NUM_FACES)

    def forward(self, image, text_embedding):
        e = text_embedding
        x = self.s1(image, e)
        f2 = self.s2b(self.s2(x, e), e)
        x = self.s3b(self.s3(f2, e), e)
        f4 = self.s4b(self.s4(x, e), e)                                     # [B, D, 15, 20]
        b = f4.shape[0]
        tokens = f4.flatten(2).transpose(1, 2) + self.pos                   # [B, 300, D]
        lang = self.lang(e)                                                 # [B, D]
        phi = torch.cat([tokens, lang[:, None, :]], dim=1)                  # [B, 301, D]
        # segmentation
        deep = F.interpolate(self.seg_deep(f4), size=f2.shape[-2:], mode="bilinear", align_corners=False)
        m = self.seg_out(torch.cat([F.relu(deep), f2], dim=1))
        mask_logits = F.interpolate(m, size=(H, W), mode="bilinear", align_corners=False)[:, 0]
        # language-queried attention pool
        att = (self.k(tokens) * self.q(lang)[:, None, :]).sum(-1) / float(tokens.shape[-1]) ** 0.5
        att = torch.softmax(att, dim=1)
        pooled = (att[:, :, None] * tokens).sum(1)
        h = self.trunk(torch.cat([pooled, lang], dim=1))
        return (phi, mask_logits, self.class_head(h), self.level_head(h), self.face_head(h))


# ---------------------------------------------------------------------------------------------
# Training


@dataclass
class SceneTaskConfig:
    epochs: int = 20
    batch_size: int = 16
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    val_fraction: float = 0.1
    holdout_templates: tuple[int, ...] | None = None   # None: the data set's held-out family
    dice: bool = True
    max_steps: int | None = None        # stop after this many optimiser steps (tests)
    time_limit_s: float | None = None   # stop after the epoch in which this is exceeded


@dataclass
class SceneTaskResult:
    model: SceneTaskNet
    metrics: dict
    history: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    n_train: int = 0
    n_val: int = 0
    epochs_run: int = 0
    steps: int = 0


def held_out(ds: Dataset, holdout_templates: tuple[int, ...] | None) -> tuple[int, ...]:
    """The templates training leaves out: the data set's held-out family unless given."""
    return ds.held_out_templates if holdout_templates is None else tuple(holdout_templates)


def split_scenes(ds: Dataset, val_fraction: float = 0.1,
                 holdout_templates: tuple[int, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Scene indices (train, val): val = highest seeds; train excludes held-out template scenes."""
    seeds = ds.scenes["scene_seed"]
    order = np.argsort(seeds, kind="stable")
    n = len(order)
    n_val = max(1, int(round(n * val_fraction))) if (n >= 2 and val_fraction > 0) else 0
    val = np.sort(order[n - n_val:]) if n_val else np.zeros(0, dtype=np.int64)
    train = np.sort(order[:n - n_val])
    held = held_out(ds, holdout_templates)
    if held:
        train = train[~np.isin(ds.scenes["template"][train], held)]
    return train, val


def _targets(ds: Dataset, idx: np.ndarray) -> dict[str, torch.Tensor]:
    s = ds.scenes
    return {
        "mask": torch.from_numpy((s["mask"][idx] > 0).astype(np.float32)),
        "cls": torch.from_numpy(s["target_class"][idx].astype(np.int64)),
        "level": torch.from_numpy(s["level"][idx].astype(np.int64)),
        "face": torch.from_numpy(s["face"][idx].astype(np.int64)),
    }


def losses(net: SceneTaskNet, out, t, dice: bool = True) -> dict[str, torch.Tensor]:
    _, mask_logits, cls, level, face = out
    l_mask = F.binary_cross_entropy_with_logits(mask_logits, t["mask"])
    if dice:
        p = torch.sigmoid(mask_logits).flatten(1)
        g = t["mask"].flatten(1)
        l_dice = 1.0 - ((2 * (p * g).sum(1) + 1.0) / (p.sum(1) + g.sum(1) + 1.0)).mean()
    else:
        l_dice = torch.zeros(())
    parts = {
        "mask": l_mask, "dice": l_dice,
        "cls": F.cross_entropy(cls, t["cls"]),
        "level": F.cross_entropy(level, t["level"]),
        "face": F.cross_entropy(face, t["face"]),
    }
    parts["total"] = sum(parts.values())
    return parts


@torch.no_grad()
def predict(net: SceneTaskNet, ds: Dataset, emb: np.ndarray, idx: np.ndarray, batch: int = 32) -> dict:
    net.eval()
    outs = {k: [] for k in ("mask_err", "mask_iou", "cls", "level", "face")}
    for i in range(0, len(idx), batch):
        b = idx[i:i + batch]
        _, ml, cl, lv, fc = net(_image_batch(ds, b), torch.from_numpy(emb[b]))
        gt = ds.scenes["mask"][b] > 0
        pm = (ml.numpy() > 0).reshape(len(b), -1)
        gt = gt.reshape(len(b), -1)
        outs["mask_err"].append((pm != gt).mean(1))
        outs["mask_iou"].append((pm & gt).sum(1) / np.maximum((pm | gt).sum(1), 1))
        outs["cls"].append(cl.argmax(1).numpy())
        outs["level"].append(lv.argmax(1).numpy())
        outs["face"].append(fc.argmax(1).numpy())
    return {k: np.concatenate(v) for k, v in outs.items()}


def metrics_from(ds: Dataset, idx: np.ndarray, pred: dict, sel: np.ndarray | None = None) -> dict | None:
    if sel is not None:
        idx = idx[sel]
        pred = {k: v[sel] for k, v in pred.items()}
    if len(idx) == 0:
        return None
    s = ds.scenes
    floor = np.asarray(LEVEL_FLOOR_Z)
    yaw = np.asarray(FACE_YAW)
    height_err = np.abs(floor[pred["level"]] - floor[s["level"][idx]])
    d = yaw[pred["face"]] - yaw[s["face"][idx]]
    yaw_err = np.abs(np.arctan2(np.sin(d), np.cos(d)))
    return {
        "n": int(len(idx)),
        "class_accuracy": float((pred["cls"] == s["target_class"][idx]).mean()),
        "mask_pixel_error": float(pred["mask_err"].mean()),
        "mask_iou": float(pred["mask_iou"].mean()),
        "level_accuracy": float((pred["level"] == s["level"][idx]).mean()),
        "face_accuracy": float((pred["face"] == s["face"][idx]).mean()),
        "height_error_m": float(height_err.mean()),
        "yaw_error_rad": float(yaw_err.mean()),
    }


def evaluate(net: SceneTaskNet, ds: Dataset, emb: np.ndarray, idx: np.ndarray,
             holdout_templates: tuple[int, ...] | None = None) -> dict:
    if len(idx) == 0:
        return {"all": None}
    pred = predict(net, ds, emb, idx)
    res = {"all": metrics_from(ds, idx, pred)}
    held = held_out(ds, holdout_templates)
    if held:
        is_ho = np.isin(ds.scenes["template"][idx], held)
        res["held_out_family"] = metrics_from(ds, idx, pred, is_ho)
        res["training_families"] = metrics_from(ds, idx, pred, ~is_ho)
    return res


def train_scene_task(ds: Dataset, emb: np.ndarray, cfg: SceneTaskConfig, log=print) -> SceneTaskResult:
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    train_idx, val_idx = split_scenes(ds, cfg.val_fraction, cfg.holdout_templates)
    if len(train_idx) == 0:
        raise ValueError("no training scenes (data set too small for the split / template hold-out)")
    net = SceneTaskNet(num_classes=max(NUM_CLASSES, ds.num_classes))
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = (len(train_idx) + cfg.batch_size - 1) // cfg.batch_size
    total = cfg.epochs * steps_per_epoch
    if cfg.max_steps is not None:
        total = min(total, cfg.max_steps)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=max(total, 2), pct_start=0.15)
    t0 = time.perf_counter()
    history, step, epoch = [], 0, 0
    for epoch in range(1, cfg.epochs + 1):
        net.train()
        order = rng.permutation(train_idx)
        sums: dict[str, float] = {}
        nb = 0
        for i in range(0, len(order), cfg.batch_size):
            b = np.sort(order[i:i + cfg.batch_size])
            if len(b) < 2 and len(order) >= 2:
                continue  # BatchNorm needs >1 sample; skip a trailing singleton
            out = net(_image_batch(ds, b), torch.from_numpy(emb[b]))
            parts = losses(net, out, _targets(ds, b), cfg.dice)
            opt.zero_grad(set_to_none=True)
            parts["total"].backward()
            opt.step()
            if step < total - 1:
                sched.step()
            step += 1
            nb += 1
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + float(v.detach())
            if cfg.max_steps is not None and step >= cfg.max_steps:
                break
        row = {"epoch": epoch, "seconds": round(time.perf_counter() - t0, 1),
               **{f"loss_{k}": v / max(nb, 1) for k, v in sums.items()}}
        if len(val_idx) and (epoch == cfg.epochs or epoch % 2 == 0):
            m = evaluate(net, ds, emb, val_idx, None)["all"]
            row.update({f"val_{k}": v for k, v in m.items() if k != "n"})
        history.append(row)
        log("[scene-task] " + " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                       for k, v in row.items()))
        if cfg.max_steps is not None and step >= cfg.max_steps:
            break
        if cfg.time_limit_s is not None and time.perf_counter() - t0 > cfg.time_limit_s:
            log(f"[scene-task] time limit {cfg.time_limit_s}s reached after epoch {epoch}")
            break
    seconds = time.perf_counter() - t0
    net.eval()
    metrics = evaluate(net, ds, emb, val_idx, cfg.holdout_templates)
    return SceneTaskResult(model=net, metrics=metrics, history=history, seconds=seconds,
                           n_train=int(len(train_idx)), n_val=int(len(val_idx)), epochs_run=epoch, steps=step)


# ---------------------------------------------------------------------------------------------
# Export


def example_inputs(seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    e = torch.randn(1, EMBED_DIM, generator=g)
    return torch.randn(1, 4, H, W, generator=g), e / e.norm(dim=1, keepdim=True)


def export_onnx(net: SceneTaskNet, path: str | Path, inputs=None) -> Path:
    args = inputs if inputs is not None else example_inputs()
    return export_checked(net.eval(), args, path, INPUT_NAMES, OUTPUT_NAMES)


def check_onnx(net: SceneTaskNet, onnx_path: str | Path, inputs) -> dict:
    """Max |ONNX Runtime - PyTorch| per output on one example."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    feeds = {n: x.detach().numpy().astype(np.float32) for n, x in zip(INPUT_NAMES, inputs)}
    got = sess.run(OUTPUT_NAMES, feeds)
    with torch.no_grad():
        want = net.eval()(*inputs)
    return {n: float(np.abs(o - w.numpy()).max()) for n, o, w in zip(OUTPUT_NAMES, got, want)}


def io_spec(num_classes: int = NUM_CLASSES) -> dict:
    shapes = {"image": [1, 4, H, W], "text_embedding": [1, EMBED_DIM], "phi": [1, FH * FW + 1, D],
              "mask_logits": [1, H, W], "class_logits": [1, num_classes], "level_logits": [1, NUM_LEVELS],
              "face_logits": [1, NUM_FACES]}
    return {"inputs": [{"name": n, "shape": shapes[n], "dtype": "float32"} for n in INPUT_NAMES],
            "outputs": [{"name": n, "shape": shapes[n], "dtype": "float32"} for n in OUTPUT_NAMES]}


def write_metrics_json(path: str | Path, result: SceneTaskResult | None, classes: list[str],
                       cfg: SceneTaskConfig | None, check: dict | None = None, onnx_name: str = "scene_task.onnx") -> dict:
    doc = {
        "model": "scene_task",
        "onnx": onnx_name,
        **io_spec(max(NUM_CLASSES, len(classes))),
        "pretrained_image_weights": False,
        "conventions": {
            "image": f"channels 0..2: (rgb/255 - {RGB_MEAN})/{RGB_STD}; channel 3: (depth_m - {DEPTH_MEAN})/{DEPTH_STD}, "
                     f"non-finite depth -> {DEPTH_MEAN} m; [1,4,{H},{W}] (see scene_task.make_image)",
            "text_embedding": "models/text_encoder.onnx embedding of the prompt (unit norm, 384-d)",
            "phi": f"{FH}x{FW} feature map flattened row-major (+ learned positional embedding), then one language token",
            "mask_logits": "target segmentation logits, > 0 = target pixel",
            "level_logits": "bottom, middle, top",
            "face_logits": "front, back, left, right",
        },
        "classes": classes,
    }
    if result is not None:
        doc.update({"validation": result.metrics, "train_seconds": round(result.seconds, 1),
                    "epochs_run": result.epochs_run, "steps": result.steps,
                    "n_train": result.n_train, "n_val": result.n_val})
    if cfg is not None:
        doc["train_config"] = asdict(cfg)
    if check is not None:
        doc["onnx_check_max_abs_diff"] = check
    Path(path).write_text(json.dumps(doc, indent=2) + "\n")
    return doc
