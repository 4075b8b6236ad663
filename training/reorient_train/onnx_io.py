"""ONNX export shared by every model: the dynamo exporter, a checked graph, and checked names."""

from __future__ import annotations

import logging
from pathlib import Path


def export_checked(module, args, path: str | Path, input_names: list[str], output_names: list[str]) -> Path:
    """Export `module(*args)` to `path` (weights inside the file) and verify that the graph is
    valid and its inputs and outputs carry exactly the names the Rust side will look up."""
    import onnx
    import torch

    # The exporter warns that torchvision is absent (it only matters for torchvision ops).
    logging.getLogger("torch.onnx._internal.exporter._registration").setLevel(logging.ERROR)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(module, tuple(args), str(path), input_names=input_names, output_names=output_names,
                      dynamo=True, external_data=False, verbose=False)
    model = onnx.load(str(path))
    onnx.checker.check_model(model)
    got_in = [i.name for i in model.graph.input]
    got_out = [o.name for o in model.graph.output]
    if got_in != input_names or got_out != output_names:
        raise RuntimeError(f"{path}: exported names {got_in} -> {got_out}, expected {input_names} -> {output_names}")
    return path
