"""ONNX export shared by every model: the dynamo exporter, a checked graph, and checked names."""

from __future__ import annotations

import logging
import warnings
from pathlib import Path


def export_checked(module, args, path: str | Path, input_names: list[str], output_names: list[str],
                   dynamic_shapes=None) -> Path:
    """Export `module(*args)` to `path` (weights inside the file) and verify that the graph is
    valid and its inputs and outputs carry exactly the names the Rust side will look up.

    `dynamic_shapes`: one `{axis: name}` dict per input (e.g. `{0: "batch"}`), or None for fixed shapes."""
    import onnx
    import torch

    # The exporter warns that torchvision is absent (it only matters for torchvision ops).
    logging.getLogger("torch.onnx._internal.exporter._registration").setLevel(logging.ERROR)
    # Several inputs share one dynamic batch axis; the exporter says so for every one of them.
    warnings.filterwarnings("ignore", message=".*will not be used, since it shares the same shape constraints")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if dynamic_shapes is not None:
        from torch.export import Dim

        dims: dict[str, Dim] = {}
        dynamic_shapes = tuple({ax: dims.setdefault(name, Dim(name)) if isinstance(name, str) else name
                                for ax, name in spec.items()} if spec else None for spec in dynamic_shapes)
    torch.onnx.export(module, tuple(args), str(path), input_names=input_names, output_names=output_names,
                      dynamo=True, external_data=False, verbose=False, dynamic_shapes=dynamic_shapes)
    model = onnx.load(str(path))
    onnx.checker.check_model(model)
    got_in = [i.name for i in model.graph.input]
    got_out = [o.name for o in model.graph.output]
    if got_in != input_names or got_out != output_names:
        raise RuntimeError(f"{path}: exported names {got_in} -> {got_out}, expected {input_names} -> {output_names}")
    return path
