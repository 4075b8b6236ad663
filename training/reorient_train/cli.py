"""Command line: `reorient-train all | scene-task | feasibility | reorientbot | diffusion | sampler | manifest |
text-encoder`.

`all` runs, in order: the text encoder export (only when `--out` has none), the scene-task
network, M1 and M2, ReorientBot's two networks, the diffusion model (conditioned on the exported scene-task network's Phi),
the sampler evaluation with its parity fixture, and the manifest.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from .sampler import CHOSEN_SAMPLER

# The repository this package lives in (its training commit is recorded in the manifest).
REPO = Path(__file__).resolve().parents[2]

def _templates(text: str) -> tuple[int, ...]:
    """`--holdout-templates`: 'none' or comma-separated template indices."""
    if text.strip().lower() == "none":
        return ()
    try:
        return tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither 'none' nor comma-separated template indices")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reorient-train", description="Train the reorient models and export them to ONNX.")
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp):
        sp.add_argument("--data", required=True, type=Path, help="data set directory (with index.json)")
        sp.add_argument("--out", required=True, type=Path, help="output directory for .onnx / .json / .pt")
        sp.add_argument("--epochs", type=int, default=200, help="training epochs per model (default 200)")
        sp.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
        sp.add_argument("--batch-size", type=int, default=256)
        sp.add_argument("--lr", type=float, default=1e-3)
        sp.add_argument("--val-fraction", type=float, default=0.1, help="fraction of scenes (highest seeds) for validation")
        sp.add_argument("--scene-group", type=int, default=8,
                        help="shuffle candidates in runs of up to N per scene (CNN runs once per scene in a batch); 1 = uniform")
        sp.add_argument("--models", default="m1,m2", help="comma-separated subset of m1,m2")
        sp.add_argument("--threads", type=int, default=2, help="PyTorch threads (default 2)")

    common(sub.add_parser("feasibility", help="train the feasibility models M1 (pick) and M2 (place)"))
    rb = sub.add_parser("reorientbot", help="train ReorientBot's pickable (stage 1) and reorientable (stage 2) networks")
    common(rb)
    rb.set_defaults(models="rb_pickable,rb_reorientable", epochs=20)

    def scene_task_args(sp, prefix=""):
        sp.add_argument(f"--{prefix}epochs", type=int, default=30,
                        help="scene-task training epochs (default 30, as the committed model: "
                             "on the 2560-scene data set as many steps as 60 epochs of 1280 scenes)")
        sp.add_argument(f"--{prefix}batch-size", type=int, default=16)
        sp.add_argument(f"--{prefix}lr", type=float, default=2e-3)
        sp.add_argument("--holdout-templates", type=_templates, default=None,
                        help="prompt templates never trained on, reported separately on validation: "
                             "comma-separated indices or 'none' (default: the data set's held-out family)")
        sp.add_argument("--time-limit", type=float, default=None,
                        help="stop scene-task training after the epoch in which this many seconds have passed")

    def diffusion_args(sp):
        sp.add_argument("--diffusion-steps", type=int, default=6000,
                        help="diffusion optimiser steps (default 6000, as the committed model)")
        sp.add_argument("--diffusion-width", type=int, default=64, help="score network width (default 64)")
        sp.add_argument("--diffusion-layers", type=int, default=3, help="score network blocks (default 3)")
        sp.add_argument("--diffusion-pool", type=int, default=16,
                        help="learned queries summarising Phi once per call; 0 = attend to all 301 tokens (default 16)")
        sp.add_argument("--diffusion-tokens", type=int, choices=(1, 3), default=1,
                        help="tokens per pose: 1 joint, or 3 (position, rotation, time) with self-attention (default 1)")
        sp.add_argument("--eval-scenes", type=int, default=32, help="validation scenes for the sampler evaluation")

    al = sub.add_parser("all", help="train every model and write the manifest (see the module doc)")
    common(al)
    al.set_defaults(epochs=20)
    scene_task_args(al, "scene-task-")
    diffusion_args(al)
    def data_out(sp, out_help, seed=True):
        sp.add_argument("--data", required=True, type=Path, help="data set directory (with index.json)")
        sp.add_argument("--out", required=True, type=Path, help=out_help)
        if seed:
            sp.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
        sp.add_argument("--val-fraction", type=float, default=0.1,
                        help="fraction of scenes (highest seeds) for validation")

    def sampler_args(sp):
        d = CHOSEN_SAMPLER
        sp.add_argument("--w-c", type=float, default=d.w_c,
                        help=f"classifier-free guidance weight to record as the default (default {d.w_c}, the sweep's)")
        sp.add_argument("--w-feas", type=float, default=d.w1,
                        help=f"feasibility guidance weight w1 = w2 to record (default {d.w1})")
        sp.add_argument("--sigma-g", type=float, default=d.sigma_g,
                        help=f"guidance noise scale to record (default {d.sigma_g})")
        sp.add_argument("--keep", type=int, default=d.keep,
                        help=f"samples the planner tries, best M1 * M2 first, to record (default {d.keep} of {d.samples})")

    sampler_args(al)
    st = sub.add_parser("scene-task", help="train the scene-task network (RGB-D + sentence -> Phi + heads), from scratch")
    data_out(st, "output directory (scene_task.onnx / .json / .pt)")
    scene_task_args(st)
    df = sub.add_parser("diffusion", help="train the diffusion score network on Phi of OUT/scene_task.onnx")
    data_out(df, "models directory: reads scene_task.onnx, writes diffusion.*")
    df.add_argument("--threads", type=int, default=2, help="PyTorch threads (default 2)")
    diffusion_args(df)
    sm = sub.add_parser("sampler", help="evaluate the reference sampler on validation scenes, write the parity fixture")
    data_out(sm, "models directory (all ONNX files)", seed=False)
    sm.add_argument("--eval-scenes", type=int, default=32, help="validation scenes for the sampler evaluation")
    sampler_args(sm)
    mf = sub.add_parser("manifest", help="write OUT/manifest.toml from the model files and their JSON")
    mf.add_argument("--data", required=True, type=Path, help="the data set the models were trained on")
    mf.add_argument("--out", required=True, type=Path, help="models directory")
    mf.add_argument("--training-commit", default=None,
                    help="the commit that trained the models `all` trained, for the manifest's top line "
                         "(default: the repository's now); a model trained alone names its own")
    te = sub.add_parser("text-encoder",
                        help="export the frozen all-MiniLM-L6-v2 sentence encoder to ONNX (int8) + tokenizer.json")
    te.add_argument("--out", required=True, type=Path, help="output directory (the repo's models/)")
    te.add_argument("--quantization", choices=["weight-int8", "dynamic-int8", "none"], default="weight-int8",
                    help="weight-int8 (default, ~23 MB, cos ~0.999, batch-independent); dynamic-int8 "
                         "(onnxruntime quantize_dynamic, ~23 MB, cos ~0.96, one sentence per call); none (fp32, ~91 MB)")
    te.add_argument("--keep-fp32", action="store_true", help="also write text_encoder_fp32.onnx (not for committing)")
    te.add_argument("--sentence", action="append", default=None,
                    help="sentence for the fp32-vs-int8 cosine check (repeatable; default: built-in list)")
    return p


def run_text_encoder(args) -> int:
    from .text_encoder import EXAMPLE_SENTENCES, build

    t0 = time.perf_counter()
    res = build(args.out, sentences=args.sentence or EXAMPLE_SENTENCES, quantization=args.quantization,
                keep_fp32=args.keep_fp32, log=lambda s: print(s, flush=True))
    print(f"text encoder written to {args.out} in {time.perf_counter() - t0:.1f}s "
          f"(timings {res['timings']})", flush=True)
    return 0


def _command() -> str:
    """This run's command line, with the data and output paths as placeholders (no machine paths)."""
    if not sys.argv[0].endswith("reorient-train"):
        return ""
    args, out = sys.argv[1:], []
    for i, a in enumerate(args):
        prev = args[i - 1] if i else ""
        out.append("DATA" if prev == "--data" else "models/" if prev == "--out" else a)
    return "reorient-train " + " ".join(out)


def _stamp(json_path: Path, data_dir: Path) -> None:
    """Add the command line, the data set it trained on and the commit that trained it to a
    model's JSON (the manifest collects them): models retrained one at a time may come from
    different data sets and commits."""
    from .manifest import dataset_summary, git_commit

    doc = json.loads(json_path.read_text())
    cmd = _command()
    if cmd:
        doc["command"] = cmd
    doc["dataset"] = dataset_summary(data_dir)
    # The manifest's own commit is that of its last writing; a model trained alone names its own.
    doc["training_commit"] = git_commit(REPO, json_path.parent)
    json_path.write_text(json.dumps(doc, indent=2) + "\n")


def _encoder(out: Path):
    """The text encoder in `out` when it has one (the models the manifest will describe), else the repo's."""
    from .text_encoder import ONNX_NAME, TOKENIZER_NAME, TextEncoder

    if (out / ONNX_NAME).is_file() and (out / TOKENIZER_NAME).is_file():
        return TextEncoder(out / ONNX_NAME, out / TOKENIZER_NAME)
    return TextEncoder()


def run_scene_task(args, epochs: int, batch_size: int, lr: float) -> int:
    import torch

    from .data import open_dataset
    from .scene_task import (SceneTaskConfig, check_onnx, export_onnx, sentence_embeddings, split_scenes,
                             train_scene_task, write_metrics_json, _image_batch)

    torch.set_num_threads(2)
    ds = open_dataset(args.data)
    print(f"data set {args.data}: {ds.num_scenes} scenes, {len(ds.sidecars)} shards", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    emb = sentence_embeddings(ds, args.out, encoder=_encoder(args.out), log=lambda s: print(s, flush=True))
    cfg = SceneTaskConfig(epochs=epochs, batch_size=batch_size, lr=lr, seed=args.seed,
                          val_fraction=args.val_fraction,
                          holdout_templates=args.holdout_templates,
                          time_limit_s=args.time_limit)
    res = train_scene_task(ds, emb, cfg, log=lambda s: print(s, flush=True))
    onnx_path = args.out / "scene_task.onnx"
    t0 = time.perf_counter()
    _, val_idx = split_scenes(ds, cfg.val_fraction, cfg.holdout_templates)
    i = int(val_idx[0]) if len(val_idx) else 0
    example = (_image_batch(ds, [i]), torch.from_numpy(emb[[i]]))
    export_onnx(res.model, onnx_path, example)
    check = check_onnx(res.model, onnx_path, example)
    torch.save(res.model.state_dict(), args.out / "scene_task.pt")
    write_metrics_json(args.out / "scene_task.json", res, ds.classes, cfg, check=check)
    _stamp(args.out / "scene_task.json", args.data)
    (args.out / "scene_task.history.json").write_text(json.dumps(res.history, indent=1) + "\n")
    print(f"[scene-task] exported {onnx_path} ({onnx_path.stat().st_size / 1e6:.2f} MB) in "
          f"{time.perf_counter() - t0:.1f}s; ONNX vs torch max abs diff {max(check.values()):.2e}", flush=True)
    print(f"[scene-task] {res.n_train} train / {res.n_val} val scenes, {res.epochs_run} epochs, "
          f"{res.seconds:.1f}s", flush=True)
    for split, m in res.metrics.items():
        if m is None:
            print(f"  {split}: (no scenes)")
            continue
        print(f"  {split:<20} n={m['n']:>4} class {m['class_accuracy']:.3f}  mask px err {m['mask_pixel_error']:.4f}  IoU {m['mask_iou']:.3f}  "
              f"level {m['level_accuracy']:.3f}  face {m['face_accuracy']:.3f}  "
              f"height err {m['height_error_m'] * 1000:.1f} mm  yaw err {m['yaw_error_rad']:.3f} rad")
    return 0


def _scene_phi(ds, out: Path):
    from .diffusion import scene_phi
    from .scene_task import sentence_embeddings

    st = out / "scene_task.onnx"
    if not st.is_file():
        raise SystemExit(f"{st}: missing; the diffusion model is conditioned on the scene-task network's Phi "
                         "(run `reorient-train scene-task` first)")
    emb = sentence_embeddings(ds, out, encoder=_encoder(out), log=lambda s: print(s, flush=True))
    return scene_phi(ds, st, emb, log=lambda s: print(s, flush=True))


def run_diffusion(args) -> int:
    import torch

    from .data import open_dataset
    from .diffusion import (DiffusionConfig, check_onnx, example_inputs, export_onnx, pose_data, train_diffusion,
                            write_metrics_json)

    torch.set_num_threads(getattr(args, "threads", 2))
    ds = open_dataset(args.data)
    args.out.mkdir(parents=True, exist_ok=True)
    data = pose_data(ds, _scene_phi(ds, args.out), args.val_fraction)
    print(f"[diffusion] {len(data.x)} successful poses in {len(np.unique(data.scene))} scenes "
          f"({len(data.train_scenes)} train, {len(data.val_scenes)} val)", flush=True)
    cfg = DiffusionConfig(steps=args.diffusion_steps, seed=args.seed, val_fraction=args.val_fraction,
                          eval_every=max(1, min(500, args.diffusion_steps)), d=args.diffusion_width,
                          layers=args.diffusion_layers, pool=args.diffusion_pool, pose_tokens=args.diffusion_tokens)
    res = train_diffusion(data, cfg, log=lambda s: print(s, flush=True))
    path = args.out / "diffusion.onnx"
    inputs = example_inputs()
    export_onnx(res.model, path, inputs)
    check = check_onnx(res.model, path, inputs)
    torch.save(res.model.state_dict(), args.out / "diffusion.pt")
    write_metrics_json(args.out / "diffusion.json", res, res.norm, cfg, check=check)
    _stamp(args.out / "diffusion.json", args.data)
    (args.out / "diffusion.history.json").write_text(json.dumps(res.history, indent=1) + "\n")
    print(f"[diffusion] exported {path} ({path.stat().st_size / 1e6:.2f} MB); ONNX vs torch max abs diff {check:.2e}; "
          f"{res.n_train_poses} train poses, {res.seconds:.1f}s", flush=True)
    return 0


def run_sampler(args) -> int:
    from .data import open_dataset
    from .diffusion import scene_split
    from .sampler import OnnxModels, SamplerConfig, evaluate, request_from_dataset, write_fixture

    ds = open_dataset(args.data)
    phi = _scene_phi(ds, args.out)
    models = OnnxModels(args.out)
    _, val = scene_split(ds, args.val_fraction)
    scenes = val[:args.eval_scenes]
    base = SamplerConfig(keep=args.keep, w_c=args.w_c, w1=args.w_feas, w2=args.w_feas, sigma_g=args.sigma_g)
    configs = {
        "unguided": SamplerConfig(keep=base.keep, w_c=base.w_c, guidance=False),
        "guided": base,
    }
    t0 = time.perf_counter()
    res = evaluate(models, ds, phi, scenes, configs, log=lambda s: print(s, flush=True))
    res["seconds"] = round(time.perf_counter() - t0, 1)
    fixture = write_fixture(models, request_from_dataset(ds, phi, int(scenes[0]) if len(scenes) else 0, base.samples),
                            base, seed=7, path=args.out / "fixtures" / "sampler.npz")
    meta_path = args.out / "diffusion.json"
    doc = json.loads(meta_path.read_text())
    doc["sampler"] = {k: (v if not isinstance(v, dict) or "config" not in v else
                          {kk: vv for kk, vv in v.items() if kk != "config"}) for k, v in res.items()}
    doc["sampler_defaults"] = configs["guided"].__dict__
    doc["parity_fixture"] = fixture
    meta_path.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"[sampler] {res['scenes']} validation scenes, grid candidates mean M1*M2 {res['grid']['mean_m1m2']:.3f}; "
          f"fixture {args.out / 'fixtures' / 'sampler.npz'} ({res['seconds']}s)", flush=True)
    return 0


def run_manifest(args, commit: str | None = None) -> int:
    from .data import open_dataset
    from .diffusion import scene_split
    from .fixtures import write_scene_task_fixture, write_text_fixture
    from .manifest import write_manifest
    from .scene_task import sentence_embeddings

    ds = open_dataset(args.data)
    enc = _encoder(args.out)
    write_text_fixture(enc, args.out / "fixtures" / "text_encoder.json")
    emb = sentence_embeddings(ds, args.out, encoder=enc, log=lambda s: print(s, flush=True))
    _, val = scene_split(ds, 0.1)
    scene = int(val[0]) if len(val) else 0
    write_scene_task_fixture(ds, scene, emb[scene], args.out / "scene_task.onnx",
                             args.out / "fixtures" / "scene_task.npz")
    path = write_manifest(args.out, args.data, REPO, commit)
    print(f"manifest written to {path}", flush=True)
    return 0


def run_feasibility(args) -> list[dict]:
    import torch

    from .data import open_dataset
    from .feasibility import (MODELS, TrainConfig, check_onnx, export_onnx, full_inputs, model_tensors,
                              split_by_scene, train_model, write_model_json, EXPORT_BATCH)

    torch.set_num_threads(getattr(args, "threads", 2))
    ds = open_dataset(args.data)
    print(f"data set {args.data}: {ds.num_scenes} scenes, {ds.num_candidates} candidates, "
          f"{len(ds.sidecars)} shards", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    cfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                      val_fraction=args.val_fraction, scene_group=args.scene_group,
                      threads=getattr(args, "threads", 2))
    rows = []
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    for name in models:
        if name not in MODELS:
            raise SystemExit(f"unknown model {name!r}; choose from {', '.join(MODELS)}")
        res = train_model(ds, name, cfg, log=lambda s: print(s, flush=True))
        onnx_path = args.out / f"{name}.onnx"
        t0 = time.perf_counter()
        method = export_onnx(res.model, onnx_path, log=lambda s: print(s, flush=True))
        # Check the export on real validation rows (or training rows if there is no validation set).
        _, val_idx = split_by_scene(ds, cfg.val_fraction)
        idx = val_idx if len(val_idx) else list(range(ds.num_candidates))
        idx = [idx[i % len(idx)] for i in range(EXPORT_BATCH)]
        check = check_onnx(res.model, onnx_path, full_inputs(model_tensors(ds, name), idx))
        torch.save(res.model.state_dict(), args.out / f"{name}.pt")
        write_model_json(args.out / f"{name}.json", name, res, ds.classes, method, cfg, check=check)
        _stamp(args.out / f"{name}.json", args.data)
        (args.out / f"{name}.history.json").write_text(json.dumps(res.history, indent=1) + "\n")
        print(f"[{name}] exported {onnx_path} ({method}) in {time.perf_counter() - t0:.1f}s; "
              f"ONNX vs torch: score {check['max_abs_score_diff']:.2e}, grad_q {check['max_abs_grad_diff']:.2e}",
              flush=True)
        rows.append({"model": name, "best_epoch": res.best_epoch, "seconds": res.seconds,
                     "n_train": res.n_train, "n_val": res.n_val, **res.metrics, "gradient": method})
    return rows


def run_reorientbot(args) -> list[dict]:
    import torch

    from .data import open_dataset
    from .feasibility import TrainConfig, split_by_scene
    from .reorientbot import MODELS, Tensors, check_onnx, export_onnx, train, write_model_json

    threads = getattr(args, "threads", 2)
    torch.set_num_threads(threads)
    ds = open_dataset(args.data)
    args.out.mkdir(parents=True, exist_ok=True)
    cfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                      val_fraction=args.val_fraction, scene_group=args.scene_group, threads=threads)
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        raise SystemExit(f"unknown model {unknown[0]!r}; choose from {', '.join(MODELS)}")
    rows = []
    for name in models:
        net, metrics, epoch, history, seconds, n_train, n_val = train(ds, name, cfg,
                                                                       log=lambda s: print(s, flush=True))
        export_onnx(net, args.out, name)
        # Checked on a validation scene's request with the grasps and poses of 16 candidates.
        _, val_idx = split_by_scene(ds, cfg.val_fraction)
        idx = val_idx if len(val_idx) else np.arange(ds.num_candidates)
        t = Tensors(ds, name)
        check = check_onnx(net, args.out, name, t, int(t.scene[int(idx[0])]), np.resize(idx, 16))
        torch.save(net.state_dict(), args.out / f"{name}.pt")
        write_model_json(args.out / f"{name}.json", name, ds.classes, metrics, epoch, seconds, n_train, n_val,
                         cfg, check)
        _stamp(args.out / f"{name}.json", args.data)
        (args.out / f"{name}.history.json").write_text(json.dumps(history, indent=1) + "\n")
        print(f"[{name}] exported; ONNX vs torch {check}", flush=True)
        rows.append({"model": name, "best_epoch": epoch, "seconds": seconds, "n_train": n_train, "n_val": n_val,
                     **{k: v for k, v in metrics.items() if not isinstance(v, dict)}, "gradient": "-"})
    return rows


def run_reorientbot_all(args) -> list[dict]:
    """`all`'s step: its `--models` names M1 and M2, so ReorientBot's two are named here."""
    import copy

    rb_args = copy.copy(args)
    rb_args.models = "rb_pickable,rb_reorientable"
    return run_reorientbot(rb_args)


def _summary(rows: list[dict]) -> None:
    print()
    print("summary (validation metrics of the kept best-F1 checkpoint)")
    hdr = f"{'model':<16} {'train':>7} {'val':>6} {'pos':>5} {'epoch':>5} {'acc':>6} {'prec':>6} {'rec':>6} {'F1':>6} {'time s':>8}  gradient"
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['model']:<16} {r['n_train']:>7} {r['n_val']:>6} {r['positives']:>5} {r['best_epoch']:>5} "
              f"{r['accuracy']:>6.3f} {r['precision']:>6.3f} {r['recall']:>6.3f} {r['f1']:>6.3f} "
              f"{r['seconds']:>8.1f}  {r['gradient']}")


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "text-encoder":
        return run_text_encoder(args)
    from .data import DatasetError
    from .manifest import ManifestError

    try:
        if args.command == "scene-task":
            return run_scene_task(args, args.epochs, args.batch_size, args.lr)
        if args.command == "diffusion":
            return run_diffusion(args)
        if args.command == "sampler":
            return run_sampler(args)
        if args.command == "manifest":
            return run_manifest(args, args.training_commit)
        if args.command == "feasibility":
            _summary(run_feasibility(args))
            return 0
        if args.command == "reorientbot":
            _summary(run_reorientbot(args))
            return 0
        # all: the commit is read before anything is written, so it is the code that trained.
        from .manifest import git_commit

        commit = git_commit(REPO, args.out)
        t0 = time.perf_counter()
        times = {}
        if not (args.out / "text_encoder.onnx").is_file():
            from .text_encoder import EXAMPLE_SENTENCES, build

            build(args.out, sentences=EXAMPLE_SENTENCES, log=lambda s: print(s, flush=True))
            times["text encoder export"] = time.perf_counter() - t0
        for name, step in [
            ("scene-task", lambda: run_scene_task(args, args.scene_task_epochs, args.scene_task_batch_size,
                                                  args.scene_task_lr)),
            ("feasibility M1, M2", lambda: _summary(run_feasibility(args))),
            ("ReorientBot's networks", lambda: _summary(run_reorientbot_all(args))),
            ("diffusion", lambda: run_diffusion(args)),
            ("sampler evaluation", lambda: run_sampler(args)),
            ("manifest", lambda: run_manifest(args, commit)),
        ]:
            t = time.perf_counter()
            step()
            times[name] = time.perf_counter() - t
        print()
        print(f"{'step':<24} {'seconds':>8}")
        print("-" * 33)
        for k, v in times.items():
            print(f"{k:<24} {v:>8.1f}")
        print(f"{'total':<24} {time.perf_counter() - t0:>8.1f}")
        return 0
    except (DatasetError, ManifestError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
