"""Trajectory files (``TRAJ.json``): atomic writing, and reading that trusts nothing.

Units: SI and radians, as :class:`~robodyn.identification.fourier.FourierTrajectory`:
``period`` s, ``q0`` rad, ``a`` and ``b`` rad/s.

The file is one JSON object:
``{"kind": "fourier", "period": s, "q0": [n], "a": [[n] × L], "b": [[n] × L],
"condition_number": c or null, ...}``; other keys (``robot``, ``limits``, ``seed``,
``harmonics``, ``robodyn_version``) are written for people and tools and ignored on
reading. Non-finite numbers are written as ``null``; floats as Python's shortest repr, so
a round trip is exact.

A file may come from someone else. Reading checks the file's size before reading it (at
most :data:`MAX_BYTES`), parses it with the project's bounded reader
:func:`robodyn.io.meta.parse_json_object` (nesting at most :data:`MAX_DEPTH`, no
NaN/Infinity literals, no duplicated keys, no absurd numbers), and checks every field's
type, shape (``1 <= n <=`` :data:`MAX_JOINTS`, ``1 <= L <=`` :data:`MAX_HARMONICS`) and
value (finite, ``period > 0``). Each refusal is a one-line
:class:`~robodyn.errors.DataError` naming the file, the key (``trajectory.<key>``) and the
fix.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..checks import is_real
from ..errors import DataError, SettingsError
from ..io.atomic import atomic_write
from ..io.meta import clean_source, dumps_json, get, parse_json_object
from .fourier import FourierTrajectory

__all__ = [
    "MAX_BYTES",
    "MAX_DEPTH",
    "MAX_HARMONICS",
    "MAX_JOINTS",
    "load_trajectories",
    "load_trajectory",
    "save_episodes",
    "save_trajectory",
]

#: Largest trajectory file read, bytes (a 64-joint, 100-harmonic file is about 300 kB).
MAX_BYTES = 1 << 20
#: Deepest nesting of JSON objects and lists accepted (the top-level object is level 1).
MAX_DEPTH = 16
#: Most joints, and most harmonics, accepted.
MAX_JOINTS = 64
MAX_HARMONICS = 100
#: Most episodes in one episode set.
MAX_EPISODES = 10_000

_ROOT = "trajectory"


def save_trajectory(
    trajectory: FourierTrajectory, path: str | os.PathLike[str], **extra: Any
) -> Path:
    """Write `trajectory` to a ``.json`` file atomically.

    Parameters
    ----------
    trajectory : FourierTrajectory
    path : str or path-like
        Must end in ``.json``.
    **extra
        Entries to record beside the coefficients, e.g. ``condition_number=…``,
        ``robot=robot.describe()``, ``limits=limits.describe()``, ``seed=…``; values must be
        JSON-representable (numbers, strings, lists, dicts, NumPy arrays).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    SettingsError
        Not a FourierTrajectory, a name not ending in ``.json``, or an `extra` key that
        would overwrite the trajectory's own.
    OutputError
        The file cannot be written (the old one, if any, is untouched).
    """
    if not isinstance(trajectory, FourierTrajectory):
        raise SettingsError(
            f"{path}: can only save a FourierTrajectory, not {type(trajectory).__name__}; "
            "fix: pass the trajectory optimise_excitation returned"
        )
    if Path(path).suffix.lower() != ".json":
        raise SettingsError(f"{path}: a trajectory file is JSON; fix: give a name ending in .json")
    document = trajectory.to_json_dict(**extra)
    # One key per line, each value compact: readable, and diffs stay small.
    lines = [f" {dumps_json(k)}: {dumps_json(v)}" for k, v in document.items()]
    text = "{\n" + ",\n".join(lines) + "\n}\n"
    return atomic_write(path, lambda f: f.write(text), text=True)


def _refuse(path: str | os.PathLike[str], problem: str, fix: str) -> DataError:
    return DataError(f"{clean_source(path)}: {problem}; fix: {fix}")


def _rows(path: Any, doc: dict, key: str, n: int, root: str = _ROOT) -> list[list[float]]:
    """``doc[key]``: 1 … MAX_HARMONICS rows of n finite numbers."""
    where = f"{root}.{key}"
    rows = get(doc, key, list, source=str(path), root=root, required=True,
               fix=f"set {where} to a list of L rows (one per harmonic) of {n} numbers")
    if not 1 <= len(rows) <= MAX_HARMONICS:
        raise _refuse(path, f"{where} has {len(rows)} rows (harmonics)",
                      f"give 1 … {MAX_HARMONICS} rows")
    fix = f"give every row of {root}.a and {root}.b {n} numbers, one per joint (as q0)"
    out = []
    for l, row in enumerate(rows):
        if not isinstance(row, list):
            raise _refuse(path, f"{where}[{l}] must be a list of numbers, got {_kind(row)}", fix)
        for j, v in enumerate(row):
            # Parsed JSON holds no NaN or inf (parse_json_object refuses them): types only.
            if not is_real(v):
                raise _refuse(path, f"{where}[{l}][{j}] must be a number, got {_kind(v)}", fix)
        if len(row) != n:
            raise _refuse(path, f"{where}[{l}] has {len(row)} numbers but q0 has {n}", fix)
        out.append([float(v) for v in row])
    return out


def _kind(value: object) -> str:
    if value is None or isinstance(value, bool):
        return "null" if value is None else "a boolean"
    names = {str: "a string", int: "a number", float: "a number", list: "a list", dict: "an object"}
    return names.get(type(value), type(value).__name__)


def _document(path: str | os.PathLike[str]) -> dict:
    """The file's JSON object, read within the bounds (see the module docstring)."""
    p = Path(path)
    source = str(path)
    try:
        size = p.stat().st_size
        regular = p.is_file()
    except OSError as exc:
        raise _refuse(path, f"cannot read the file ({exc.strerror or type(exc).__name__})",
                      "check the path and its permissions") from None
    if not regular:
        raise _refuse(path, "is not a regular file", "give the path of a .json trajectory file")
    if size > MAX_BYTES:
        raise _refuse(path, f"the file has {size} bytes, more than {MAX_BYTES}",
                      "give a trajectory file (a few kB); this is not one")
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_BYTES + 1)  # the file may have grown since stat()
    except OSError as exc:
        raise _refuse(path, f"cannot read the file ({exc.strerror or type(exc).__name__})",
                      "check the path and its permissions") from None
    doc = parse_json_object(raw, source=source, where="the file", max_bytes=MAX_BYTES,
                            max_depth=MAX_DEPTH,
                            fix="give a file written by 'robodyn excite' or save_trajectory")
    return doc


def _trajectory(path: Any, doc: dict, root: str) -> FourierTrajectory:
    """One Fourier trajectory from the object ``doc`` found at ``root`` of the file."""
    common: dict[str, Any] = {"source": str(path), "root": root}
    period = get(doc, "period", float, required=True, positive=True, **common)
    q0 = get(doc, "q0", "number-list", required=True, **common)
    if not 1 <= len(q0) <= MAX_JOINTS:
        raise _refuse(path, f"{root}.q0 has {len(q0)} joints",
                      f"give 1 … {MAX_JOINTS} numbers, one per joint")
    a = _rows(path, doc, "a", len(q0), root)
    b = _rows(path, doc, "b", len(q0), root)
    if len(a) != len(b):
        raise _refuse(path, f"{root}.b has {len(b)} rows but {root}.a has {len(a)}",
                      "give a and b one row per harmonic each")
    return FourierTrajectory(period=period, q0=tuple(q0), a=a, b=b)  # type: ignore[arg-type]


def load_trajectory(path: str | os.PathLike[str]) -> FourierTrajectory:
    """Read a trajectory file written by :func:`save_trajectory` (or by hand), untrusted.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    FourierTrajectory

    Raises
    ------
    DataError
        One line naming the file, the key and the fix: a missing or unreadable file, one
        larger than :data:`MAX_BYTES`, not UTF-8, not JSON, nested deeper than
        :data:`MAX_DEPTH`, holding NaN/Infinity or duplicated keys, not an object;
        ``kind`` not ``"fourier"`` (an episode set: use :func:`load_trajectories`); a
        missing key; wrong types or shapes; non-finite values; ``period <= 0``.
    """
    doc = _document(path)
    get(doc, "kind", str, required=True, choices=("fourier",), source=str(path), root=_ROOT,
        fix=f'set {_ROOT}.kind to "fourier" (one trajectory; an episode set is read by '
            "load_trajectories)")
    get(doc, "condition_number", float, minimum=1.0, source=str(path), root=_ROOT)  # null: unknown
    return _trajectory(path, doc, _ROOT)


def load_trajectories(path: str | os.PathLike[str]) -> list[FourierTrajectory]:
    """Read a trajectory file of either kind: one trajectory, or an episode set.

    An episode set (:func:`save_episodes`) is ``{"kind": "fourier-episodes", "episodes":
    [{"period", "q0", "a", "b"}, …], …}``; each episode is checked as a trajectory file is
    (see :func:`load_trajectory`), at most :data:`MAX_EPISODES` of them, all with one n.

    Returns
    -------
    list of FourierTrajectory
        One entry for a ``"fourier"`` file.
    """
    doc = _document(path)
    kind = get(doc, "kind", str, required=True, choices=("fourier", "fourier-episodes"), source=str(path),
               root=_ROOT, fix=f'set {_ROOT}.kind to "fourier" or "fourier-episodes"')
    if kind == "fourier":
        return [_trajectory(path, doc, _ROOT)]
    items = get(doc, "episodes", list, source=str(path), root=_ROOT, required=True,
                fix=f"set {_ROOT}.episodes to a list of trajectory objects")
    if not 1 <= len(items) <= MAX_EPISODES:
        raise _refuse(path, f"{_ROOT}.episodes has {len(items)} entries", f"give 1 … {MAX_EPISODES} episodes")
    out = []
    for i, item in enumerate(items):
        where = f"{_ROOT}.episodes[{i}]"
        if not isinstance(item, dict):
            raise _refuse(path, f"{where} must be an object, got {_kind(item)}",
                          "give each episode as {\"period\": …, \"q0\": […], \"a\": [[…]], \"b\": [[…]]}")
        out.append(_trajectory(path, item, where))
        if out[-1].n != out[0].n:
            raise _refuse(path, f"{where} has {out[-1].n} joints but episode 0 has {out[0].n}",
                          "give every episode of a set the same joints")
    return out


def save_episodes(trajectories: list[FourierTrajectory], path: str | os.PathLike[str], **extra: Any) -> Path:
    """Write several trajectories (one per episode) to one ``.json`` file atomically.

    The file is read back by :func:`load_trajectories`; `extra` as in :func:`save_trajectory`.
    """
    if not trajectories or not all(isinstance(t, FourierTrajectory) for t in trajectories):
        raise SettingsError(f"{path}: an episode set is a non-empty list of FourierTrajectory; fix: pass "
                            "the trajectories of episode_excitations")
    if Path(path).suffix.lower() != ".json":
        raise SettingsError(f"{path}: a trajectory file is JSON; fix: give a name ending in .json")
    head = {"kind": "fourier-episodes", "count": len(trajectories), **extra}
    episodes = [{k: v for k, v in t.to_json_dict().items() if k in ("period", "q0", "a", "b")}
                for t in trajectories]
    lines = [f" {dumps_json(k)}: {dumps_json(v)}" for k, v in head.items()]
    lines.append(' "episodes": [\n' + ",\n".join(f"  {dumps_json(e)}" for e in episodes) + "\n ]")
    text = "{\n" + ",\n".join(lines) + "\n}\n"
    return atomic_write(path, lambda f: f.write(text), text=True)
