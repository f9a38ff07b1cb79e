"""What real loggers write that robodyn mends before a log becomes signals, each said in a note.

Units: t s, q rad (a reader's output, :class:`~robodyn.logs.table.RawLog`).

Three mends, run by :func:`robodyn.logs.read_log` on every reader's output, in this order:

1. **Rows that miss a value** (:func:`drop_missing`): NaN, ±inf, an empty cell or a null in
   the time, a position, a recorded effort or a mapped velocity. Such rows are dropped (the
   resampling then bridges them as it bridges a late sample); a column that holds no value
   in any row is refused instead, naming it and the fix (an effort that is not recorded
   belongs out of ``--effort-joints``).
2. **Rows out of time order** (:func:`sort_rows`): where every row stands within
   :data:`REORDER_ROWS` rows of its place in time order (messages written late, also across a
   gap), the rows are sorted by their stamps. Rows farther from their place mean a clock that
   was reset or two recordings concatenated, which the loader refuses
   (:func:`robodyn.logs.resampling.clean_times`): sorting would interleave them.
3. **Angles that wrap at ±π** (:func:`unwrap_angles`): a joint whose position jumps by
   more than π between two samples, every such jump within :data:`WRAP_TOLERANCE` of a
   whole number of turns, is unwrapped (``numpy.unwrap``'s rule). No joint turns by π in one
   sample; a jump that is not a whole turn is left alone, and the plausibility check
   (:mod:`robodyn.logs.plausibility`) warns about it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import DataError
from ..io.meta import quote
from .table import RawLog

__all__ = ["drop_missing", "sort_rows", "unwrap_angles", "whole_turns", "REORDER_ROWS", "WRAP_TOLERANCE"]

#: The farthest a row may stand from its place in time order, in rows, to be read as written late.
REORDER_ROWS = 10
#: How far from a whole number of turns a jump may be and still be read as a wrap, rad
#: (45° in one sample: faster than any joint).
WRAP_TOLERANCE = math.pi / 4
_SHOWN = 3  # column names a note lists


def drop_missing(raw: RawLog, source: str) -> RawLog:
    """The log without its rows that miss a value (see the module docstring).

    Parameters
    ----------
    raw : RawLog
        A reader's output; ``t`` may hold NaN where a row has no stamp (``t0`` is then the
        first finite stamp's).
    source : str
        The file, for the messages.

    Returns
    -------
    RawLog
        `raw` itself where nothing is missing; else the complete rows, ``t`` again from
        the first of them, and a note saying how many rows were dropped and where.

    Raises
    ------
    DataError
        A mapped column without a value in any row, or no complete row at all.
    """
    blocks = _blocks(raw)
    bad = np.zeros(len(raw.t), dtype=bool)
    for _, values, _ in blocks:
        bad |= ~np.isfinite(values)
    if not bad.any():
        return raw
    _refuse_empty_columns(blocks, source)
    keep = ~bad
    if keep.sum() < 3:
        raise DataError(f"{source}: only {int(keep.sum())} rows hold a value in every mapped column; fix: "
                        "check the column mapping (--columns), or fill the missing values")
    where = [name for name, values, _ in blocks if not np.isfinite(values).all()]
    shown = ", ".join(quote(name) for name in where[:_SHOWN]) + (f" and {len(where) - _SHOWN} more"
                                                                   if len(where) > _SHOWN else "")
    dropped = int(bad.sum())
    rows = "1 row" if dropped == 1 else f"{dropped} rows"
    note = (f"{rows} ({100.0 * dropped / len(bad):.2g} %) miss a value (NaN, inf, an empty cell or a "
            f"null) in {shown}: they were dropped, and the resampling bridges them")
    return _rows(raw, keep, note)


def _rows(raw: RawLog, rows: np.ndarray, note: str) -> RawLog:
    """``raw`` with only ``rows`` (a mask or an order), ``t`` again from the first of them, and ``note``."""
    t = raw.t[rows]
    shift = float(t[0])
    return replace(raw, t=t - shift, t0=raw.t0 + shift, q=raw.q[rows], tau=raw.tau[rows],
                   qd=None if raw.qd is None else raw.qd[rows], notes=[*raw.notes, note])


def _blocks(raw: RawLog) -> list[tuple[str, np.ndarray, str]]:
    """(column name, (N,) values, role) of every mapped column: t, q, the recorded τ, q̇."""
    names = raw.columns
    effort = range(raw.n) if raw.effort is None else raw.effort
    tau_names = names.get("tau", [])
    if len(tau_names) == raw.n and raw.effort is not None:  # a bag names every joint's effort
        tau_names = [tau_names[j] for j in effort]
    out = [((names.get("t") or ["t"])[0], raw.t, "t")]
    out += [(name, raw.q[:, j], "q") for j, name in enumerate(names["q"])]
    out += [(name, raw.tau[:, j], "tau") for j, name in zip(effort, tau_names)]
    if raw.qd is not None:
        out += [(name, raw.qd[:, j], "qd") for j, name in enumerate(names.get("qd", []))]
    return out


def _refuse_empty_columns(blocks: list[tuple[str, np.ndarray, str]], source: str) -> None:
    """A DataError naming the mapped columns without a value in any row, and the fix."""
    empty = [(name, role) for name, values, role in blocks if not np.isfinite(values).any()]
    if not empty:
        return
    names = ", ".join(quote(name) for name, _ in empty[:_SHOWN]) + (
        f" and {len(empty) - _SHOWN} more" if len(empty) > _SHOWN else "")
    roles = {role for _, role in empty}
    if roles == {"tau"}:
        fix = ("those joints' efforts are not recorded: name the joints whose effort is, --effort-joints NAMES "
               "(effort_joints=)")
    elif roles == {"qd"}:
        fix = "drop qd= from the column mapping (--columns)"
    else:
        fix = "map another column (--columns)"
    raise DataError(f"{source}: column(s) {names} hold no value in any row (NaN, inf or empty throughout); "
                    f"fix: {fix}")


def sort_rows(raw: RawLog) -> RawLog:
    """The log's rows in time order, where each stands within :data:`REORDER_ROWS` rows of its place.

    Parameters
    ----------
    raw : RawLog
        Finite stamps (:func:`drop_missing` first).

    Returns
    -------
    RawLog
        `raw` itself where the stamps never go back, or where some row stands more than
        :data:`REORDER_ROWS` rows from its place in time order (a clock reset: refused later,
        by the loader); else the rows sorted by stamp (stable: equal stamps keep their
        order), ``t`` again from the earliest stamp, and a note.
    """
    dt = np.diff(raw.t)
    back = dt < 0
    if not back.any():
        return raw
    order = np.argsort(raw.t, kind="stable")
    if np.abs(order - np.arange(len(order))).max() > REORDER_ROWS:
        return raw
    count = int(back.sum())
    rows = "1 row was" if count == 1 else f"{count} rows were"
    return _rows(raw, order, f"{rows} out of time order (the stamps go back by {-1e3 * float(dt.min()):.3g} ms at "
                             "most, messages written late): the rows were sorted by their stamps")


def unwrap_angles(raw: RawLog) -> RawLog:
    """The log with each joint that wraps at ±π unwrapped (see the module docstring).

    Parameters
    ----------
    raw : RawLog
        Finite positions, in time order.

    Returns
    -------
    RawLog
        `raw` itself where no joint wraps; else a copy whose wrapping joints' q is
        continuous, with a note naming them.
    """
    if len(raw.t) < 2:
        return raw
    steps = np.diff(raw.q, axis=0)
    jumps = np.abs(steps) > math.pi
    wrapping = [int(j) for j in np.flatnonzero(jumps.any(axis=0)) if whole_turns(steps[jumps[:, j], j]).all()]
    if not wrapping:
        return raw
    q = raw.q.copy()
    labels = raw.meta.get("joints") or raw.columns["q"]
    said = []
    for j in wrapping:
        turns = np.where(jumps[:, j], np.round(steps[:, j] / (2.0 * math.pi)), 0.0)
        q[1:, j] -= 2.0 * math.pi * np.cumsum(turns)
        count = int(jumps[:, j].sum())
        said.append(f"{labels[j]} ({count} time{'' if count == 1 else 's'})")
    note = (f"joint(s) {', '.join(said)}: q wraps at ±π in the log (a jump of a whole turn between two samples): "
            "unwrapped")
    return replace(raw, q=q, notes=[*raw.notes, note])


def whole_turns(steps: np.ndarray) -> np.ndarray:
    """Which of ``steps`` (rad) are within :data:`WRAP_TOLERANCE` of a whole number of turns, bool."""
    return np.abs(steps - 2.0 * math.pi * np.round(steps / (2.0 * math.pi))) <= WRAP_TOLERANCE
