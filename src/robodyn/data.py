"""Datasets of joint positions and torques: the :class:`Dataset` type, its files, validation, γ.

Units: SI and radians. ``t`` in s, ``q`` in rad, ``tau`` in N·m, ``Tp`` in s, γ in rad/s².
Arrays are time-major: ``q[k, j]`` is joint ``j`` at sample ``k``.

Files
-----
``.npz``
    Keys ``t`` (N,), ``q`` (N, n), ``tau`` (N, n), all float64, and ``meta``, a JSON object
    stored as a 0-d unicode array (optional on reading). Read with ``allow_pickle=False``:
    object arrays are refused. Other keys are ignored.
``.csv``
    UTF-8, comma separated, one row per sample, header exactly ``t,q1,…,qn,tau1,…,taun``,
    SI units, values written with ``%.17g`` so that a round trip is exact. Lines starting
    with ``#`` are comments and blank lines are skipped. A comment line ``# meta: {json}``
    before the header holds ``meta`` (robodyn writes it as the first line). The loader
    option ``degrees=True`` reads the ``q`` columns in degrees.

Validation
----------
One helper, :func:`validate_arrays`, is used by :class:`Dataset` and by the loaders. It
refuses, with a one-line :class:`~robodyn.errors.DataError` naming the source, the key or
column, the first bad sample and the fix: non-numeric arrays; ``t`` not 1-D; ``q`` or ``tau``
not 2-D; n = 0; n differing between ``q`` and ``tau``; lengths differing; fewer than 3
samples; NaN or Inf; ``t`` not strictly increasing; ``t`` not uniform. Uniform means every
step ``t[k] - t[k-1]`` is within ``1e-6 * Tp + 1e-9 s`` of the median step ``Tp``.
"""

from __future__ import annotations

import json
import os
import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robodyn.errors import DataError, UsageError
from robodyn.io.atomic import atomic_write, check_writable

__all__ = [
    "Dataset",
    "load_dataset",
    "validate_arrays",
    "check_output_path",
    "UNIFORM_RTOL",
    "UNIFORM_ATOL",
]

#: Relative tolerance on each time step against the median step (uniform-time check).
UNIFORM_RTOL: float = 1e-6
#: Absolute tolerance on each time step, s (uniform-time check).
UNIFORM_ATOL: float = 1e-9

_EXTENSIONS = (".npz", ".csv")
_ARRAY_SOURCE = "<array>"
_DESCRIPTION = {
    "t": "the time stamps, shape (N,) in s",
    "q": "the joint positions, shape (N, n) in rad",
    "tau": "the joint torques, shape (N, n) in N·m",
}


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


# --------------------------------------------------------------------------- validation


def _numeric(x: ArrayLike, name: str, source: str) -> np.ndarray:
    try:
        a = np.asarray(x)
    except (ValueError, TypeError) as exc:
        raise DataError(
            f"{source}: '{name}' is not an array ({_one_line(exc)}); "
            f"fix: give {_DESCRIPTION[name]} as a rectangular array of numbers"
        ) from None
    if a.dtype.kind not in "iuf":
        raise DataError(
            f"{source}: '{name}' has dtype {a.dtype}, not a real number type; "
            f"fix: give {_DESCRIPTION[name]} as float values"
        )
    return a


def _column(name: str, j: int) -> str:
    return f"{name}{j + 1}"


def validate_arrays(t: ArrayLike, q: ArrayLike, tau: ArrayLike, *, source: str) -> None:
    """Check that ``t, q, tau`` form a valid dataset; raise :class:`DataError` if not.

    The one validation helper: :class:`Dataset` and the loaders call it.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time stamps, s: finite, strictly increasing and uniform, i.e. every step
        ``t[k] - t[k-1]`` within ``UNIFORM_RTOL * Tp + UNIFORM_ATOL`` (1e-6 · Tp + 1e-9 s)
        of the median step ``Tp``.
    q : array_like, shape (N, n)
        Joint positions, rad; finite, n ≥ 1.
    tau : array_like, shape (N, n)
        Joint torques, N·m; finite, same n as `q`.
    source : str
        What the arrays came from, for messages: a file name, or ``"<array>"``.

    Raises
    ------
    DataError
        One line ``"<source>: <problem>; fix: <fix>"`` naming the key (``t``, ``q``, ``tau``)
        or column (``q2``, ``tau1``) and, for bad values, the first bad 0-based sample index.
        N ≥ 3 is required because γ needs q(k−1), q(k), q(k+1).
    """
    t_a = _numeric(t, "t", source)
    q_a = _numeric(q, "q", source)
    tau_a = _numeric(tau, "tau", source)

    if t_a.ndim != 1:
        raise DataError(
            f"{source}: 't' must be 1-D with shape (N,) in s, got shape {t_a.shape}; "
            "fix: store the time stamps as a flat vector"
        )
    for name, a in (("q", q_a), ("tau", tau_a)):
        if a.ndim != 2:
            raise DataError(
                f"{source}: '{name}' must be 2-D with shape (N, n), got shape {a.shape}; "
                f"fix: stack the joints as columns (for one joint use {name}.reshape(-1, 1))"
            )
    for name, a in (("q", q_a), ("tau", tau_a)):
        if a.shape[1] == 0:
            raise DataError(
                f"{source}: '{name}' has n = 0 joint columns (shape {a.shape}); "
                "fix: give at least one joint"
            )
    if q_a.shape[1] != tau_a.shape[1]:
        raise DataError(
            f"{source}: n mismatch: 'q' has {q_a.shape[1]} joint columns but 'tau' has "
            f"{tau_a.shape[1]}; fix: give one torque column per joint position column"
        )
    lengths = (t_a.shape[0], q_a.shape[0], tau_a.shape[0])
    if len(set(lengths)) != 1:
        raise DataError(
            f"{source}: length mismatch: 't' has {lengths[0]} samples, 'q' has {lengths[1]}, "
            f"'tau' has {lengths[2]}; fix: give every array one row per sample"
        )
    n_samples = lengths[0]
    if n_samples < 3:
        raise DataError(
            f"{source}: only {n_samples} samples; at least 3 are needed (γ uses q(k-1), q(k), "
            "q(k+1)); fix: record a longer log"
        )

    for name, a in (("t", t_a), ("q", q_a), ("tau", tau_a)):
        finite = np.isfinite(a)
        if not finite.all():
            bad = np.argwhere(~finite)[0]
            k = int(bad[0])
            where = f"sample {k}"
            if a.ndim == 2:
                where += f", column '{_column(name, int(bad[1]))}'"
            raise DataError(
                f"{source}: '{name}' has a non-finite value ({float(a[tuple(bad)])}) at {where}; "
                "fix: remove or interpolate the bad samples so that every value is finite"
            )

    t_f = t_a.astype(np.float64, copy=False)
    dt = np.diff(t_f)
    not_increasing = np.flatnonzero(dt <= 0.0)
    if not_increasing.size:
        k = int(not_increasing[0]) + 1
        raise DataError(
            f"{source}: 't' is not strictly increasing at sample {k} "
            f"(t[{k - 1}] = {float(t_f[k - 1])!r} s, t[{k}] = {float(t_f[k])!r} s); "
            "fix: sort the samples by time and drop repeated time stamps"
        )
    tp = float(np.median(dt))
    tol = UNIFORM_RTOL * tp + UNIFORM_ATOL
    uneven = np.flatnonzero(np.abs(dt - tp) > tol)
    if uneven.size:
        k = int(uneven[0]) + 1
        raise DataError(
            f"{source}: 't' is not uniform at sample {k}: t[{k}] - t[{k - 1}] = "
            f"{float(dt[k - 1])!r} s differs from the median step Tp = {tp!r} s by more than "
            f"the tolerance {UNIFORM_RTOL:g}*Tp + {UNIFORM_ATOL:g} s; "
            "fix: resample the log onto a uniform time grid (e.g. numpy.interp) "
            "or split it at the gap"
        )


def _frozen(a: ArrayLike) -> NDArray[np.float64]:
    out = np.array(a, dtype=np.float64, copy=True)
    out.setflags(write=False)
    return out


def _check_meta_keys(obj: object, where: str, source: str) -> None:
    # json.dumps would silently turn int keys into strings: the round trip would not be exact.
    if isinstance(obj, Mapping):
        for key, value in obj.items():
            if not isinstance(key, str):
                raise DataError(
                    f"{source}: meta key {key!r} at {where} is not a string; "
                    "fix: use str keys in meta (JSON objects only have string keys)"
                )
            _check_meta_keys(value, f"{where}[{key!r}]", source)
    elif isinstance(obj, (list, tuple)):
        for i, value in enumerate(obj):
            _check_meta_keys(value, f"{where}[{i}]", source)


def _meta_json(meta: Mapping[str, Any], source: str) -> str:
    """`meta` as one line of standard JSON, or a DataError naming `source`."""
    _check_meta_keys(meta, "meta", source)
    try:
        return json.dumps(meta, allow_nan=False, ensure_ascii=True)
    except (TypeError, ValueError, RecursionError) as exc:
        raise DataError(
            f"{source}: meta is not JSON-serialisable ({_one_line(exc)}); fix: keep meta to str, "
            "int, finite float, bool, None, lists and dicts with str keys (convert NumPy values "
            "with .item() or .tolist())"
        ) from None


def _meta_from_json(text: str, where: str, source: str) -> dict[str, Any]:
    try:
        meta = json.loads(text)
    except ValueError as exc:
        raise DataError(
            f"{source}: {where} is not valid JSON ({_one_line(exc)}); "
            "fix: store meta as a JSON object, e.g. {\"robot\": \"puma560\"}, or remove it"
        ) from None
    if not isinstance(meta, dict):
        raise DataError(
            f"{source}: {where} is JSON {type(meta).__name__}, not an object; "
            "fix: store meta as a JSON object, e.g. {\"robot\": \"puma560\"}, or remove it"
        )
    return meta


# ------------------------------------------------------------------------------ Dataset


@dataclass(frozen=True, eq=False, repr=False)
class Dataset:
    """Uniformly sampled joint positions and torques of an n-joint manipulator.

    Construction validates the arrays with :func:`validate_arrays` and stores float64,
    read-only copies, so a Dataset cannot be changed after it is made.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time stamps, s; strictly increasing and uniform (each step within
        1e-6 · Tp + 1e-9 s of the median step Tp).
    q : array_like, shape (N, n)
        Joint positions, rad.
    tau : array_like, shape (N, n)
        Joint torques, N·m.
    meta : dict, optional
        Provenance, JSON-serialisable (robot, controller, trajectory, Tp, seed, robodyn
        version, ...). Stored as a shallow copy; checked for JSON on saving.

    Raises
    ------
    DataError
        If the arrays are not a valid dataset (source ``<array>``) or `meta` is not a dict.

    Notes
    -----
    Equality is identity (``eq=False``): compare the arrays with ``numpy.array_equal``.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    tau: NDArray[np.float64]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        validate_arrays(self.t, self.q, self.tau, source=_ARRAY_SOURCE)
        if not isinstance(self.meta, Mapping):
            raise DataError(
                f"{_ARRAY_SOURCE}: meta must be a dict, got {type(self.meta).__name__}; "
                "fix: pass meta as a dict of JSON values"
            )
        object.__setattr__(self, "t", _frozen(self.t))
        object.__setattr__(self, "q", _frozen(self.q))
        object.__setattr__(self, "tau", _frozen(self.tau))
        object.__setattr__(self, "meta", dict(self.meta))

    def __repr__(self) -> str:
        return (
            f"Dataset(N={self.N}, n={self.n}, Tp={self.Tp!r} s, "
            f"t=[{float(self.t[0])!r} .. {float(self.t[-1])!r}] s, meta keys={sorted(self.meta)})"
        )

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def N(self) -> int:  # noqa: N802 - the paper's name for the number of samples
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of samples (same as :attr:`N`)."""
        return self.N

    @property
    def Tp(self) -> float:  # noqa: N802 - the paper's name for the sampling period
        """Sampling period, s: the median of ``diff(t)``."""
        return float(np.median(np.diff(self.t)))

    def gamma(self) -> NDArray[np.float64]:
        """Second difference of the joint positions (paper eq. 4).

        ``γ(k) = (q(k+1) − 2 q(k) + q(k−1)) / Tp²`` for k = 1 … N−2, a discrete estimate of
        q̈ at sample k with error ``Tp² q⁗ / 12 + O(Tp⁴)``.

        Returns
        -------
        ndarray, shape (N-2, n)
            γ in rad/s²; row ``i`` belongs to sample ``k = i + 1``.
        """
        q = self.q
        return (q[2:] - 2.0 * q[1:-1] + q[:-2]) / self.Tp**2

    def slice(self, start: int | None, stop: int | None) -> Dataset:
        """The samples ``start:stop`` (Python slice semantics) as a new Dataset, meta kept.

        Parameters
        ----------
        start, stop : int or None
            Sample range; ``t`` keeps its values (it is not shifted to 0).

        Raises
        ------
        DataError
            If the range holds fewer than 3 samples.
        """
        sel = slice(start, stop)
        t, q, tau = self.t[sel], self.q[sel], self.tau[sel]
        validate_arrays(t, q, tau, source=f"Dataset.slice({start}, {stop})")
        return Dataset(t, q, tau, dict(self.meta))

    # ---------------------------------------------------------------------- saving

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the dataset to `path`, format by extension (``.npz`` or ``.csv``), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            Output file; see the module docstring for the formats.

        Raises
        ------
        DataError
            If the extension is not ``.npz``/``.csv`` or `meta` is not JSON-serialisable;
            nothing is written.
        OutputError
            If the file cannot be written; an existing file is left as it was.
        """
        suffix = _suffix(path, action="save")
        if suffix == ".npz":
            self.to_npz(path)
        else:
            self.to_csv(path)

    def to_npz(self, path: str | os.PathLike[str]) -> None:
        """Write an ``.npz`` file (keys ``t``, ``q``, ``tau``, ``meta``) atomically.

        The extension is not checked here: use :meth:`save` for that. Raises as :meth:`save`.
        """
        meta_json = _meta_json(self.meta, str(path))

        def write(f: IO[bytes]) -> None:
            np.savez(f, t=self.t, q=self.q, tau=self.tau, meta=np.array(meta_json))

        atomic_write(path, write)

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write a ``.csv`` file (``# meta:`` line, header, ``%.17g`` rows) atomically.

        The extension is not checked here: use :meth:`save` for that. Raises as :meth:`save`.
        """
        meta_json = _meta_json(self.meta, str(path))
        header = ",".join(_csv_header(self.n))
        table = np.column_stack([self.t, self.q, self.tau])

        def write(f: IO[str]) -> None:
            f.write(f"# meta: {meta_json}\n")
            f.write(header + "\n")
            np.savetxt(f, table, fmt="%.17g", delimiter=",")

        atomic_write(path, write, text=True)


# ------------------------------------------------------------------------- file I/O


def _suffix(path: str | os.PathLike[str], *, action: str) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in _EXTENSIONS:
        shown = f"'{Path(path).suffix}'" if Path(path).suffix else "none"
        raise DataError(
            f"{path}: cannot {action} a dataset with extension {shown}; "
            "fix: use a file name ending in .npz or .csv"
        )
    return suffix


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """Check before long work that a dataset can be saved to `path`.

    Checks the extension (``.npz``/``.csv``) and that the directory is writable, without
    writing anything.

    Returns
    -------
    pathlib.Path
        `path` as a :class:`~pathlib.Path`.

    Raises
    ------
    DataError
        If the extension is not ``.npz`` or ``.csv``.
    OutputError
        If the file could not be written (see :func:`robodyn.io.atomic.check_writable`).
    """
    _suffix(path, action="save")
    return check_writable(path)


def _csv_header(n: int) -> list[str]:
    return ["t"] + [f"q{j}" for j in range(1, n + 1)] + [f"tau{j}" for j in range(1, n + 1)]


_CSV_NAME = re.compile(r"t|q[1-9][0-9]*|tau[1-9][0-9]*")


def _check_csv_header(names: list[str], source: str, lineno: int) -> int:
    """Check the header is exactly ``t,q1..qn,tau1..taun``; return n."""
    fix = "fix: the header must be exactly t,q1,...,qn,tau1,...,taun (SI units)"
    where = f"header (line {lineno})"
    for j, name in enumerate(names):
        if not name:
            raise DataError(f"{source}: {where}: column {j + 1} has an empty name; {fix}")
        if not _CSV_NAME.fullmatch(name):
            raise DataError(f"{source}: {where}: unknown column '{name}' (column {j + 1}); {fix}")
    first: dict[str, int] = {}
    for j, name in enumerate(names):
        if name in first:
            raise DataError(
                f"{source}: {where}: duplicated column '{name}' (columns {first[name] + 1} "
                f"and {j + 1}); {fix}"
            )
        first[name] = j
    if "t" not in first:
        raise DataError(f"{source}: {where}: missing column 't'; {fix}")
    counts = {}
    for prefix in ("q", "tau"):
        idx = [int(name[len(prefix):]) for name in names if re.fullmatch(prefix + r"[0-9]+", name)]
        top = max(idx, default=0)
        for j in range(1, max(top, 1) + 1):
            if f"{prefix}{j}" not in first:
                raise DataError(f"{source}: {where}: missing column '{prefix}{j}'; {fix}")
        counts[prefix] = top
    n_q, n_tau = counts["q"], counts["tau"]
    if n_q != n_tau:
        short = "tau" if n_tau < n_q else "q"
        raise DataError(
            f"{source}: {where}: n mismatch: columns q1..q{n_q} but tau1..tau{n_tau} "
            f"(missing column '{short}{min(n_q, n_tau) + 1}'); fix: give one torque column "
            "per joint, header t,q1,...,qn,tau1,...,taun"
        )
    for j, (got, want) in enumerate(zip(names, _csv_header(n_q))):
        if got != want:
            raise DataError(
                f"{source}: {where}: column {j + 1} is '{got}' but must be '{want}'; {fix}"
            )
    return n_q


def _diagnose_csv_rows(
    rows: list[str], linenos: list[int], names: list[str], source: str
) -> None:
    """Find the first bad cell of the data rows and raise a DataError naming it."""
    for k, (line, lineno) in enumerate(zip(rows, linenos)):
        cells = line.split(",")
        if len(cells) != len(names):
            raise DataError(
                f"{source}: line {lineno} (sample {k}) has {len(cells)} cells but the header has "
                f"{len(names)} columns; fix: give every row one value per header column"
            )
        for cell, name in zip(cells, names):
            text = cell.strip()
            try:
                if "_" in text:  # float() accepts '1_0'; numpy does not
                    raise ValueError
                float(text)
            except ValueError:
                shown = "an empty cell" if not text else f"{text!r}"
                raise DataError(
                    f"{source}: line {lineno} (sample {k}), column '{name}': cannot read "
                    f"{shown} as a number; fix: write plain decimal numbers (SI units, '.' as "
                    "the decimal point)"
                ) from None


def _load_csv(path: Path, source: str, degrees: bool) -> Dataset:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(
            f"{source}: not UTF-8 text ({exc.reason} at byte {exc.start}); "
            "fix: save the CSV as UTF-8"
        ) from None
    except OSError as exc:
        raise DataError(
            f"{source}: cannot read the file ({_one_line(exc.strerror or exc)}); "
            "fix: check the path and its permissions"
        ) from None

    meta: dict[str, Any] = {}
    meta_line = 0
    header: tuple[int, str] | None = None
    rows: list[str] = []
    linenos: list[int] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line[1:].lstrip()
            if header is None and body.startswith("meta:"):
                if meta_line:
                    raise DataError(
                        f"{source}: second '# meta:' line (lines {meta_line} and {lineno}); "
                        "fix: keep one meta line before the header"
                    )
                meta_line = lineno
                meta = _meta_from_json(
                    body[len("meta:"):].strip(), f"meta (line {lineno})", source
                )
            continue
        if header is None:
            header = (lineno, line)
        else:
            rows.append(line)
            linenos.append(lineno)

    if header is None:
        raise DataError(
            f"{source}: no header line; fix: start the file with the header "
            "t,q1,...,qn,tau1,...,taun followed by one row per sample"
        )
    names = [name.strip() for name in header[1].split(",")]
    n = _check_csv_header(names, source, header[0])

    if rows:
        try:
            table = np.loadtxt(rows, delimiter=",", dtype=np.float64, ndmin=2, comments=None)
        except ValueError as exc:
            _diagnose_csv_rows(rows, linenos, names, source)
            raise DataError(
                f"{source}: cannot read the data rows ({_one_line(exc)}); "
                "fix: write plain decimal numbers, one value per header column"
            ) from None
        if table.shape[1] != len(names):
            _diagnose_csv_rows(rows, linenos, names, source)
    else:
        table = np.empty((0, len(names)))

    t = table[:, 0]
    q = table[:, 1 : 1 + n]
    tau = table[:, 1 + n :]
    if degrees:
        q = np.deg2rad(q)
    validate_arrays(t, q, tau, source=source)
    return Dataset(t, q, tau, meta)


def _load_npz(path: Path, source: str) -> Dataset:
    fix_file = "fix: give an .npz written by numpy.savez with keys t, q, tau (and optional meta)"
    try:
        archive = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise DataError(
            f"{source}: not a readable .npz archive ({_one_line(exc)}); {fix_file}"
        ) from None
    if not hasattr(archive, "files"):
        raise DataError(f"{source}: holds a single array (.npy), not an .npz archive; {fix_file}")
    with archive:
        arrays: dict[str, np.ndarray] = {}
        for key in ("t", "q", "tau"):
            if key not in archive.files:
                found = ", ".join(repr(k) for k in archive.files) or "none"
                raise DataError(
                    f"{source}: key '{key}' is missing (found: {found}); "
                    f"fix: save {_DESCRIPTION[key]} under the key '{key}'"
                )
            arrays[key] = _npz_member(archive, key, source)
        meta: dict[str, Any] = {}
        if "meta" in archive.files:
            raw = _npz_member(archive, "meta", source)
            if raw.ndim != 0 or raw.dtype.kind not in "US":
                raise DataError(
                    f"{source}: key 'meta' must be a JSON string (0-d text array), got dtype "
                    f"{raw.dtype} and shape {raw.shape}; "
                    "fix: save meta=numpy.array(json.dumps(meta))"
                )
            value = raw[()]
            text = value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)
            meta = _meta_from_json(text, "key 'meta'", source)
    validate_arrays(arrays["t"], arrays["q"], arrays["tau"], source=source)
    return Dataset(arrays["t"], arrays["q"], arrays["tau"], meta)


def _npz_member(archive: Any, key: str, source: str) -> np.ndarray:
    try:
        return np.asarray(archive[key])
    except ValueError as exc:
        if "pickle" not in str(exc).lower():
            raise DataError(
                f"{source}: key '{key}' cannot be read ({_one_line(exc)}); fix: rewrite the file"
            ) from None
        what = "meta=numpy.array(json.dumps(meta))" if key == "meta" else (
            f"{_DESCRIPTION.get(key, 'it')} as a numeric array"
        )
        raise DataError(
            f"{source}: key '{key}' holds an object array (pickled data), refused for safety; "
            f"fix: save {what}"
        ) from None
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise DataError(
            f"{source}: key '{key}' cannot be read ({_one_line(exc)}); fix: rewrite the file"
        ) from None


def load_dataset(path: str | os.PathLike[str], *, degrees: bool = False) -> Dataset:
    """Read and validate a dataset file, format by extension (``.npz`` or ``.csv``).

    Parameters
    ----------
    path : str or os.PathLike
        The file; see the module docstring for the formats.
    degrees : bool, default False
        The CSV ``q`` columns are in degrees: convert them with ``numpy.deg2rad``
        (``t`` and ``tau`` are unchanged). CSV only: ``.npz`` files are always in radians,
        and ``degrees=True`` with one raises :class:`UsageError` rather than being ignored.

    Returns
    -------
    Dataset
        With ``meta`` from the file (``{}`` if absent).

    Raises
    ------
    DataError
        If the file is missing or unreadable, has an unknown extension, or fails validation
        (see :func:`validate_arrays`; the message names the file and the key or column).
    UsageError
        If `degrees` is given for an ``.npz`` file.
    """
    p = Path(path)
    source = str(path)
    suffix = _suffix(path, action="load")
    if not p.exists():
        raise DataError(f"{source}: no such file; fix: check the path")
    if not p.is_file():
        raise DataError(f"{source}: not a regular file; fix: give the path of a .npz or .csv file")
    if suffix == ".csv":
        return _load_csv(p, source, degrees)
    if degrees:
        raise UsageError(
            f"{source}: degrees=True applies to CSV files only, and .npz datasets are always in "
            "radians; fix: drop the degrees option (or convert q with numpy.deg2rad and re-save)"
        )
    return _load_npz(p, source)

