"""Command line: `reorient-train feasibility ...`, `reorient-train all ...`, `reorient-train scene-task ...`,
`reorient-train text-encoder ...`."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

# Models of the full pipeline that this package does not train yet. `all` lists them, and
# does not pretend they exist.
NOT_IMPLEMENTED = [
    ("scene-task network", "image + language -> Phi, target object / segmentation / placement heads"),
    ("diffusion score network", "eps_theta(q_k, k, Phi) transformer"),
]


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

    common(sub.add_parser("feasibility", help="train the feasibility models M1 (pick) and M2 (place)"))
    common(sub.add_parser("all", help="train every implemented model (for now: M1 and M2 only)"))
    st = sub.add_parser("scene-task", help="train the scene-task network (RGB-D + sentence -> Phi + heads), from scratch")
    st.add_argument("--data", required=True, type=Path, help="data set directory (with index.json)")
    st.add_argument("--out", required=True, type=Path, help="output directory (scene_task.onnx / .json / .pt)")
    st.add_argument("--epochs", type=int, default=20, help="training epochs (default 20)")
    st.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    st.add_argument("--batch-size", type=int, default=16)
    st.add_argument("--lr", type=float, default=2e-3)
    st.add_argument("--val-fraction", type=float, default=0.1, help="fraction of scenes (highest seeds) for validation")
    st.add_argument("--holdout-template", type=int, default=7,
                    help="prompt template never trained on, reported separately on validation (-1: none)")
    st.add_argument("--time-limit", type=float, default=None,
                    help="stop after the epoch in which this many seconds of training have passed")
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


def run_scene_task(args) -> int:
    import torch

    from .data import open_dataset
    from .scene_task import (SceneTaskConfig, check_onnx, export_onnx, sentence_embeddings, split_scenes,
                             train_scene_task, write_metrics_json, _image_batch)

    torch.set_num_threads(2)
    ds = open_dataset(args.data)
    print(f"data set {args.data}: {ds.num_scenes} scenes, {len(ds.sidecars)} shards", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    emb = sentence_embeddings(ds, args.out, log=lambda s: print(s, flush=True))
    cfg = SceneTaskConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                          val_fraction=args.val_fraction,
                          holdout_template=None if args.holdout_template < 0 else args.holdout_template,
                          time_limit_s=args.time_limit)
    res = train_scene_task(ds, emb, cfg, log=lambda s: print(s, flush=True))
    onnx_path = args.out / "scene_task.onnx"
    t0 = time.perf_counter()
    _, val_idx = split_scenes(ds, cfg.val_fraction, cfg.holdout_template)
    i = int(val_idx[0]) if len(val_idx) else 0
    example = (_image_batch(ds, [i]), torch.from_numpy(emb[[i]]))
    export_onnx(res.model, onnx_path, example)
    check = check_onnx(res.model, onnx_path, example)
    torch.save(res.model.state_dict(), args.out / "scene_task.pt")
    write_metrics_json(args.out / "scene_task.json", res, ds.classes, cfg, check=check)
    (args.out / "scene_task.history.json").write_text(json.dumps(res.history, indent=1) + "\n")
    print(f"[scene-task] exported {onnx_path} ({onnx_path.stat().st_size / 1e6:.2f} MB) in "
          f"{time.perf_counter() - t0:.1f}s; ONNX vs torch max abs diff {max(check.values()):.2e}", flush=True)
    print(f"[scene-task] {res.n_train} train / {res.n_val} val scenes, {res.epochs_run} epochs, "
          f"{res.seconds:.1f}s", flush=True)
    for split, m in res.metrics.items():
        if m is None:
            print(f"  {split}: (no scenes)")
            continue
        print(f"  {split:<20} n={m['n']:>4} class {m['class_accuracy']:.3f}  mask px err {m['mask_pixel_error']:.4f}  "
              f"level {m['level_accuracy']:.3f}  face {m['face_accuracy']:.3f}  xy {m['xy_error_m'] * 1000:.1f} mm")
    return 0


def run_feasibility(args) -> list[dict]:
    import torch

    from .data import open_dataset
    from .feasibility import (MODELS, TrainConfig, check_onnx, export_onnx, full_inputs, model_tensors,
                              split_by_scene, train_model, write_model_json, EXPORT_BATCH)

    torch.set_num_threads(2)
    ds = open_dataset(args.data)
    print(f"data set {args.data}: {ds.num_scenes} scenes, {ds.num_candidates} candidates, "
          f"{len(ds.sidecars)} shards", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    cfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                      val_fraction=args.val_fraction, scene_group=args.scene_group)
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
        (args.out / f"{name}.history.json").write_text(json.dumps(res.history, indent=1) + "\n")
        print(f"[{name}] exported {onnx_path} ({method}) in {time.perf_counter() - t0:.1f}s; "
              f"ONNX vs torch: score {check['max_abs_score_diff']:.2e}, grad_q {check['max_abs_grad_diff']:.2e}",
              flush=True)
        rows.append({"model": name, "best_epoch": res.best_epoch, "seconds": res.seconds,
                     "n_train": res.n_train, "n_val": res.n_val, **res.metrics, "gradient": method})
    return rows


def _summary(rows: list[dict]) -> None:
    print()
    print("summary (validation metrics of the kept best-F1 checkpoint)")
    hdr = f"{'model':<6} {'train':>7} {'val':>6} {'pos':>5} {'epoch':>5} {'acc':>6} {'prec':>6} {'rec':>6} {'F1':>6} {'time s':>8}  gradient"
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['model']:<6} {r['n_train']:>7} {r['n_val']:>6} {r['positives']:>5} {r['best_epoch']:>5} "
              f"{r['accuracy']:>6.3f} {r['precision']:>6.3f} {r['recall']:>6.3f} {r['f1']:>6.3f} "
              f"{r['seconds']:>8.1f}  {r['gradient']}")


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "text-encoder":
        return run_text_encoder(args)
    from .data import DatasetError

    if args.command == "scene-task":
        try:
            return run_scene_task(args)
        except DatasetError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2

    try:
        rows = run_feasibility(args)
    except DatasetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    _summary(rows)
    if args.command == "all":
        print()
        print("NOT IMPLEMENTED YET (nothing was trained or exported for these):")
        for name, what in NOT_IMPLEMENTED:
            print(f"  - {name}: {what}")
        print(f"only {', '.join(r['model'] + '.onnx' for r in rows)} were written to {args.out}")
        print("(the frozen text encoder is exported separately: `reorient-train text-encoder --out models/`)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
