"""Diffusion over reorientation poses: the score network eps_theta(q_k, k, Phi) and the reference
DDIM sampler with classifier-free and feasibility guidance (paper Section V; docs/reference.md, sections 8 and 11).

Pose representation. A pose q = (x, y, z, qx, qy, qz, qw) is diffused as
    x = ((x, y, z) - POS_OFFSET) / POS_SCALE  ++  (qx, qy, qz, qw) with qw >= 0,
i.e. the position standardised by the training poses' statistics (stored with the model) and
the unit quaternion on its upper hemisphere. The double cover is handled by that
canonicalisation: q and -q are one rotation, and every training quaternion is flipped to
qw >= 0, so the model never sees two targets for one rotation. The sampler's output is
renormalised and flipped the same way. (Rotations with qw near 0 sit on the hemisphere's rim
from both sides; the model learns both rims as modes, which a sample then maps to one rotation.)

Score network (all attention written as matmul + softmax, so it exports to plain ONNX ops):
    context = [null token, pool(Linear(Phi_1..Phi_301))]            once per call, for every row
    pool    = 16 learned queries cross-attending to the 301 Phi tokens (a Phi summary sequence)
    token   = Linear(position) + Linear(quaternion) + time embedding   (one token per pose)
    L x (cross-attention to the context, MLP), pre-LayerNorm
    eps     = Linear(token) -> 7
Pooling makes a row's cost independent of Phi's length: each pose attends to 17 tokens, not 302
(the first design, `pool = 0`, cost ~6x more per row for a similar loss; models/README.md).
`pose_tokens = 3` gives [position, quaternion, time] tokens with self-attention among them.
The condition is dropped (classifier-free guidance) by masking every Phi position out of the
cross-attention, so only the learned null token remains: one graph serves the conditional and
the unconditional pass, and both go through one ONNX call (input `cond`: 1 or 0 per row).
Training drops the condition with probability 0.3 (the authors' skeleton).

Noise schedule: cosine (Nichol & Dhariwal), T = 200 training steps, abar_0 = 1.

Reference sampler, exactly the paper's equations on a DDIM subsequence tau_K > ... > tau_1
(tau_i = round(i T / K)), with a = abar(tau_i), a' = abar(tau_{i-1}), beta = 1 - a / a':
    eps~   = clip(eps(x, k, Phi) + w_c (eps(x, k, Phi) - eps(x, k, empty)))
    x0^    = (x - sqrt(1 - a) eps~) / sqrt(a)
    g      = -beta * sum_i w_i grad_{x_k} [1 - M_i(eta_i, q(x0^))]^2  + beta * sigma_g * z_k
           =  beta * (sum_i w_i 2 (1 - M_i) grad_{x0^} M_i / sqrt(a)  + sigma_g * z_k)
    eps_k  = clip(eps~ - sqrt(1 - a) g)
    x      <- sqrt(a') (x - sqrt(1 - a) eps_k) / sqrt(a) + sqrt(1 - a') eps_k     (DDIM, eta = 0)
clip(eps) clips the x0^ that eps implies to +-3 (position, standardised) and +-1 (quaternion)
and re-derives eps from it (`sampler.clipped_eps`), the usual "clip denoised" of DDIM: with
abar_T ~ 6e-8 the first steps would otherwise amplify errors ~4000-fold.
grad_{x_k} goes through x0^ with eps~ held constant (dx0^/dx_k = 1/sqrt(a)), and
grad_{x0^} M = grad_q M * d q / d x0^ (POS_SCALE on the position, 1 on the quaternion), with
grad_q M from the exported feasibility graphs. z_k is standard normal noise given to the sampler
(so a run is reproducible from its noise). After the last step the quaternion is normalised,
the samples are scored with M1 * M2, and the best `keep` are returned in that order.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from .data import Dataset, heightmap_input
from .onnx_io import export_checked

T_STEPS = 200
PHI_TOKENS = 301
PHI_DIM = 64
INPUT_NAMES = ["x", "t", "phi", "cond"]
OUTPUT_NAMES = ["eps"]
COND_DROPOUT = 0.3


# ---------------------------------------------------------------------------------------------
# Schedule and pose representation


def alpha_bar(T: int = T_STEPS, s: float = 0.008) -> np.ndarray:
    """abar[k] for k = 0..T (abar[0] = 1), cosine schedule with betas clipped at 0.999."""
    f = lambda k: math.cos((k / T + s) / (1 + s) * math.pi / 2) ** 2
    abar = [1.0]
    for k in range(1, T + 1):
        beta = min(1.0 - f(k) / f(k - 1), 0.999)
        abar.append(abar[-1] * (1.0 - beta))
    return np.asarray(abar, dtype=np.float64)


def ddim_timesteps(K: int, T: int = T_STEPS) -> list[int]:
    """tau_1..tau_K (increasing); the sampler walks them from tau_K down to tau_1, then to 0."""
    if not 1 <= K <= T:
        raise ValueError(f"DDIM steps K={K} must lie in 1..{T}")
    return [int(round(i * T / K)) for i in range(1, K + 1)]


def canonical_quaternion(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (xyzw, last axis) flipped onto qw >= 0."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


@dataclass
class PoseNorm:
    """x = (position - offset) / scale ++ quaternion; stored with the model."""

    offset: list[float]
    scale: list[float]

    @staticmethod
    def fit(poses: np.ndarray) -> "PoseNorm":
        p = poses[:, :3].astype(np.float64)
        return PoseNorm(offset=p.mean(0).tolist(), scale=np.maximum(p.std(0), 1e-2).tolist())

    def encode(self, q: np.ndarray) -> np.ndarray:
        pos = (q[..., :3] - np.asarray(self.offset)) / np.asarray(self.scale)
        return np.concatenate([pos, canonical_quaternion(q[..., 3:])], axis=-1).astype(np.float32)

    def decode(self, x: np.ndarray) -> np.ndarray:
        """Unnormalised: the quaternion is returned as the sampler holds it (not renormalised)."""
        pos = x[..., :3] * np.asarray(self.scale) + np.asarray(self.offset)
        return np.concatenate([pos, x[..., 3:]], axis=-1)

    def dq_dx(self) -> np.ndarray:
        return np.concatenate([np.asarray(self.scale), np.ones(4)])


# ---------------------------------------------------------------------------------------------
# Network


def timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / half)
    a = t[..., None].float() * freqs
    return torch.cat([torch.sin(a), torch.cos(a)], dim=-1)


class Attention(nn.Module):
    """Multi-head attention as matmul + softmax. Queries [S, Nq, d]; keys/values [S or 1, Nk, d]."""

    def __init__(self, d: int, heads: int):
        super().__init__()
        self.h, self.dh = heads, d // heads
        self.q = nn.Linear(d, d)
        self.kv = nn.Linear(d, 2 * d)
        self.o = nn.Linear(d, d)

    def forward(self, x, ctx, bias=None):
        s, nq, d = x.shape
        q = self.q(x).reshape(s, nq, self.h, self.dh).transpose(1, 2)                 # [S,h,Nq,dh]
        k, v = self.kv(ctx).chunk(2, dim=-1)
        sk, nk = ctx.shape[0], ctx.shape[1]
        k = k.reshape(sk, nk, self.h, self.dh).permute(0, 2, 3, 1)                      # [S,h,dh,Nk]
        v = v.reshape(sk, nk, self.h, self.dh).transpose(1, 2)                          # [S,h,Nk,dh]
        att = torch.matmul(q, k) * (1.0 / math.sqrt(self.dh))                          # [S,h,Nq,Nk]
        if bias is not None:
            att = att + bias
        out = torch.matmul(torch.softmax(att, dim=-1), v)                              # [S,h,Nq,dh]
        return self.o(out.transpose(1, 2).reshape(s, nq, d))


class Block(nn.Module):
    def __init__(self, d: int, heads: int, pose_tokens: int, mlp_ratio: int):
        super().__init__()
        self.pose_tokens = pose_tokens
        self.n2, self.n3 = nn.LayerNorm(d), nn.LayerNorm(d)
        # one token per pose has nothing to attend to within the pose
        self.n1 = nn.LayerNorm(d) if pose_tokens > 1 else None
        self.self_att = Attention(d, heads) if pose_tokens > 1 else None
        self.cross_att = Attention(d, heads)
        self.mlp = nn.Sequential(nn.Linear(d, mlp_ratio * d), nn.GELU(), nn.Linear(mlp_ratio * d, d))

    def forward(self, x, ctx, bias):
        """x [S, R*P, d]: R poses of P tokens each; self-attention stays within one pose."""
        s, n, d = x.shape
        if self.self_att is not None:
            p = self.pose_tokens
            h = self.n1(x).reshape(s * n // p, p, d)
            x = x + self.self_att(h, h).reshape(s, n, d)
        x = x + self.cross_att(self.n2(x), ctx, bias)
        return x + self.mlp(self.n3(x))


class ScoreNet(nn.Module):
    """eps_theta(q_k, k, Phi). `pool` learned queries summarise the 301 Phi tokens once per call
    (cross-attention, independent of the batch), so each pose attends to `pool` + 1 tokens
    instead of 302: the per-row cost no longer scales with Phi's length.
    `pose_tokens` 3: [position, rotation, time] with self-attention among them; 1: one token
    (position and rotation embedded together, plus the time embedding), no self-attention."""

    def __init__(self, d: int = 64, heads: int = 4, layers: int = 3, phi_dim: int = PHI_DIM, T: int = T_STEPS,
                 pool: int = 16, pose_tokens: int = 1, mlp_ratio: int = 4):
        super().__init__()
        if pose_tokens not in (1, 3):
            raise ValueError(f"pose_tokens must be 1 or 3, got {pose_tokens}")
        self.d, self.T, self.pose_tokens = d, T, pose_tokens
        self.pos_in = nn.Linear(3, d)
        self.rot_in = nn.Linear(4, d)
        self.type_emb = nn.Parameter(torch.randn(pose_tokens, d) * 0.02)
        self.time_mlp = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.phi_in = nn.Linear(phi_dim, d)
        # pool 0: every pose attends to all 301 Phi tokens (the first design, kept for comparison)
        self.queries = nn.Parameter(torch.randn(1, pool, d) * 0.02) if pool > 0 else None
        self.pool_norm = nn.LayerNorm(d) if pool > 0 else None
        self.pool = Attention(d, heads) if pool > 0 else None
        self.null = nn.Parameter(torch.randn(1, 1, d) * 0.02)
        self.blocks = nn.ModuleList([Block(d, heads, pose_tokens, mlp_ratio) for _ in range(layers)])
        self.norm = nn.LayerNorm(d)
        self.out = nn.Linear(pose_tokens * d, 7)

    def context(self, phi):
        """[null, pooled Phi]: [S or 1, 1 + pool, d]."""
        p = self.phi_in(phi)
        if self.queries is None:
            pooled = p
        else:
            pooled = self.queries + self.pool(self.queries.expand(p.shape[0], -1, -1), self.pool_norm(p))
        return torch.cat([self.null.expand(p.shape[0], 1, self.d), pooled], dim=1)

    def grouped(self, x, t, phi, cond):
        """x [S,R,7], t [S,R], phi [S or 1, 301, D], cond [S,R] (1 = conditional) -> eps [S,R,7].

        Rows of group s attend to phi[s] (or all to phi[0] when phi has one row)."""
        s, r, _ = x.shape
        p = self.pose_tokens
        temb = self.time_mlp(timestep_embedding(t, self.d))                            # [S,R,d]
        if p == 3:
            tok = torch.stack([self.pos_in(x[..., :3]), self.rot_in(x[..., 3:]), temb], dim=2)
        else:
            tok = (self.pos_in(x[..., :3]) + self.rot_in(x[..., 3:]))[:, :, None, :]
        tok = (tok + self.type_emb + temb[:, :, None, :]).reshape(s, r * p, self.d)    # [S,R*P,d]
        ctx = self.context(phi)
        # cond 0: every Phi position masked out, only the null token is left
        masked = (1.0 - cond).repeat_interleave(p, dim=1)[:, None, :, None] * -1e9      # [S,1,R*P,1]
        bias = torch.cat([torch.zeros_like(masked), masked.expand(-1, -1, -1, ctx.shape[1] - 1)], dim=-1)
        for blk in self.blocks:
            tok = blk(tok, ctx, bias)
        tok = self.norm(tok).reshape(s, r, p * self.d)
        return self.out(tok)

    def forward(self, x, t, phi, cond):
        """The exported signature: x [B,7], t [B] (float step index), phi [1,301,D], cond [B]."""
        return self.grouped(x[None], t[None], phi, cond[None])[0]


# ---------------------------------------------------------------------------------------------
# Data: successful reorientation poses with their scene's Phi


@dataclass
class PoseData:
    x: np.ndarray          # [N,7] normalised poses (positives only)
    scene: np.ndarray      # [N] row into phi
    phi: np.ndarray        # [S,301,D] per data-set scene
    norm: PoseNorm
    train_scenes: np.ndarray  # scene rows with at least one positive, training split
    val_scenes: np.ndarray


def positives(ds: Dataset) -> np.ndarray:
    """Candidate rows labelled successful for both stages (M1 and M2), as ReorientBot labels them."""
    c = ds.candidates
    return np.flatnonzero((c["m1"] > 0) & (c["m2"] > 0))


def scene_split(ds: Dataset, val_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Scene rows (train, val): validation = the highest seeds, as for every other model."""
    order = np.argsort(ds.scenes["scene_seed"], kind="stable")
    n = len(order)
    n_val = max(1, int(round(n * val_fraction))) if (n >= 2 and val_fraction > 0) else 0
    return np.sort(order[:n - n_val]), np.sort(order[n - n_val:])


def pose_data(ds: Dataset, phi: np.ndarray, val_fraction: float = 0.1) -> PoseData:
    rows = positives(ds)
    if len(rows) == 0:
        raise ValueError("the data set has no successful (M1 and M2) candidates to train the diffusion model on")
    scene = ds.candidates["cand_scene"][rows].astype(np.int64)
    train_s, val_s = scene_split(ds, val_fraction)
    is_train = np.isin(scene, train_s)
    poses = ds.candidates["cand_pose"][rows].astype(np.float64)
    norm = PoseNorm.fit(poses[is_train] if is_train.any() else poses)
    have = np.unique(scene)
    return PoseData(x=norm.encode(poses), scene=scene, phi=phi, norm=norm,
                    train_scenes=np.intersect1d(train_s, have), val_scenes=np.intersect1d(val_s, have))


def scene_phi(ds: Dataset, scene_task_onnx: str | Path, text_embeddings: np.ndarray, log=print) -> np.ndarray:
    """Phi [S,301,D] of every scene from the exported scene-task network (what Rust will feed)."""
    import onnxruntime as ort

    from .scene_task import make_image

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 2
    sess = ort.InferenceSession(str(scene_task_onnx), opts, providers=["CPUExecutionProvider"])
    t0 = time.perf_counter()
    out = np.empty((ds.num_scenes, PHI_TOKENS, PHI_DIM), dtype=np.float32)
    for i in range(ds.num_scenes):
        img = make_image(ds.scenes["rgb"][i:i + 1], ds.scenes["depth"][i:i + 1])
        out[i] = sess.run(["phi"], {"image": img, "text_embedding": text_embeddings[i:i + 1]})[0][0]
    log(f"[diffusion] Phi of {ds.num_scenes} scenes from {Path(scene_task_onnx).name} in {time.perf_counter() - t0:.1f}s")
    return out


# ---------------------------------------------------------------------------------------------
# Training


@dataclass
class DiffusionConfig:
    steps: int = 6000
    scenes_per_batch: int = 32
    rows_per_scene: int = 8
    lr: float = 5e-4
    weight_decay: float = 1e-4
    seed: int = 0
    val_fraction: float = 0.1
    cond_dropout: float = COND_DROPOUT
    d: int = 64
    heads: int = 4
    layers: int = 3
    pool: int = 16
    pose_tokens: int = 1
    mlp_ratio: int = 4
    eval_every: int = 500


@dataclass
class DiffusionResult:
    model: ScoreNet
    norm: PoseNorm
    metrics: dict
    history: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    n_train_poses: int = 0
    n_val_poses: int = 0


def _batch(rng: np.random.Generator, data: PoseData, scenes: np.ndarray, by_scene: dict, cfg: DiffusionConfig):
    sel = rng.choice(scenes, size=min(cfg.scenes_per_batch, len(scenes)), replace=False)
    rows = np.stack([rng.choice(by_scene[s], size=cfg.rows_per_scene) for s in sel])     # [S,R]
    x0 = torch.from_numpy(data.x[rows])
    phi = torch.from_numpy(data.phi[sel])
    return x0, phi


def diffusion_loss(net: ScoreNet, x0, phi, abar: torch.Tensor, gen: torch.Generator, cond_dropout: float):
    s, r, _ = x0.shape
    k = torch.randint(1, net.T + 1, (s, r), generator=gen)
    noise = torch.randn(x0.shape, generator=gen)
    a = abar[k][..., None]
    xk = a.sqrt() * x0 + (1 - a).sqrt() * noise
    cond = (torch.rand((s, r), generator=gen) >= cond_dropout).float()
    return F.mse_loss(net.grouped(xk, k.float(), phi, cond), noise)


@torch.no_grad()
def validation_loss(net: ScoreNet, data: PoseData, scenes: np.ndarray, by_scene: dict, seed: int = 1234,
                    repeats: int = 4) -> float:
    """Conditional denoising loss on fixed (noise, step) draws: comparable across evaluations."""
    if len(scenes) == 0:
        return float("nan")
    net.eval()
    gen = torch.Generator().manual_seed(seed)
    abar = torch.from_numpy(alpha_bar(net.T)).float()
    total, n = 0.0, 0
    for s in scenes:
        x0 = torch.from_numpy(np.repeat(data.x[by_scene[s]], repeats, axis=0))[None]
        loss = diffusion_loss(net, x0, torch.from_numpy(data.phi[[s]]), abar, gen, 0.0)
        total += float(loss) * x0.shape[1]
        n += x0.shape[1]
    net.train()
    return total / n


def train_diffusion(data: PoseData, cfg: DiffusionConfig, log=print) -> DiffusionResult:
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    if len(data.train_scenes) == 0:
        raise ValueError("no training scene has a successful candidate")
    by_scene = {int(s): np.flatnonzero(data.scene == s) for s in np.unique(data.scene)}
    net = ScoreNet(d=cfg.d, heads=cfg.heads, layers=cfg.layers, pool=cfg.pool, pose_tokens=cfg.pose_tokens,
                   mlp_ratio=cfg.mlp_ratio)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=max(cfg.steps, 2), pct_start=0.05)
    abar = torch.from_numpy(alpha_bar(net.T)).float()
    # Without a validation scene that has a positive (tiny data sets), fall back to training scenes.
    eval_scenes = data.val_scenes if len(data.val_scenes) else data.train_scenes
    history, t0, run = [], time.perf_counter(), 0.0
    best = (float("inf"), None, 0)
    for step in range(1, cfg.steps + 1):
        x0, phi = _batch(rng, data, data.train_scenes, by_scene, cfg)
        loss = diffusion_loss(net, x0, phi, abar, gen, cfg.cond_dropout)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if step < cfg.steps:
            sched.step()
        lv = loss.item()
        run = 0.98 * run + 0.02 * lv if step > 1 else lv
        if step % cfg.eval_every == 0 or step == cfg.steps:
            vloss = validation_loss(net, data, eval_scenes, by_scene)
            row = {"step": step, "train_loss": round(run, 5), "val_loss": round(vloss, 5),
                   "seconds": round(time.perf_counter() - t0, 1)}
            history.append(row)
            improved = not (vloss >= best[0])
            if improved:
                best = (vloss, {k: v.detach().clone() for k, v in net.state_dict().items()}, step)
            log(f"[diffusion] step {step:5d}/{cfg.steps}  train_loss {run:.4f}  val_loss {vloss:.4f}"
                f"{'  *' if improved else ''}  ({row['seconds']}s)")
    if best[1] is not None:
        net.load_state_dict(best[1])
    net.eval()
    n_train = int(np.isin(data.scene, data.train_scenes).sum())
    metrics = {"val_loss": best[0], "best_step": best[2],
               "loss_on": "validation scenes" if len(data.val_scenes) else "training scenes (no validation positives)"}
    return DiffusionResult(net, data.norm, metrics, history, time.perf_counter() - t0, n_train,
                           int(len(data.scene) - n_train))


# ---------------------------------------------------------------------------------------------
# Export


def example_inputs(batch: int = 80, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(batch, 7, generator=g), torch.randint(1, T_STEPS + 1, (batch,), generator=g).float(),
            torch.randn(1, PHI_TOKENS, PHI_DIM, generator=g), (torch.arange(batch) % 2).float())


def export_onnx(net: ScoreNet, path: str | Path, inputs=None) -> Path:
    args = inputs if inputs is not None else example_inputs()
    return export_checked(net.eval(), args, path, INPUT_NAMES, OUTPUT_NAMES,
                          dynamic_shapes=[{0: "batch"}, {0: "batch"}, None, {0: "batch"}])


def check_onnx(net: ScoreNet, path: str | Path, inputs) -> float:
    """Max |ONNX Runtime - PyTorch| of eps on `inputs`."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(OUTPUT_NAMES, {n: x.numpy() for n, x in zip(INPUT_NAMES, inputs)})[0]
    with torch.no_grad():
        want = net.eval()(*inputs).numpy()
    return float(np.abs(got - want).max())


def io_spec() -> dict:
    shapes = {"x": ["batch", 7], "t": ["batch"], "phi": [1, PHI_TOKENS, PHI_DIM], "cond": ["batch"],
              "eps": ["batch", 7]}
    return {"inputs": [{"name": n, "shape": shapes[n], "dtype": "float32"} for n in INPUT_NAMES],
            "outputs": [{"name": n, "shape": shapes[n], "dtype": "float32"} for n in OUTPUT_NAMES]}


def write_metrics_json(path: str | Path, result: DiffusionResult | None, norm: PoseNorm, cfg: DiffusionConfig | None,
                       check: float | None = None, extra: dict | None = None) -> dict:
    doc = {
        "model": "diffusion",
        "onnx": "diffusion.onnx",
        **io_spec(),
        "T": T_STEPS,
        "schedule": "cosine, s = 0.008, betas clipped at 0.999",
        "pose_norm": asdict(norm),
        "rotation": "unit quaternion xyzw on the hemisphere qw >= 0 (double cover removed by canonicalisation)",
        "conventions": {
            "x": "normalised pose: ((x,y,z) - pose_norm.offset) / pose_norm.scale ++ (qx,qy,qz,qw)",
            "t": "diffusion step index k in 1..T as float",
            "phi": "scene-task network output for the request",
            "cond": "1 = conditioned on phi, 0 = unconditional (classifier-free guidance)",
        },
        "cond_dropout": cfg.cond_dropout if cfg else COND_DROPOUT,
    }
    if result is not None:
        doc.update({"validation": result.metrics, "train_seconds": round(result.seconds, 1),
                    "n_train_poses": result.n_train_poses, "n_val_poses": result.n_val_poses})
    if cfg is not None:
        doc["train_config"] = asdict(cfg)
    if check is not None:
        doc["onnx_check_max_abs_diff"] = check
    if extra:
        doc.update(extra)
    Path(path).write_text(json.dumps(doc, indent=2) + "\n")
    return doc
