"""Dataset file formats: ``.npz`` and ``.csv``, read as untrusted input and written atomically.

Units: SI and radians: ``t`` in s, ``q`` in rad, ``tau`` in N·m.

``.npz``
    Keys ``t`` (N,), ``q`` (N, n), ``tau`` (N, n), real numbers, and ``meta``, a JSON object
    stored as a 0-d text array (optional on reading); optional ``qd`` (N, n), the measured
    velocity in rad/s. The archive is read by
    :func:`robodyn.io.npz.read_npz`: shapes, dtypes and sizes are checked from the ``.npy``
    headers before any array is inflated, object (pickled) arrays are refused, other keys
    are never read.
``.csv``
    UTF-8, comma separated, one row per sample, header exactly ``t,q1,…,qn,tau1,…,taun``,
    or ``t,q1,…,qn,tau1,…,taun,qd1,…,qdn`` with the measured velocity (rad/s), SI units, values written with ``%.17g`` so that a round trip is exact. Lines starting
    with ``#`` are comments and blank lines are skipped. A comment line ``# meta: {json}``
    before the header holds ``meta`` (robodyn writes it as the first line). The loader
    option ``degrees=True`` reads the ``q`` columns in degrees. Files over
    :data:`MAX_CSV_BYTES` are refused before reading.

Meta is parsed by :func:`robodyn.io.meta.parse_json_object` (size and depth limits) and its
known keys are type-checked by :func:`robodyn.io.meta.validate_dataset_meta`. The readers
return a :class:`RawDataset`; :func:`robodyn.data.load_dataset` validates it into a
:class:`~robodyn.data.Dataset`.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..errors import DataError
from .atomic import atomic_write, check_writable
from .meta import parse_json_object, quote, validate_dataset_meta
from .npz import ExpectedArray, NpzLimits, read_npz

__all__ = ["DATASET_EXTENSIONS", "MAX_CSV_BYTES", "NPZ_LIMITS", "RawDataset", "check_output_path", "csv_header",
           "dataset_suffix", "meta_json", "read_csv", "read_npz_dataset", "write_csv", "write_npz"]

#: The largest dataset CSV read, bytes (about 10⁷ rows of 6 joints).
MAX_CSV_BYTES = 4 * 2**30
#: Bounds on a dataset .npz: 2 GiB per array, 6 GiB in all.
NPZ_LIMITS = NpzLimits(max_array_bytes=2 * 2**30, max_total_bytes=6 * 2**30)

#: The dataset files robodyn reads and writes, by extension
DATASET_EXTENSIONS = (".npz", ".csv")

_DESCRIPTION = {
    "t": "the time stamps, shape (N,) in s",
    "q": "the joint positions, shape (N, n) in rad",
    "tau": "the joint torques, shape (N, n) in N·m",
    "qd": "the measured joint velocities, shape (N, n) in rad/s",
}
_EXPECT = {
    "t": ExpectedArray("iuf", ("N",), what=_DESCRIPTION["t"]),
    "q": ExpectedArray("iuf", ("N", "n"), what=_DESCRIPTION["q"]),
    "tau": ExpectedArray("iuf", ("N", "n"), what=_DESCRIPTION["tau"]),
    "qd": ExpectedArray("iuf", ("N", "n"), required=False, what=_DESCRIPTION["qd"]),
    "meta": ExpectedArray("US", (), required=False, what="meta=numpy.array(json.dumps(meta))"),
}


@dataclass(frozen=True)
class RawDataset:
    """What a dataset file holds, before validation: t (N,), q (N, n), tau (N, n), meta, and
    qd (N, n) or None."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    meta: dict[str, Any]
    qd: np.ndarray | None = None


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def dataset_suffix(path: str | os.PathLike[str], *, action: str) -> str:
    """The extension of a dataset file (``.npz`` or ``.csv``, lower case), refused if another."""
    suffix = Path(path).suffix.lower()
    if suffix not in DATASET_EXTENSIONS:
        shown = f"'{Path(path).suffix}'" if Path(path).suffix else "none"
        raise DataError(
            f"{path}: cannot {action} a dataset with extension {shown}; "
            "fix: use a file name ending in .npz or .csv"
        )
    return suffix


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """Check before long work that a dataset can be saved to `path`, writing nothing: `path`
    as a :class:`~pathlib.Path`; a :class:`~robodyn.errors.DataError` for an extension other
    than ``.npz``/``.csv``, an :class:`~robodyn.errors.OutputError` where the file could not
    be written (:func:`robodyn.io.atomic.check_writable`)."""
    dataset_suffix(path, action="save")
    return check_writable(path)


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


def meta_json(meta: Mapping[str, Any], source: str) -> str:
    """`meta` as one line of standard JSON (what both formats store), or a DataError naming `source`."""
    _check_meta_keys(meta, "meta", source)
    try:
        return json.dumps(meta, allow_nan=False, ensure_ascii=True)
    except (TypeError, ValueError, RecursionError) as exc:
        raise DataError(
            f"{source}: meta is not JSON-serialisable ({_one_line(exc)}); fix: keep meta to str, "
            "int, finite float, bool, None, lists and dicts with str keys (convert NumPy values "
            "with .item() or .tolist())"
        ) from None


def _check_size(path: Path, source: str, limit: int) -> None:
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise DataError(f"{source}: cannot read the file ({_one_line(exc.strerror or exc)}); "
                        "fix: check the path and its permissions") from None
    if size > limit:
        raise DataError(f"{source}: the file has {size / 2**30:.1f} GiB, more than the {limit / 2**30:.0f} GiB "
                        "a CSV dataset may have; fix: store long logs as .npz")


def read_npz_dataset(path: Path, source: str) -> RawDataset:
    """The arrays and meta of a dataset ``.npz`` (see the module docstring), not yet validated."""
    arrays = read_npz(path, NPZ_LIMITS, source=source, expect=_EXPECT)
    meta: dict[str, Any] = {}
    if "meta" in arrays:
        value = arrays["meta"][()]
        text = value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)
        meta = validate_dataset_meta(parse_json_object(text, source=source, where="key 'meta'"), source)
    return RawDataset(arrays["t"], arrays["q"], arrays["tau"], meta, arrays.get("qd"))


def write_npz(path: str | os.PathLike[str], t, q, tau, meta_json: str, qd=None) -> None:
    """Write a dataset ``.npz`` (keys ``t``, ``q``, ``tau``, ``meta``; ``qd`` if given) atomically."""
    extra = {} if qd is None else {"qd": qd}

    def write(f: IO[bytes]) -> None:
        np.savez(f, t=t, q=q, tau=tau, meta=np.array(meta_json), **extra)

    atomic_write(path, write)


def write_csv(path: str | os.PathLike[str], t, q, tau, meta_json: str, qd=None) -> None:
    """Write a dataset ``.csv`` (``# meta:`` line, header, ``%.17g`` rows; the ``qd``
    columns last, if given) atomically."""
    header = ",".join(csv_header(q.shape[1], qd is not None))
    table = np.column_stack([t, q, tau] + ([] if qd is None else [qd]))

    def write(f: IO[str]) -> None:
        f.write(f"# meta: {meta_json}\n")
        f.write(header + "\n")
        np.savetxt(f, table, fmt="%.17g", delimiter=",")

    atomic_write(path, write, text=True)


def csv_header(n: int, velocity: bool = False) -> list[str]:
    """``t,q1..qn,tau1..taun`` (and ``qd1..qdn`` with ``velocity``)."""
    names = ["t"] + [f"q{j}" for j in range(1, n + 1)] + [f"tau{j}" for j in range(1, n + 1)]
    return names + ([f"qd{j}" for j in range(1, n + 1)] if velocity else [])


_CSV_NAME = re.compile(r"t|q[1-9][0-9]*|tau[1-9][0-9]*|qd[1-9][0-9]*")


_PLAIN_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\[\] -]{0,39}")


def _column_name(name: str) -> str:
    """A column name for a message: quoted if it looks like one, else only described (a
    file that is not a CSV log, a password file say, must not have its text echoed)."""
    if _PLAIN_NAME.fullmatch(name):
        return repr(name)
    return f"of {len(name)} characters that is no column name"


def _check_csv_header(names: list[str], source: str, lineno: int) -> tuple[int, bool]:
    """Check the header is exactly ``t,q1..qn,tau1..taun[,qd1..qdn]``; return n and whether
    the velocity columns are there."""
    fix = "fix: the header must be exactly t,q1,...,qn,tau1,...,taun (SI units; qd1,...,qdn may follow)"
    where = f"header (line {lineno})"
    for j, name in enumerate(names):
        if not name:
            raise DataError(f"{source}: {where}: column {j + 1} has an empty name; {fix}")
        if not _CSV_NAME.fullmatch(name):
            raise DataError(f"{source}: {where}: unknown column {_column_name(name)} (column {j + 1}); {fix}")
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
    for prefix in ("q", "tau", "qd"):
        idx = [int(name[len(prefix):]) for name in names if re.fullmatch(prefix + r"[0-9]+", name)]
        top = max(idx, default=0)
        for j in range(1, (top if prefix == "qd" else max(top, 1)) + 1):
            if f"{prefix}{j}" not in first:
                raise DataError(f"{source}: {where}: missing column '{prefix}{j}'; {fix}")
        counts[prefix] = top
    n_q, n_tau, velocity = counts["q"], counts["tau"], counts["qd"] > 0
    if velocity and counts["qd"] != n_q:
        raise DataError(f"{source}: {where}: columns q1..q{n_q} but qd1..qd{counts['qd']}; fix: give one "
                        "velocity column per joint, or none")
    if n_q != n_tau:
        short = "tau" if n_tau < n_q else "q"
        raise DataError(
            f"{source}: {where}: n mismatch: columns q1..q{n_q} but tau1..tau{n_tau} "
            f"(missing column '{short}{min(n_q, n_tau) + 1}'); fix: give one torque column "
            "per joint, header t,q1,...,qn,tau1,...,taun"
        )
    for j, (got, want) in enumerate(zip(names, csv_header(n_q, velocity))):
        if got != want:
            raise DataError(
                f"{source}: {where}: column {j + 1} is '{got}' but must be '{want}'; {fix}"
            )
    return n_q, velocity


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
                shown = "an empty cell" if not text else text
                raise DataError(
                    f"{source}: line {lineno} (sample {k}), column '{name}': cannot read "
                    f"{quote(shown)} as a number; fix: write plain decimal numbers (SI units, '.' as "
                    "the decimal point)"
                ) from None


def read_csv(path: Path, source: str, degrees: bool = False) -> RawDataset:
    """The arrays and meta of a dataset CSV (see the module docstring), not yet validated."""
    _check_size(path, source, MAX_CSV_BYTES)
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
                meta = parse_json_object(body[len("meta:"):].strip(), source=source,
                                         where=f"meta (line {lineno})")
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
    n, velocity = _check_csv_header(names, source, header[0])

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
    tau = table[:, 1 + n : 1 + 2 * n]
    qd = table[:, 1 + 2 * n :] if velocity else None
    if degrees:
        q = np.deg2rad(q)
        qd = None if qd is None else np.deg2rad(qd)
    return RawDataset(t, q, tau, validate_dataset_meta(meta, source), qd)
