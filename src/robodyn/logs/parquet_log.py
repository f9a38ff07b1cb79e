"""Parquet logs through a :class:`~robodyn.logs.mapping.ColumnMapping` (needs pyarrow).

Units: the mapping's units in the file (a timestamp column carries its own); SI and
radians out (t s, q rad, τ N·m).

pyarrow is an optional dependency (``pip install 'robodyn[logs]'``), imported only when a
Parquet file is read. Only the mapped top-level columns are read, one at a time into the
output arrays, so the peak is about the output plus one column (10⁶ rows × 13 columns:
see ``docs/noise.md`` for the measured time and memory).

Column types: t may be a timestamp (any unit; the mapping's t unit is then not used),
an integer (e.g. ns since the epoch: the first value is subtracted in integers, exactly,
before the conversion to float s) or a float; q and τ integer or float. Nulls in the time
column are refused with the row named; elsewhere a null, NaN or ±inf is a missing value, and
its row is dropped with a note (:mod:`robodyn.logs.repair`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError, SettingsError
from ..io.meta import clean_source, quote
from .mapping import ColumnMapping
from .table import MAX_SAMPLES, RawLog, first_stamp

__all__ = ["read_parquet_log", "require_pyarrow", "INSTALL_HINT"]

#: What to install for Parquet logs.
INSTALL_HINT = "pip install 'robodyn[logs]'"
_TS_FACTOR = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def require_pyarrow(source: str) -> Any:
    """``pyarrow.parquet``, or a SettingsError naming the extra to install."""
    try:
        import pyarrow.parquet as pq  # deferred: pyarrow, optional (robodyn[logs])
    except ImportError:
        raise SettingsError(f"{source}: reading Parquet needs pyarrow, which is not installed; "
                            f"fix: {INSTALL_HINT}") from None
    return pq


def _column(pf: Any, name: str, source: str) -> Any:
    import pyarrow as pa  # deferred: pyarrow, optional (robodyn[logs])

    try:
        table = pf.read(columns=[name], use_threads=True)
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise DataError(f"{source}: cannot read column {quote(name)} ({quote(str(exc), 80)}); fix: "
                        "copy the file again or re-export it") from None
    return table.column(0)


def _no_nulls(column: Any, name: str, source: str) -> None:
    """Refuse a time column with nulls (a stamp's exact int64 would be lost to NaN)."""
    if column.null_count:
        first = int(np.argmax(column.is_null().to_numpy(zero_copy_only=False)))
        raise DataError(f"{source}: column {quote(name)} has {column.null_count} null (missing) "
                        f"values, the first at row {first}; fix: remove those rows or fill them")


def _numbers(column: Any, name: str, source: str, *, time: bool) -> tuple[np.ndarray, float | None]:
    """The column as float64 or int64 numbers, and its own unit factor for timestamps."""
    import pyarrow as pa  # deferred: pyarrow, optional (robodyn[logs])

    kind = column.type
    if time:
        _no_nulls(column, name, source)
    elif column.null_count and (pa.types.is_integer(kind) or pa.types.is_floating(kind)):
        # a null is a missing value: NaN, and its row is dropped (robodyn.logs.repair)
        return column.cast(pa.float64()).fill_null(math.nan).to_numpy(), None
    if time and (pa.types.is_timestamp(kind) or pa.types.is_duration(kind)):
        return column.cast(pa.int64()).to_numpy(), _TS_FACTOR[kind.unit]
    if pa.types.is_integer(kind):
        return column.cast(pa.int64()).to_numpy(), None
    if pa.types.is_floating(kind):
        return column.cast(pa.float64()).to_numpy(), None
    what = "a timestamp, an integer or a float" if time else "integers or floats"
    raise DataError(f"{source}: column {quote(name)} has type {quote(str(kind))}, not numbers; "
                    f"fix: map a column of {what}")


def read_parquet_log(path: str | os.PathLike[str], mapping: ColumnMapping, *, joints=None,
                     effort_joints=None) -> RawLog:
    """Read a Parquet log's mapped columns (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.parquet`` file.
    mapping : ColumnMapping
        Which columns are t, q, τ (and q̇), and their units.
    joints, effort_joints : sequence of str, optional
        As for :func:`robodyn.logs.csv_log.read_csv_log`.

    Returns
    -------
    RawLog
        ``t`` (N,) s from the first sample, ``q`` (N, n) rad, ``tau`` (N, n) N·m.

    Raises
    ------
    SettingsError
        pyarrow is not installed (naming ``pip install 'robodyn[logs]'``).
    DataError
        One line naming the file: missing, not Parquet, a mapping problem (listing the
        columns found), no rows, a column of text, nulls in the time column. Nulls, NaN and
        inf elsewhere are NaN here, their rows dropped later (:mod:`robodyn.logs.repair`).
    """
    source = clean_source(path)
    pf, schema, rows = _open(Path(path), source)
    names = list(schema.names)
    cols = mapping.resolve(names, source=source, joints=joints, effort_joints=effort_joints)
    if rows == 0:
        raise DataError(f"{source}: the file has no rows; fix: give a log with one row per sample")
    if rows > MAX_SAMPLES:
        raise DataError(f"{source}: {rows} rows, more than {MAX_SAMPLES}; fix: split the log")
    t, t0, units, notes = _time(pf, schema, mapping, cols, rows, source)
    q, tau, qd = _signals(pf, names, cols, rows, source)
    meta = {"format": "parquet", "mapping": {**mapping.describe(), "units": units}}
    if cols.joints is not None:
        meta["joints"] = list(cols.joints)
    return RawLog(t=t, q=q, tau=tau, t0=t0, columns={role: list(v) for role, v in cols.names.items()},
                  meta=meta, notes=notes, qd=qd, effort=cols.effort)


def _open(p: Path, source: str) -> tuple[Any, Any, int]:
    """The Parquet file, its Arrow schema and its row count."""
    pq = require_pyarrow(source)
    import pyarrow as pa  # deferred: pyarrow, optional (robodyn[logs])

    if not p.is_file():
        raise DataError(f"{source}: {'no such file' if not p.exists() else 'not a regular file'}; "
                        "fix: give the path of a .parquet file")
    try:
        pf = pq.ParquetFile(p)
        schema = pf.schema_arrow
        rows = pf.metadata.num_rows
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise DataError(f"{source}: not a readable Parquet file ({quote(str(exc), 80)}); fix: give a "
                        "file written by pyarrow, pandas or another Parquet writer") from None
    return pf, schema, rows


def _time(pf: Any, schema: Any, mapping: ColumnMapping, cols: Any, rows: int,
          source: str) -> tuple[np.ndarray, float, dict[str, str], list[str]]:
    """t (N,) s from the first sample, the first sample's time (s), the units recorded and
    the notes (a timestamp column's own unit wins over the mapping's)."""
    if cols.t is None:  # no time column: the row numbers, which the reader scales by the rows' period
        return np.arange(rows, dtype=np.float64), 0.0, mapping.describe()["units"], []
    t_name = schema.names[cols.t]
    t_raw, t_factor = _numbers(_column(pf, t_name, source), t_name, source, time=True)
    if len(t_raw) != rows:
        raise DataError(f"{source}: column {quote(t_name)} has {len(t_raw)} rows but the file "
                        f"declares {rows}; fix: copy the file again or re-export it")
    notes = []
    units = mapping.describe()["units"]
    if t_factor is None:
        t_factor = cols.factors["t"]
    else:
        if "t" in mapping.units:
            notes.append(f"column {quote(t_name)} is a timestamp with its own unit; the mapping's t "
                         f"unit {quote(mapping.units['t'])} was not used")
        units["t"] = f"timestamp[{schema.field(cols.t).type.unit}]"
    first = t_raw[0] if t_raw.dtype.kind == "i" else first_stamp(t_raw)  # int64 stamps stay exact
    t = (t_raw - first).astype(np.float64) * t_factor
    t0 = float(first) * t_factor
    return t, t0, units, notes


def _signals(pf: Any, names: list[str], cols: Any, rows: int,
             source: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """q, τ and q̇ (N, n) in SI units, read column by column (τ 0.0 on a joint without effort)."""
    n = cols.n
    q = np.empty((rows, n))
    tau = np.zeros((rows, n))  # a joint without effort holds 0.0
    qd = np.empty((rows, n)) if cols.qd is not None else None
    blocks = [(q, "q", cols.q, range(n)), (tau, "tau", cols.tau, cols.effort_joints)]
    if qd is not None:
        blocks.append((qd, "qd", cols.qd, range(n)))
    for out, role, indices, targets in blocks:
        factor = cols.factors[role]
        for j, index in zip(targets, indices):
            name = names[index]
            values, _ = _numbers(_column(pf, name, source), name, source, time=False)
            if len(values) != rows:
                raise DataError(f"{source}: column {quote(name)} has {len(values)} rows, not "
                                f"{rows}; fix: copy the file again or re-export it")
            out[:, j] = values
            if factor != 1.0:
                out[:, j] *= factor
    return q, tau, qd
