"""Sweep specifications (``SPEC.json``): read as an untrusted file, checked key by key.

A spec is one JSON object::

    {"data": "train.npz", "validation": "test.npz", "models": ["niim", "iim"],
     "seeds": [0, 1, 2], "epochs": 20}

``data`` and ``validation`` are dataset files (``.npz`` or ``.csv``, as ``robodyn
simulate`` writes them), relative to the spec's own folder or absolute; ``models`` the
neural kinds of ``robodyn train --model``; ``seeds`` the seeds of the networks' initial
weights. Optional keys, with the meaning of ``train``'s options: ``epochs`` (default: the
kind's own), ``hidden`` (hidden layer widths), ``discretisation`` (``paper`` or ``zoh``),
``free_run`` (``true``: also score the open-loop free run, which costs more than the fit of
a short sweep; default ``false``: one step, torque and inertia, as ``train`` judges a model).
Any other key is refused, so that a typo never runs a sweep with a default in its place.

The file's size is checked before it is read (at most :data:`MAX_SPEC_BYTES`), it is parsed
with the project's bounded JSON reader (:func:`robodyn.io.meta.parse_json_object`), and
every value's type and range is checked; each refusal is one line
(:class:`~robodyn.errors.SettingsError`) naming the file, the key and the fix. The grid has
at most :data:`MAX_CELLS` cells. Cell names are made by robodyn from the kind and the seed
(``niim-seed0``), never taken from the spec.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .errors import SettingsError
from .io.meta import get, parse_json_object

__all__ = ["MAX_CELLS", "MAX_SPEC_BYTES", "SWEEP_KINDS", "Cell", "SweepSpec", "load_spec"]

#: Largest spec file read, bytes (a spec is a few hundred bytes).
MAX_SPEC_BYTES = 64 * 1024
#: Most cells (kinds × seeds) one sweep runs.
MAX_CELLS = 10_000
#: The kinds a sweep fits: the networks, whose fits take a seed and epochs.
SWEEP_KINDS = ("niim", "iim", "pd-niim", "pd-iim", "lagrangian")
#: The bounds of ``robodyn train --epochs`` and ``--hidden`` (robodyn.cli.commands; not imported
#: from there, which imports this module's verb)
MAX_EPOCHS = 10**7
MAX_HIDDEN = 1000
_KEYS = ("data", "validation", "models", "seeds", "epochs", "hidden", "discretisation", "free_run")
_DATA_SUFFIXES = (".npz", ".csv")


@dataclass(frozen=True)
class Cell:
    """One fit of a sweep: a model kind and a seed, with the sweep's shared options.

    Attributes
    ----------
    kind : str
        The CLI name of the model kind (``"niim"``).
    seed : int
        Seed of the networks' initial weights.
    epochs : int or None
        Levenberg–Marquardt epoch limit; None: the kind's default.
    hidden : tuple of int or None
        Hidden layer widths; None: the kind's default.
    discretisation : str or None
        ``"paper"`` or ``"zoh"``; None: the kind's default.
    free_run : bool
        Also score the open-loop free run.
    """

    kind: str
    seed: int
    epochs: int | None = None
    hidden: tuple[int, ...] | None = None
    discretisation: str | None = None
    free_run: bool = False

    @property
    def name(self) -> str:
        """The cell's file stem, made from the kind and the seed only."""
        return f"{self.kind}-seed{self.seed}"


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep specification: the data files (resolved) and the cells."""

    data: Path
    validation: Path
    cells: tuple[Cell, ...]


def _refuse(source: str, problem: str, fix: str) -> SettingsError:
    return SettingsError(f"{source}: {problem}; fix: {fix}")


def _read(path: Path, source: str) -> dict:
    try:
        info = path.stat()
        regular = path.is_file()
    except OSError as exc:
        raise _refuse(source, f"cannot read the spec ({exc.strerror or type(exc).__name__})",
                      "check the path and its permissions") from None
    if not regular:
        raise _refuse(source, "is not a regular file", "give the path of a sweep spec, .json")
    if info.st_size > MAX_SPEC_BYTES:
        raise _refuse(source, f"the file has {info.st_size} bytes, more than {MAX_SPEC_BYTES}",
                      "give a sweep spec (a few hundred bytes); this is not one")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_SPEC_BYTES + 1)  # the file may have grown since stat()
    except OSError as exc:
        raise _refuse(source, f"cannot read the spec ({exc.strerror or type(exc).__name__})",
                      "check the path and its permissions") from None
    return parse_json_object(raw, source=source, where="the file", max_bytes=MAX_SPEC_BYTES, max_depth=4,
                             error=SettingsError,
                             fix='write one JSON object, e.g. {"data": "train.npz", "validation": "test.npz", '
                                 '"models": ["niim"], "seeds": [0], "epochs": 20}')


def _data_path(doc: dict, key: str, folder: Path, source: str) -> Path:
    text = get(doc, key, str, required=True, source=source, error=SettingsError, root="spec")
    if not text or "\0" in text or len(text) > 4096:
        raise _refuse(source, f"spec.{key} is not a usable path", f"set spec.{key} to a dataset file's path")
    path = Path(text)
    if path.suffix.lower() not in _DATA_SUFFIXES:
        raise _refuse(source, f"spec.{key} ({text[:60]!r}) is not a dataset file (.npz or .csv)",
                      f"set spec.{key} to a file written by 'robodyn simulate'")
    return path if path.is_absolute() else folder / path


def _unique(values: list, key: str, source: str) -> None:
    if not values:
        raise _refuse(source, f"spec.{key} is empty", f"give at least one in spec.{key}")
    if len(set(values)) != len(values):
        raise _refuse(source, f"spec.{key} names one value twice", f"list each once in spec.{key}")


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and check a sweep spec (see the module docstring).

    Parameters
    ----------
    path : str or path-like
        The spec file; relative data paths in it are taken from its folder.

    Returns
    -------
    SweepSpec

    Raises
    ------
    SettingsError
        One line naming the file, the key and the fix.
    """
    source = str(path)[:200]
    p = Path(path)
    doc = _read(p, source)
    unknown = sorted(set(doc) - set(_KEYS))
    if unknown:
        raise _refuse(source, f"unknown key {unknown[0][:40]!r}", f"use only {', '.join(_KEYS)}")
    common = {"source": source, "error": SettingsError, "root": "spec"}
    folder = p.parent
    data = _data_path(doc, "data", folder, source)
    validation = _data_path(doc, "validation", folder, source)
    models = get(doc, "models", list, required=True, **common)
    if not all(isinstance(m, str) and m in SWEEP_KINDS for m in models):
        raise _refuse(source, "spec.models holds something other than a kind a sweep fits",
                      f"list kinds of {', '.join(SWEEP_KINDS)}")
    _unique(models, "models", source)
    seeds = get(doc, "seeds", "int-list", required=True, minimum=0, maximum=2**32 - 1, **common)
    _unique(seeds, "seeds", source)
    if len(models) * len(seeds) > MAX_CELLS:
        raise _refuse(source, f"the grid has {len(models) * len(seeds)} cells, more than {MAX_CELLS}",
                      "split the sweep into smaller specs")
    epochs = get(doc, "epochs", int, minimum=1, maximum=MAX_EPOCHS, **common)
    hidden = get(doc, "hidden", "int-list", minimum=1, maximum=MAX_HIDDEN, **common)
    if hidden is not None and not 1 <= len(hidden) <= 16:
        raise _refuse(source, f"spec.hidden has {len(hidden)} layers", "give 1 to 16 widths")
    discretisation = get(doc, "discretisation", str, choices=("paper", "zoh"), **common)
    free_run = get(doc, "free_run", bool, default=False, **common)
    cells = tuple(Cell(kind=m, seed=s, epochs=epochs, hidden=None if hidden is None else tuple(hidden),
                       discretisation=discretisation, free_run=free_run) for m in models for s in seeds)
    return SweepSpec(data=data, validation=validation, cells=cells)
