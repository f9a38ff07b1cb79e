"""The model kinds robodyn knows, by name, and loading a model file into the right one.

A new model kind is one module with an :class:`~.base.IdentifiedModel` subclass and one
line in :data:`MODEL_KINDS` (its file name in the CLI is the lower-case key).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ModelFileError
from ..io.model_files import read_model_file
from .base import IdentifiedModel
from .cholesky import PDIIM, PDNIIM
from .hybrid import Hybrid
from .lagrangian import Lagrangian
from .paper_networks import IIM, NIIM
from .rigid_body import RigidBody

__all__ = ["CLI_NAMES", "MODEL_KINDS", "load_model", "model_class"]

#: kind (as in model files) -> estimator class
MODEL_KINDS: dict[str, type[IdentifiedModel]] = {
    "NIIM": NIIM,
    "IIM": IIM,
    "RigidBody": RigidBody,
    "PDNIIM": PDNIIM, "PDIIM": PDIIM, "Lagrangian": Lagrangian,
    "Hybrid": Hybrid,
}


#: the command line's name of each kind (``robodyn train --model NAME``)
CLI_NAMES: dict[str, str] = {
    "niim": "NIIM",
    "iim": "IIM",
    "rigid-body": "RigidBody",
    "pd-niim": "PDNIIM",
    "pd-iim": "PDIIM",
    "lagrangian": "Lagrangian",
    "hybrid": "Hybrid",
}


def model_class(name: str) -> type[IdentifiedModel]:
    """The estimator class of a kind, by its name in files (``"NIIM"``) or the CLI (``"niim"``)."""
    kind = CLI_NAMES.get(name, name)
    for known, cls in MODEL_KINDS.items():
        if kind in (known, known.lower()):
            return cls
    raise KeyError(name)


#: Suffixes of the logs robodyn reads (:mod:`robodyn.logs`): data to train on, never a model.
_LOG_SUFFIXES = (".csv", ".parquet", ".pq", ".db3", ".mcap", ".bag")


def _refuse_a_log(path) -> None:
    """A log given where a model is expected: say what it is and what to do with it."""
    suffix = Path(str(path)).suffix.lower()
    if suffix in _LOG_SUFFIXES:
        raise ModelFileError(f"{path}: is a log ({suffix[1:]}), data to train on, not a model file; fix: train a model "
                             f"on it first (robodyn train --model KIND --data {Path(str(path)).name} --out model.npz) "
                             "and pass that model's .npz")


def load_model(path) -> IdentifiedModel:
    """Read a model written by ``model.save(path)``: any kind, the same settings, fitted.

    Raises
    ------
    ModelFileError
        If the file is missing, damaged, of an unknown format version or kind, or its arrays
        do not fit its metadata (one line naming the file and the fix).
    """
    _refuse_a_log(path)
    contents = read_model_file(path)
    source = str(path)
    cls = MODEL_KINDS.get(contents.kind)
    if cls is None:
        known = ", ".join(MODEL_KINDS)
        raise ModelFileError(f"{source}: unknown model kind {contents.kind[:40]!r}; fix: pass a model "
                             f"file of one of the kinds {known}, written by robodyn")
    params = cls.params_from_json(contents.params, source)
    return cls.from_state(params, contents.arrays, contents.state, n=contents.n, Tp=contents.Tp,
                          source=source)
