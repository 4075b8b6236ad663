"""Parity fixtures for the Rust side (`shared/models/tests/`): inputs and Python's outputs.

- `fixtures/text_encoder.json`: sentences, their token ids and embeddings from `TextEncoder`.
- `fixtures/scene_task.npz`: one data-set frame (rgb, depth), its sentence embedding, and the
  scene-task network's outputs from ONNX Runtime on Python's preprocessing (`make_image`).
- `fixtures/sampler.npz` is written by `sampler.write_fixture`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SENTENCES = [
    "Reorient the sugar box to face right and place it on the middle shelf",
    "place the banana on the top shelf",
    "Put the heaviest object on the bottom shelf facing front.",
    "",
    "mustard bottle, top shelf, label to the left",
]


def write_text_fixture(encoder, path: Path) -> dict:
    from .text_encoder import tokenize

    ids = [tokenize(encoder.tokenizer, [s])[0][0].tolist() for s in SENTENCES]
    emb = encoder(SENTENCES)
    doc = {"sentences": SENTENCES, "ids": ids, "embeddings": emb.astype(float).round(7).tolist()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc) + "\n")
    return {"file": path.name, "sentences": len(SENTENCES)}


def write_scene_task_fixture(ds, scene: int, embedding: np.ndarray, onnx_path: Path, path: Path) -> dict:
    import onnxruntime as ort

    from .scene_task import OUTPUT_NAMES, make_image

    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    rgb, depth = ds.scenes["rgb"][scene], ds.scenes["depth"][scene]
    outs = sess.run(OUTPUT_NAMES, {"image": make_image(rgb[None], depth[None]),
                                   "text_embedding": embedding[None].astype(np.float32)})
    arrays = {"rgb": rgb, "depth": depth.astype(np.float32), "embedding": embedding.astype(np.float32),
              **{n: o[0].astype(np.float32) for n, o in zip(OUTPUT_NAMES, outs)}}
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)
    return {"file": path.name, "scene_seed": int(ds.scenes["scene_seed"][scene]),
            "task_index": int(ds.scenes["task_index"][scene]), "prompt": ds.prompts[scene]}
