"""Reference DDIM sampler over the exported ONNX graphs (the equations are in `diffusion`).

This is the implementation the Rust sampler is checked against: it runs the very ONNX files
Rust runs, in float32 where the graphs are float32, and takes all its randomness as arrays (the
initial noise x_K and the guidance noise z_k), so a fixture of (inputs, noise, outputs) pins the
sampler down exactly. The arithmetic between the graph calls is done in float64 and rounded to
float32 at the same points where the graphs take their inputs.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .diffusion import PoseNorm, alpha_bar, canonical_quaternion, ddim_timesteps
from .feasibility import EXPORT_BATCH


@dataclass
class SamplerConfig:
    steps: int = 20            # K
    samples: int = 40          # N, drawn
    keep: int = 10             # top samples returned, ranked by M1 * M2
    w_c: float = 1.0           # classifier-free guidance weight
    w1: float = 1.0            # feasibility guidance weight of M1
    w2: float = 1.0            # ... of M2
    sigma_g: float = 0.0       # noise on the guidance term g_k
    guidance: bool = True      # feasibility guidance on/off (off: the paper's "without guidance")


# The setting the validation sweep chose (models/README.md); `reorient-train sampler` and `all`
# record it in diffusion.json's `sampler_defaults`, which the Rust planners read.
CHOSEN_SAMPLER = SamplerConfig(keep=20, w_c=1.0, w1=10.0, w2=10.0, sigma_g=1.0)


@dataclass
class Request:
    """Everything one sampling request conditions on (one scene, one task)."""

    phi: np.ndarray            # [1,301,64]
    heightmap: np.ndarray      # [128,128] metres, NaN allowed (replaced by 0)
    class_index: int
    object_pose: np.ndarray    # [7] the target's pose in the pile
    eta1: np.ndarray           # [N,6] pick grasp per sample (object frame point + normal)
    eta2: np.ndarray           # [N,6] place grasp per sample


class OnnxModels:
    """The diffusion and feasibility graphs of one `models/` directory, in ONNX Runtime."""

    def __init__(self, models_dir: str | Path, threads: int = 1):
        import onnxruntime as ort

        d = Path(models_dir)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        s = lambda name: ort.InferenceSession(str(d / name), opts, providers=["CPUExecutionProvider"])
        self.diffusion = s("diffusion.onnx")
        meta = json.loads((d / "diffusion.json").read_text())
        self.norm = PoseNorm(**meta["pose_norm"])
        self.T = int(meta["T"])
        self.feas = {m: (s(f"{m}_encoder.onnx"), s(f"{m}.onnx"), s(f"{m}_score.onnx")) for m in ("m1", "m2")}
        self.num_classes = int(self.feas["m1"][1].get_inputs()[1].shape[1])

    def eps(self, x: np.ndarray, t: np.ndarray, phi: np.ndarray, cond: np.ndarray) -> np.ndarray:
        feeds = {"x": x.astype(np.float32), "t": t.astype(np.float32), "phi": phi.astype(np.float32),
                 "cond": cond.astype(np.float32)}
        return self.diffusion.run(["eps"], feeds)[0]

    def feature(self, model: str, heightmap: np.ndarray) -> np.ndarray:
        hm = np.where(np.isfinite(heightmap), heightmap, 0.0).astype(np.float32)[None, None]
        return self.feas[model][0].run(["feature"], {"heightmap": hm})[0]

    def _feeds(self, feature, class_index, object_pose, grasp, q):
        n = len(q)
        onehot = np.zeros((n, self.num_classes), np.float32)
        onehot[:, class_index] = 1.0
        return {"feature": np.repeat(feature, n, axis=0).astype(np.float32), "class_onehot": onehot,
                "object_pose": np.repeat(np.asarray(object_pose, np.float32)[None], n, axis=0),
                "grasp": np.asarray(grasp, np.float32), "q": np.asarray(q, np.float32)}

    def score_and_grad(self, model: str, feature, class_index, object_pose, grasp, q):
        """score [N], d score / d q [N,7]; the fixed-batch graph, padded in chunks of EXPORT_BATCH."""
        n = len(q)
        scores, grads = np.empty(n, np.float32), np.empty((n, 7), np.float32)
        for i in range(0, n, EXPORT_BATCH):
            j = min(i + EXPORT_BATCH, n)
            pad = EXPORT_BATCH - (j - i)
            g = np.concatenate([grasp[i:j], np.repeat(grasp[j - 1:j], pad, axis=0)])
            qq = np.concatenate([q[i:j], np.repeat(q[j - 1:j], pad, axis=0)])
            s, gr = self.feas[model][1].run(["score", "grad_q"], self._feeds(feature, class_index, object_pose, g, qq))
            scores[i:j], grads[i:j] = s[:j - i], gr[:j - i]
        return scores, grads

    def score(self, model: str, feature, class_index, object_pose, grasp, q) -> np.ndarray:
        return self.feas[model][2].run(["score"], self._feeds(feature, class_index, object_pose, grasp, q))[0]


# Bounds of x0^ in the normalised space: +-3 standard deviations of the position, the unit
# quaternion's components. See `clipped_eps`.
X0_CLIP = np.array([3.0, 3.0, 3.0, 1.0, 1.0, 1.0, 1.0])


def clipped_eps(x: np.ndarray, eps: np.ndarray, a: float) -> np.ndarray:
    """eps with its implied x0^ = (x - sqrt(1-a) eps) / sqrt(a) clipped to X0_CLIP, re-derived as
    (x - sqrt(a) x0^) / sqrt(1-a). Standard DDIM practice ("clip denoised"): at the first steps
    of the cosine schedule abar ~ 6e-8, so x0^ amplifies any error in eps ~4000-fold (and the
    guidance term, which carries 1 / sqrt(a), more); unclipped, samples leave the table."""
    x0 = np.clip((x - np.sqrt(1 - a) * eps) / np.sqrt(a), -X0_CLIP, X0_CLIP)
    return (x - np.sqrt(a) * x0) / np.sqrt(1 - a)


@dataclass
class SampleResult:
    poses: np.ndarray      # [N,7] every sample, quaternion normalised, qw >= 0
    m1: np.ndarray         # [N] M1 score at the final pose (with the sample's eta1)
    m2: np.ndarray         # [N]
    order: np.ndarray      # [keep] sample indices, best M1 * M2 first (ties: lower index first)


def draw_noise(cfg: SamplerConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """x_K [N,7] and z [K,N,7], standard normal from numpy's PCG64 seeded with `seed`."""
    rng = np.random.default_rng(seed)
    return (rng.standard_normal((cfg.samples, 7)).astype(np.float32),
            rng.standard_normal((cfg.steps, cfg.samples, 7)).astype(np.float32))


def sample(models: OnnxModels, req: Request, cfg: SamplerConfig, x_init: np.ndarray, z: np.ndarray,
           trace: list | None = None) -> SampleResult:
    """The guided DDIM sampler. `x_init` [N,7] is x_K; `z` [K,N,7] the guidance noise."""
    n = cfg.samples
    if x_init.shape != (n, 7) or z.shape != (cfg.steps, n, 7):
        raise ValueError(f"noise shapes {x_init.shape}, {z.shape} do not match N={n}, K={cfg.steps}")
    if req.eta1.shape != (n, 6) or req.eta2.shape != (n, 6):
        raise ValueError(f"grasps {req.eta1.shape}, {req.eta2.shape}: one (6,) grasp per sample expected")
    abar = alpha_bar(models.T)
    taus = ddim_timesteps(cfg.steps, models.T)
    dq_dx = models.norm.dq_dx()
    feats = {m: models.feature(m, req.heightmap) for m in ("m1", "m2")}
    etas = {"m1": req.eta1, "m2": req.eta2}
    weights = {"m1": cfg.w1, "m2": cfg.w2}
    cond = np.concatenate([np.ones(n), np.zeros(n)]).astype(np.float32)
    x = x_init.astype(np.float64)
    for i in range(cfg.steps, 0, -1):
        k = taus[i - 1]
        a = abar[k]
        a_prev = abar[taus[i - 2]] if i > 1 else 1.0
        t = np.full(2 * n, float(k), np.float32)
        e = models.eps(np.concatenate([x, x]).astype(np.float32), t, req.phi, cond).astype(np.float64)
        eps = clipped_eps(x, e[:n] + cfg.w_c * (e[:n] - e[n:]), a)
        if cfg.guidance:
            x0 = (x - np.sqrt(1 - a) * eps) / np.sqrt(a)
            q0 = models.norm.decode(x0).astype(np.float32)
            beta = 1.0 - a / a_prev
            acc = np.zeros((n, 7))
            for m in ("m1", "m2"):
                s, grad_q = models.score_and_grad(m, feats[m], req.class_index, req.object_pose, etas[m], q0)
                acc += weights[m] * 2.0 * (1.0 - s.astype(np.float64))[:, None] * grad_q.astype(np.float64) * dq_dx
            g = beta * (acc / np.sqrt(a) + cfg.sigma_g * z[cfg.steps - i].astype(np.float64))
            eps = clipped_eps(x, eps - np.sqrt(1 - a) * g, a)
        x0 = (x - np.sqrt(1 - a) * eps) / np.sqrt(a)
        x = np.sqrt(a_prev) * x0 + np.sqrt(1 - a_prev) * eps
        if trace is not None:
            trace.append(x.astype(np.float32))
    q = models.norm.decode(x)
    q[:, 3:] = canonical_quaternion(q[:, 3:])
    q = q.astype(np.float32)
    m1 = models.score("m1", feats["m1"], req.class_index, req.object_pose, req.eta1, q)
    m2 = models.score("m2", feats["m2"], req.class_index, req.object_pose, req.eta2, q)
    prod = m1.astype(np.float64) * m2.astype(np.float64)
    order = np.lexsort((np.arange(n), -prod))[:cfg.keep]
    return SampleResult(poses=q, m1=m1, m2=m2, order=order)


def config_json(cfg: SamplerConfig) -> dict:
    return asdict(cfg)


# ---------------------------------------------------------------------------------------------
# Requests from a data set, evaluation on held-out scenes, and the parity fixture

REORIENT_AREA = ((0.25, 0.75), (-0.55, -0.25))  # x, y (shared/world layout.rs)


def request_from_dataset(ds, phi: np.ndarray, scene: int, n: int) -> Request:
    """A request for data-set scene row `scene`: its Phi, heightmap, class and pile pose, and the
    grasps of its labelled candidates, cycled to one per sample."""
    rows = np.flatnonzero(ds.candidates["cand_scene"] == scene)
    if len(rows) == 0:
        raise ValueError(f"scene row {scene} has no candidates to take grasps from")
    pick = ds.candidates["cand_pick"][rows]
    place = ds.candidates["cand_place"][rows]
    cyc = np.arange(n) % len(rows)
    return Request(phi=phi[scene:scene + 1], heightmap=ds.scenes["heightmap"][scene],
                   class_index=int(ds.scenes["target_class"][scene]),
                   object_pose=ds.scenes["object_pose"][scene].astype(np.float32),
                   eta1=pick[cyc].astype(np.float32), eta2=place[cyc].astype(np.float32))


def in_area(poses: np.ndarray, margin: float = 0.05) -> np.ndarray:
    (x0, x1), (y0, y1) = REORIENT_AREA
    x, y = poses[:, 0], poses[:, 1]
    return (x >= x0 - margin) & (x <= x1 + margin) & (y >= y0 - margin) & (y <= y1 + margin)


def evaluate(models: OnnxModels, ds, phi: np.ndarray, scenes: np.ndarray, configs: dict[str, SamplerConfig],
             seed: int = 0, log=print) -> dict:
    """Per configuration: mean M1 * M2 of all samples and of the kept ones, the share of samples in
    the reorientation area, over `scenes`; and the same score for the scenes' own labelled
    candidates (ReorientBot's grid, drawn at random) as the baseline."""
    out: dict = {}
    grid = []
    for s in scenes:
        rows = np.flatnonzero(ds.candidates["cand_scene"] == s)
        req = request_from_dataset(ds, phi, int(s), len(rows))
        f1, f2 = models.feature("m1", req.heightmap), models.feature("m2", req.heightmap)
        q = ds.candidates["cand_pose"][rows]
        grid.append(models.score("m1", f1, req.class_index, req.object_pose, req.eta1, q)
                    * models.score("m2", f2, req.class_index, req.object_pose, req.eta2, q))
    out["grid"] = {"mean_m1m2": float(np.mean(np.concatenate(grid))) if grid else float("nan")}
    for name, cfg in configs.items():
        alls, tops, area = [], [], []
        for j, s in enumerate(scenes):
            req = request_from_dataset(ds, phi, int(s), cfg.samples)
            x_init, z = draw_noise(cfg, seed + j)
            r = sample(models, req, cfg, x_init, z)
            p = r.m1 * r.m2
            alls.append(p)
            tops.append(p[r.order])
            area.append(in_area(r.poses))
        out[name] = {"config": asdict(cfg), "mean_m1m2": float(np.mean(np.concatenate(alls))),
                     "mean_m1m2_kept": float(np.mean(np.concatenate(tops))),
                     "in_area": float(np.mean(np.concatenate(area)))}
        log(f"[sampler] {name:<12} mean M1*M2 {out[name]['mean_m1m2']:.3f}  kept {out[name]['mean_m1m2_kept']:.3f}  "
            f"in area {out[name]['in_area']:.3f}")
    out["scenes"] = int(len(scenes))
    return out


def write_fixture(models: OnnxModels, req: Request, cfg: SamplerConfig, seed: int, path: str | Path) -> dict:
    """Inputs, noise and the reference output of one request, for the Rust parity test."""
    x_init, z = draw_noise(cfg, seed)
    trace: list = []
    r = sample(models, req, cfg, x_init, z, trace=trace)
    arrays = {
        "phi": req.phi.astype(np.float32), "heightmap": req.heightmap.astype(np.float32),
        "class_index": np.asarray([req.class_index], np.int32), "object_pose": req.object_pose.astype(np.float32),
        "eta1": req.eta1.astype(np.float32), "eta2": req.eta2.astype(np.float32),
        "x_init": x_init, "z": z, "x_steps": np.stack(trace),
        "poses": r.poses, "m1": r.m1, "m2": r.m2, "order": r.order.astype(np.int32),
        # float32: the Rust npz reader takes u1 / i4 / u8 / f4
        "config": np.asarray([cfg.steps, cfg.samples, cfg.keep, cfg.w_c, cfg.w1, cfg.w2, cfg.sigma_g,
                              float(cfg.guidance)], np.float32),
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)
    return {"file": path.name, "config": asdict(cfg), "seed": seed,
            "config_array": "steps, samples, keep, w_c, w1, w2, sigma_g, guidance"}
