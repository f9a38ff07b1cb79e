"""CSV logs with a header of any names, read through a :class:`~robodyn.logs.mapping.ColumnMapping`.

Units: the mapping's units in the file; SI and radians out (t s, q rad, τ N·m).

Format. UTF-8 text (a BOM is skipped); lines starting with ``#`` and blank lines are
skipped anywhere; the first other line is the header. The delimiter is the one of
``,`` ``;`` and tab that occurs most often in the header. Names may be quoted (``"time"``).
Only the mapped columns are converted; the others may hold anything (text, empty cells,
``#``: a ``#`` inside a row is data, not a comment), and rows may be longer than the header.
Numbers are plain decimals; in a ``;``-separated file (a European spreadsheet's export) a
``,`` decimal point is read too, with a note. A missing value (an empty cell, ``nan``, ``NA``,
``N/A``, ``null``, ``None``; :data:`MISSING`) is read as NaN, and the rows that hold one are
dropped with a note (:mod:`robodyn.logs.repair`).

Time. Numbers are parsed as float64 and the first stamp is subtracted afterwards, so Unix
times keep about 0.25 µs (seconds) or 256 ns (nanoseconds since the epoch); that is below
any logger's jitter, and the grid after resampling is exact. Parquet keeps int64 stamps
exactly. A time column of ISO 8601 date-times (what pandas writes for a datetime index:
``2024-05-01 12:00:00.123456``; also with ``T``, ``Z`` or an offset such as ``+02:00``) is read
to the microsecond, in s, with a note; a date-time without a zone counts as UTC, and the
mapping's t unit is not used. A column that mixes numbers and date-times is refused.

Speed. ``numpy.loadtxt`` with ``usecols`` (its C parser) reads 10⁶ rows × 13 columns
(154 MB of text) in about 1.1 s with a peak of 130 MB (the arrays are 104 MB);
``pyarrow.csv`` took 2.0 s and 550 MB for the same file on the same two cores, so it is not
used. Where a cell is not a plain number (an empty one, ``NA``), the columns are read again
with a Python converter per cell (about 10× slower), and if a cell is neither a number nor a
missing value, a pass in Python finds the first bad line and names it with its column.

Limits: files up to :data:`MAX_CSV_BYTES` (4 GiB); a header line up to
:data:`MAX_HEADER_CHARS` characters and :data:`MAX_COLUMNS` columns (checked before the
rows are read).
"""

from __future__ import annotations

import csv
import math
import os
import warnings
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import IO

import numpy as np

from ..errors import DataError
from ..io.meta import clean_source, quote
from .mapping import ColumnMapping, ResolvedColumns
from .table import MAX_SAMPLES, RawLog, first_stamp

__all__ = ["read_csv_log", "datetime_seconds", "header_names", "MAX_CSV_BYTES", "MAX_HEADER_CHARS", "MAX_COLUMNS", "MISSING"]

#: The largest CSV log read, bytes. A row of k mapped numbers takes at least 2k bytes, so
#: the arrays read are at most 4 × the file's size (about 0.7 × for ``%.9g`` numbers).
MAX_CSV_BYTES = 4 * 2**30
#: The longest header line, characters.
MAX_HEADER_CHARS = 1 << 20
#: The most columns a header may have.
MAX_COLUMNS = 100_000
_DELIMITERS = (",", ";", "\t")
#: The texts of a cell (in lower case, stripped) read as a missing value.
MISSING = frozenset({"", "nan", "na", "n/a", "null", "none"})


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _open(path: Path, source: str) -> IO[str]:
    try:
        size = path.stat().st_size
        if not path.is_file():
            raise DataError(f"{source}: not a regular file; fix: give the path of a CSV log")
        if size > MAX_CSV_BYTES:
            raise DataError(f"{source}: the file has {size / 2**30:.1f} GiB, more than the "
                            f"{MAX_CSV_BYTES / 2**30:.0f} GiB a CSV log may have; fix: split it, "
                            "or store it as Parquet")
        if size == 0:
            raise DataError(f"{source}: the file is empty (0 bytes); fix: give a CSV log with a "
                            "header line and one row per sample")
        return open(path, encoding="utf-8-sig", newline="")
    except FileNotFoundError:
        raise DataError(f"{source}: no such file; fix: check the path") from None
    except OSError as exc:
        raise DataError(f"{source}: cannot read the file ({_one_line(exc.strerror or exc)}); "
                        "fix: check the path and its permissions") from None


def _header(f: IO[str], source: str) -> tuple[list[str], str, int]:
    """The header's names, the delimiter and the header's line number (1-based)."""
    lineno = 0
    while True:
        line = f.readline(MAX_HEADER_CHARS + 1)
        lineno += 1
        if not line:
            raise DataError(f"{source}: no header line (the file holds only blank or '#' lines); "
                            "fix: give a header line naming the columns, then one row per sample")
        if len(line) > MAX_HEADER_CHARS and not line.endswith("\n"):
            raise DataError(f"{source}: line {lineno} (the header) is longer than "
                            f"{MAX_HEADER_CHARS} characters; fix: give a header of column names "
                            "(is this a CSV file?)")
        text = line.strip()
        if text and not text.startswith("#"):
            break
    delimiter = max(_DELIMITERS, key=text.count)
    names = next(csv.reader([text], delimiter=delimiter))
    if len(names) > MAX_COLUMNS:
        raise DataError(f"{source}: the header (line {lineno}) has {len(names)} columns, more than "
                        f"{MAX_COLUMNS}; fix: export only the columns the log needs")
    return [name.strip() for name in names], delimiter, lineno


def header_names(path: str | os.PathLike[str]) -> list[str]:
    """The column names of a CSV log's header (DataError where it has none)."""
    p = Path(path)
    source = clean_source(path)
    with _open(p, source) as f:
        return _header(f, source)[0]


def _diagnose(path: Path, source: str, delimiter: str, header_line: int, names: list[str],
              cols: ResolvedColumns) -> DataError:
    """The first bad data line (too short, or a mapped cell that is not a number)."""
    need = max(cols.indices)
    with open(path, encoding="utf-8-sig", newline="") as f:
        for lineno, line in enumerate(f, start=1):
            text = line.strip()
            if lineno <= header_line or not text or text.startswith("#"):
                continue
            cells = next(csv.reader([text], delimiter=delimiter))
            if len(cells) <= need:
                return DataError(f"{source}: line {lineno} has {len(cells)} cells, but the mapped "
                                 f"column {quote(names[need])} is column {need + 1}; fix: give every "
                                 "row a value for each mapped column")
            for j in cols.indices:
                cell = cells[j].strip()
                try:
                    _cell(cell, decimal_comma=delimiter == ";")
                except ValueError:
                    if j == cols.t and _is_datetime(cell):
                        continue
                    shown = "an empty cell" if not cell else quote(cell)
                    return DataError(f"{source}: line {lineno}, column {quote(names[j])}: cannot "
                                     f"read {shown} as a number; fix: write plain decimal numbers "
                                     "('.' as the decimal point), or map another column")
    return DataError(f"{source}: the rows cannot be read as numbers; fix: write plain decimal "
                     "numbers, one value per header column")


def _is_datetime(text: str) -> bool:
    try:
        datetime_seconds(text)
    except ValueError:
        return False
    return True


def _cell(text: str, decimal_comma: bool = False) -> float:
    """A mapped cell as a number; a missing value (:data:`MISSING`) as NaN; with
    ``decimal_comma``, one ``,`` in a cell without ``.`` is its decimal point."""
    text = text.strip()
    if text.lower() in MISSING:
        return math.nan
    if "_" in text:  # float() accepts '1_0'; numpy does not
        raise ValueError(text)
    if decimal_comma and text.count(",") == 1 and "." not in text:
        text = text.replace(",", ".")
    return float(text)


def datetime_seconds(text: str) -> float:
    """An ISO 8601 date-time as s since 1970-01-01 UTC (to the microsecond; no zone: UTC).

    Raises ValueError for anything else."""
    text = text.strip()
    if not (len(text) >= 10 and text[:4].isdigit() and text[4] == "-"):  # not a number's form
        raise ValueError(text)
    stamp = datetime.fromisoformat(text)
    return (stamp if stamp.tzinfo else stamp.replace(tzinfo=timezone.utc)).timestamp()


@dataclass
class _Reading:
    """What the slow path met: decimal commas, and the time column's numbers and date-times."""

    commas: bool = False
    numbers: bool = False
    dates: bool = False


def _converters(cols: ResolvedColumns, decimal_comma: bool, seen: _Reading) -> dict:
    """A converter per mapped column (file index): missing values, decimal commas, and for t
    date-times too; ``seen`` records what they met."""
    def cell(text: str) -> float:
        seen.commas = seen.commas or (decimal_comma and "," in text)
        return _cell(text, decimal_comma)

    def stamp(text: str) -> float:
        try:
            value = cell(text)
        except ValueError:
            value, seen.dates = datetime_seconds(text), True
            return value
        seen.numbers = seen.numbers or math.isfinite(value)
        return value

    return {j: stamp if j == cols.t else cell for j in cols.indices}


def _read_with_missing(path: Path, source: str, cols: ResolvedColumns) -> tuple[np.ndarray | None, _Reading]:
    """The mapped columns read again, a cell per Python call, with missing values as NaN (the
    rows that hold them are dropped later, :func:`robodyn.logs.repair.drop_missing`), in a
    ``;``-separated file decimal commas, and date-times in the time column; None where some
    cell is none of these (then :func:`_diagnose` names it)."""
    seen = _Reading()
    with open(path, encoding="utf-8-sig", newline="") as f:
        _, delimiter, _ = _header(f, source)
        try:
            table = np.loadtxt(_data_lines(f), delimiter=delimiter, usecols=cols.indices, dtype=np.float64,
                               comments=None, quotechar='"', ndmin=2,
                               converters=_converters(cols, delimiter == ";", seen))
        except ValueError:
            return None, seen
    if seen.dates and seen.numbers:
        raise DataError(f"{source}: the time column {quote(cols.names['t'][0])} holds both numbers and "
                        "date-times; fix: write one kind of stamp throughout")
    return table, seen


def _data_lines(f: IO[str]):
    """The lines after the header, without the comment lines (``#`` first): a ``#`` inside a
    row is a cell's text, which ``loadtxt(comments="#")`` would cut the row at."""
    return (line for line in f if not line.lstrip().startswith("#"))


def read_csv_log(path: str | os.PathLike[str], mapping: ColumnMapping, *, joints=None,
                 effort_joints=None) -> RawLog:
    """Read a CSV log's mapped columns (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    mapping : ColumnMapping
        Which columns are t, q, τ (and q̇), and their units.
    joints, effort_joints : sequence of str, optional
        The joints' names for ``{name}`` patterns; the joints whose effort is recorded
        (:meth:`ColumnMapping.resolve`).

    Returns
    -------
    RawLog
        ``t`` (N,) s from the first sample, ``q`` (N, n) rad, ``tau`` (N, n) N·m (0.0 for a
        joint without effort), ``qd`` (N, n) rad/s if mapped.

    Raises
    ------
    DataError
        One line naming the file: missing, empty, too large, not UTF-8, no header, huge
        header; a mapping problem (:meth:`ColumnMapping.resolve`, listing the columns
        found); no data rows; a bad cell (line and column). Missing values are NaN here (see
        the module docstring).
    """
    p = Path(path)
    source = clean_source(path)
    notes: list[str] = []
    dates = False
    try:
        with _open(p, source) as f:
            names, delimiter, header_line = _header(f, source)
            cols = mapping.resolve(names, source=source, joints=joints, effort_joints=effort_joints)
            try:
                with warnings.catch_warnings():
                    # an empty table is refused below, with the file named
                    warnings.filterwarnings("ignore", "loadtxt: input contained no data", UserWarning)
                    # no max_rows: loadtxt would allocate that many rows up front
                    table = np.loadtxt(_data_lines(f), delimiter=delimiter, usecols=cols.indices,
                                       dtype=np.float64, comments=None, quotechar='"', ndmin=2)
            except MemoryError:
                raise DataError(f"{source}: not enough memory for the log's rows; fix: split the log, "
                                "or free memory") from None
            except ValueError:
                table, seen = _read_with_missing(p, source, cols)
                if seen.commas:
                    notes.append("read ',' as the decimal point (the file is ';'-separated)")
                if seen.dates and table is not None:
                    dates = True
                    notes.append(f"the time column {quote(cols.names['t'][0])} holds date-times: read in s "
                                 "(UTC where no zone is given), the mapping's t unit not used")
                if table is None:
                    raise _diagnose(p, source, delimiter, header_line, names, cols) from None
    except UnicodeDecodeError as exc:
        raise DataError(f"{source}: not UTF-8 text ({exc.reason}); fix: save the log as UTF-8") from None
    if table.shape[0] == 0:
        raise DataError(f"{source}: no data rows after the header (line {header_line}); fix: give "
                        "one row per sample")
    if table.shape[0] > MAX_SAMPLES:
        raise DataError(f"{source}: more than {MAX_SAMPLES} rows; fix: split the log")
    return _raw_log(table, cols, mapping, notes, dates)


def _raw_log(table: np.ndarray, cols: ResolvedColumns, mapping: ColumnMapping, notes: list[str],
             dates: bool = False) -> RawLog:
    """The RawLog of the mapped columns read (t, q, τ of the effort joints, q̇), in SI, with the
    reader's notes; ``dates``: the time column was date-times, read in s already."""
    n, m = cols.n, len(cols.tau)
    t_factor = 1.0 if cols.t is None or dates else cols.factors["t"]
    if cols.t is None:  # no time column: the row numbers, which the reader scales by the rows' period
        t_file, values = np.arange(len(table), dtype=np.float64), table
    else:
        t_file, values = table[:, 0], table[:, 1:]
    first = first_stamp(t_file)
    t = (t_file - first) * t_factor
    q = values[:, :n]
    if cols.effort is None:
        tau = values[:, n:n + m]
    else:  # the joints without effort hold 0.0 (Dataset.effort_joints says which are real)
        tau = np.zeros((len(t), n))
        tau[:, list(cols.effort)] = values[:, n:n + m]
    qd = values[:, n + m:] if cols.qd is not None else None
    for block, role in ((q, "q"), (tau, "tau"), (qd, "qd")):
        if block is not None and cols.factors[role] != 1.0:
            block *= cols.factors[role]
    return RawLog(t=t, q=q, tau=tau, t0=0.0 if cols.t is None else first * t_factor,
                  columns={role: list(names_) for role, names_ in cols.names.items()},
                  meta={"format": "csv", "mapping": mapping.describe(),
                        **({"joints": list(cols.joints)} if cols.joints is not None else {})},
                  qd=qd, effort=cols.effort, notes=list(notes))
