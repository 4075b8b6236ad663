"""Reader for the data sets written by `reorient datagen`.

A data set directory holds `index.json` plus, per shard, `shard-NNNNN.npz` (the arrays) and
`shard-NNNNN.json` (a sidecar with counts, prompts and the class order). `open_dataset` reads
every shard listed in the index with numpy only and concatenates them: scene arrays along the
scene axis, candidate arrays along the candidate axis, with `cand_scene` re-indexed so it points
at a row of the concatenated scene arrays.

Nothing is cleaned here: NaN heightmap cells (unobserved) stay NaN; the model input function
(`heightmap_input`) replaces them.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT_VERSION = 3

# name -> (dtype, trailing shape); `None` in a shape means "whatever the first shard has".
SCENE_ARRAYS: dict[str, tuple[np.dtype, tuple]] = {
    "scene_seed": (np.dtype(np.uint64), ()),
    "task_index": (np.dtype(np.int32), ()),
    "target_class": (np.dtype(np.int32), ()),
    "level": (np.dtype(np.int32), ()),
    "face": (np.dtype(np.int32), ()),
    "reference": (np.dtype(np.int32), ()),
    "template": (np.dtype(np.int32), ()),
    "object_pose": (np.dtype(np.float32), (7,)),
    "placement": (np.dtype(np.float32), (7,)),
    "rgb": (np.dtype(np.uint8), (None, None, 3)),
    "depth": (np.dtype(np.float32), (None, None)),
    "mask": (np.dtype(np.uint8), (None, None)),
    "heightmap": (np.dtype(np.float32), (None, None)),
    "intrinsics": (np.dtype(np.float32), (4,)),
    "camera_pose": (np.dtype(np.float32), (7,)),
}
CANDIDATE_ARRAYS: dict[str, tuple[np.dtype, tuple]] = {
    "cand_scene": (np.dtype(np.int32), ()),
    "cand_pose": (np.dtype(np.float32), (7,)),
    "cand_pick": (np.dtype(np.float32), (6,)),
    "cand_place": (np.dtype(np.float32), (6,)),
    "cand_settled": (np.dtype(np.float32), (7,)),
    "m1": (np.dtype(np.uint8), ()),
    "m2": (np.dtype(np.uint8), ()),
    "executed": (np.dtype(np.uint8), ()),
    "exec_m1": (np.dtype(np.uint8), ()),
    "exec_m2": (np.dtype(np.uint8), ()),
    # ReorientBot's own labels of the same candidates (`reorient_train.reorientbot`).
    "rb_pickable": (np.dtype(np.uint8), ()),
    "rb_graspable": (np.dtype(np.uint8), ()),
    "rb_placable": (np.dtype(np.uint8), ()),
    "rb_reorientable": (np.dtype(np.uint8), ()),
    "rb_length": (np.dtype(np.float32), ()),
}


class DatasetError(Exception):
    """A data set that cannot be read; the message names the offending file."""

    def __init__(self, path: Path | str, message: str):
        self.path = Path(path)
        super().__init__(f"{self.path}: {message}")


@dataclass
class Dataset:
    """All shards of one data set, concatenated.

    `scenes` maps each scene array name to an array with the scene axis first; `candidates`
    maps each candidate array name to an array with the candidate axis first. `cand_scene`
    indexes rows of the scene arrays of this (concatenated) data set.
    """

    root: Path
    index: dict
    classes: list[str]
    prompts: list[str]
    scenes: dict[str, np.ndarray]
    candidates: dict[str, np.ndarray]
    sidecars: list[dict] = field(default_factory=list)
    held_out_templates: tuple[int, ...] = ()

    @property
    def num_scenes(self) -> int:
        return int(self.scenes["scene_seed"].shape[0])

    @property
    def num_candidates(self) -> int:
        return int(self.candidates["cand_scene"].shape[0])

    @property
    def num_classes(self) -> int:
        return len(self.classes)

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.scenes:
            return self.scenes[name]
        return self.candidates[name]


def _read_json(path: Path) -> dict:
    if not path.is_file():
        raise DatasetError(path, "file is missing")
    try:
        with path.open("r", encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(path, f"cannot parse JSON: {e}") from e
    if not isinstance(doc, dict):
        raise DatasetError(path, "expected a JSON object")
    return doc


def _check_version(path: Path, doc: dict) -> None:
    version = doc.get("version")
    if version != FORMAT_VERSION:
        raise DatasetError(path, f"unsupported format version {version!r} (this reader reads version {FORMAT_VERSION})")


def _require(path: Path, doc: dict, key: str):
    if key not in doc:
        raise DatasetError(path, f"missing field {key!r}")
    return doc[key]


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise DatasetError(path, "shard file is missing")
    try:
        with np.load(path, allow_pickle=False) as z:
            return {name: z[name] for name in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError, zipfile.LargeZipFile) as e:
        raise DatasetError(path, f"truncated or corrupt npz: {type(e).__name__}: {e}") from e


def _check_arrays(path: Path, arrays: dict[str, np.ndarray], spec: dict, count: int, what: str,
                  ref_shapes: dict[str, tuple]) -> None:
    for name, (dtype, tail) in spec.items():
        if name not in arrays:
            raise DatasetError(path, f"array {name!r} is missing")
        a = arrays[name]
        if a.dtype != dtype:
            raise DatasetError(path, f"array {name!r} has dtype {a.dtype}, expected {dtype}")
        if a.ndim != 1 + len(tail):
            raise DatasetError(path, f"array {name!r} has shape {a.shape}, expected {1 + len(tail)} dimensions")
        if a.shape[0] != count:
            raise DatasetError(path, f"array {name!r} has {a.shape[0]} rows but the sidecar says {count} {what}")
        for got, want in zip(a.shape[1:], tail):
            if want is not None and got != want:
                raise DatasetError(path, f"array {name!r} has shape {a.shape}, expected (N, {', '.join(map(str, tail))})")
        ref = ref_shapes.setdefault(name, a.shape[1:])
        if a.shape[1:] != ref:
            raise DatasetError(path, f"array {name!r} has per-row shape {a.shape[1:]}, other shards have {ref}")


def open_dataset(root: str | Path) -> Dataset:
    """Read `root/index.json` and every shard it lists; raise `DatasetError` naming the bad file."""
    root = Path(root)
    index_path = root / "index.json"
    if not index_path.is_file():
        raise DatasetError(index_path, "index.json is missing (data set not generated, or generation not finished)")
    index = _read_json(index_path)
    _check_version(index_path, index)
    shards = _require(index_path, index, "shards")
    if not isinstance(shards, list) or not shards:
        raise DatasetError(index_path, "index lists no shards")
    if "shard_count" in index and index["shard_count"] != len(shards):
        raise DatasetError(index_path, f"shard_count is {index['shard_count']} but {len(shards)} shards are listed")

    scene_parts: dict[str, list[np.ndarray]] = {k: [] for k in SCENE_ARRAYS}
    cand_parts: dict[str, list[np.ndarray]] = {k: [] for k in CANDIDATE_ARRAYS}
    ref_shapes: dict[str, tuple] = {}
    classes: list[str] | None = None
    prompts: list[str] = []
    sidecars: list[dict] = []
    held_out: tuple[int, ...] = ()
    scene_offset = 0

    for entry in shards:
        file = _require(index_path, entry, "file")
        npz_path = root / file
        side_path = npz_path.with_suffix(".json")
        side = _read_json(side_path)
        _check_version(side_path, side)
        n_scenes = int(_require(side_path, side, "scenes"))
        n_cands = int(_require(side_path, side, "candidates"))
        if "scenes" in entry and entry["scenes"] != n_scenes:
            raise DatasetError(side_path, f"sidecar says {n_scenes} scenes, index.json says {entry['scenes']}")
        if "candidates" in entry and entry["candidates"] != n_cands:
            raise DatasetError(side_path, f"sidecar says {n_cands} candidates, index.json says {entry['candidates']}")
        side_classes = list(_require(side_path, side, "classes"))
        if classes is None:
            classes = side_classes
        elif side_classes != classes:
            raise DatasetError(side_path, "class order differs from the first shard's")
        held = tuple(int(t) for t in _require(side_path, side, "held_out_templates"))
        if sidecars and held != held_out:
            raise DatasetError(side_path, f"held_out_templates {list(held)} differ from the first shard's {list(held_out)}")
        held_out = held
        side_prompts = list(side.get("prompts", []))
        if len(side_prompts) != n_scenes:
            raise DatasetError(side_path, f"{len(side_prompts)} prompts for {n_scenes} scenes")

        arrays = _read_npz(npz_path)
        _check_arrays(npz_path, arrays, SCENE_ARRAYS, n_scenes, "scenes", ref_shapes)
        _check_arrays(npz_path, arrays, CANDIDATE_ARRAYS, n_cands, "candidates", ref_shapes)
        cs = arrays["cand_scene"]
        if cs.size and (cs.min() < 0 or cs.max() >= n_scenes):
            raise DatasetError(npz_path, f"cand_scene out of range [0, {n_scenes})")
        seeds = side.get("seeds")
        ss = arrays["scene_seed"]
        if isinstance(seeds, list) and len(seeds) == 2 and ss.size and (
                int(ss.min()) < int(seeds[0]) or int(ss.max()) >= int(seeds[1])):
            raise DatasetError(npz_path, f"scene_seed outside the sidecar's seed range {seeds}")
        tc = arrays["target_class"]
        if tc.size and (tc.min() < 0 or tc.max() >= len(classes)):
            raise DatasetError(npz_path, f"target_class out of range [0, {len(classes)})")

        for k in SCENE_ARRAYS:
            scene_parts[k].append(arrays[k])
        for k in CANDIDATE_ARRAYS:
            a = arrays[k]
            if k == "cand_scene":
                a = a + np.int32(scene_offset)
            cand_parts[k].append(a)
        prompts.extend(side_prompts)
        sidecars.append(side)
        scene_offset += n_scenes

    scenes = {k: np.concatenate(v, axis=0) for k, v in scene_parts.items()}
    cands = {k: np.concatenate(v, axis=0) for k, v in cand_parts.items()}
    return Dataset(root=root, index=index, classes=classes or [], prompts=prompts, scenes=scenes,
                   candidates=cands, sidecars=sidecars, held_out_templates=held_out)


def heightmap_input(heightmap: np.ndarray) -> np.ndarray:
    """Model input from raw heightmaps [..., H, W]: NaN (unobserved) -> 0, float32."""
    return np.nan_to_num(heightmap.astype(np.float32, copy=False), nan=0.0, posinf=0.0, neginf=0.0)
