"""Model files: the container every model kind is saved in.

Format version 2 (``.npz``, read with ``allow_pickle=False``, written atomically)::

    <array name>  float64   the kind's learned arrays (e.g. weights (n, P))
    meta          0-d str   JSON: {"format_version": 2, "kind": str, "n": int, "Tp": float,
                                   "params": {every stored hyperparameter},
                                   "state": {the kind's learned JSON state},
                                   "robodyn_version": str}

Version 1 files (NIIM and IIM of robodyn 0.1: ``architecture``, ``hyperparameters``,
``scaling`` and ``training`` at the top of meta) still load: they are read as version 2
with the settings they recorded, the others at their defaults.

This module knows the container, not the estimators: :func:`robodyn.models.load_model`
turns what :func:`read_model_file` returns into a model.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import ModelFileError
from .atomic import atomic_write, check_writable
from .meta import dumps_json, get, parse_json_object
from .npz import NpzLimits, read_npz

__all__ = ["FORMAT_VERSION", "MAX_JOINTS", "ModelFile", "read_model_file", "write_model_file"]

FORMAT_VERSION = 2
#: Format versions this robodyn reads.
READABLE_VERSIONS = (1, 2)
#: The most joints a model file may declare.
MAX_JOINTS = 64
#: Bounds on a model file: arrays of at most 512 MiB each, 1 GiB in all.
#: Only float arrays and the meta text are accepted (complex, int, bool, str weights are not).
MODEL_LIMITS = NpzLimits(max_array_bytes=512 * 2**20, max_total_bytes=2**30, max_members=32, allowed_kinds="fU")


@dataclass(frozen=True)
class ModelFile:
    """What a model file holds: kind, n, Tp (s), params, state and the float arrays."""

    kind: str
    n: int
    Tp: float
    params: dict[str, Any]
    state: dict[str, Any]
    arrays: dict[str, np.ndarray]
    format_version: int


def write_model_file(path, *, kind: str, n: int, Tp: float, params: dict[str, Any],
                     state: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    """Write a model file (format version 2) to ``path`` (must end in .npz), atomically."""
    path = Path(path)
    if path.suffix.lower() != ".npz":
        raise ModelFileError(f"{path}: model files are .npz; fix: name the output with a .npz extension")
    check_writable(path)
    meta = {"format_version": FORMAT_VERSION, "kind": kind, "n": int(n), "Tp": float(Tp),
            "params": params, "state": state, "robodyn_version": __version__}
    buffer = io.BytesIO()
    np.savez(buffer, meta=np.array(dumps_json(meta)),
             **{name: np.asarray(a, dtype=np.float64) for name, a in arrays.items()})
    atomic_write(path, lambda handle: handle.write(buffer.getvalue()))


def _upgrade_v1(meta: dict[str, Any], source: str) -> dict[str, Any]:
    """A version 1 meta (robodyn 0.1's NIIM/IIM) in the version 2 layout."""
    arch = get(meta, "architecture", dict, required=True, source=source, error=ModelFileError)
    hyper = get(meta, "hyperparameters", dict, default={}, source=source, error=ModelFileError)
    params = {"hidden": arch.get("hidden"), "activation": arch.get("activation")}
    for key in ("epochs", "seed", "scaling"):
        if key in hyper:
            params[key] = hyper[key]
    state = {"architecture": arch, "scaling": meta.get("scaling", {}), "training": meta.get("training", {})}
    return {**meta, "params": params, "state": state}


def read_model_file(path) -> ModelFile:
    """Read and check a model file's container (not yet the kind's own state).

    Raises
    ------
    ModelFileError
        The file is missing, not an npz, holds non-float arrays or pickled data, its meta is
        not a valid JSON object of the schema above, its version is unknown, or its sizes
        exceed :data:`MODEL_LIMITS`. One line, naming the file and the fix.
    """
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise ModelFileError(f"{source}: no such model file; fix: check the path")
    contents = read_npz(path, MODEL_LIMITS, source=source, error=ModelFileError)
    meta_array = contents.pop("meta", None)
    if meta_array is None or meta_array.shape != () or meta_array.dtype.kind != "U":
        raise ModelFileError(f"{source}: no 'meta' text (a 0-d string array) in the archive; "
                             "fix: pass a model file written by robodyn ('robodyn train')")
    for name, array in contents.items():
        if array.dtype.kind != "f":
            raise ModelFileError(f"{source}: array {name[:40]!r} has dtype {array.dtype}, not float; "
                                 "fix: pass a model file written by robodyn ('robodyn train')")
    meta = parse_json_object(str(meta_array[()]), source=source, where="key 'meta'",
                             error=ModelFileError)
    version = get(meta, "format_version", int, required=True, source=source, error=ModelFileError)
    if version not in READABLE_VERSIONS:
        raise ModelFileError(f"{source}: model format version {version} is not supported (this robodyn reads "
                             f"versions {', '.join(map(str, READABLE_VERSIONS))}); fix: retrain the model "
                             "or use the robodyn version that wrote it")
    if version == 1:
        meta = _upgrade_v1(meta, source)
    kind = get(meta, "kind", str, required=True, source=source, error=ModelFileError)
    n = get(meta, "n", int, required=True, minimum=1, maximum=MAX_JOINTS, source=source, error=ModelFileError)
    Tp = get(meta, "Tp", float, required=True, source=source, error=ModelFileError)
    if not (math.isfinite(Tp) and Tp > 0):
        raise ModelFileError(f"{source}: meta.Tp = {Tp!r} is not a finite sampling time > 0; "
                             "fix: the file is damaged, retrain the model")
    params = get(meta, "params", dict, required=True, source=source, error=ModelFileError)
    state = get(meta, "state", dict, required=True, source=source, error=ModelFileError)
    for name, array in contents.items():
        bad = ~np.isfinite(array)
        if bad.any():
            where = np.argwhere(bad)[0].tolist()
            raise ModelFileError(f"{source}: array {name!r} has a non-finite value at index {where}; "
                                 "fix: the model diverged or the file is damaged, retrain it")
    return ModelFile(kind=kind, n=n, Tp=float(Tp), params=params, state=state,
                     arrays={k: np.asarray(v, dtype=np.float64) for k, v in contents.items()},
                     format_version=version)
