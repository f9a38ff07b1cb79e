"""Rows a logger wrote twice: the same joint positions in consecutive rows, a new stamp.

Units: t in s, q in rad (the rows are compared exactly).

A logger that reads a state it has already read writes q(k) = q(k−1) on every joint under
a new time stamp (6 % of the rows of a real 7-joint arm's 1 kHz log): a stale copy, whose
velocity by differences is 0 and the next one doubled. :func:`repeated_rows` finds them:
every joint equal to the row before, exactly, in a run of at most :data:`MAX_RUN` such rows
with motion on both sides (a joint standing still on its own repeats nothing, and a robot
standing still altogether makes long runs, which are rest, not stale reads). Where the log
records the velocity, a stale copy repeats it too (on that arm's log 1238 of the 1255 rows
whose q repeats); a row whose q repeats but whose measured velocity is new is a fresh reading
of a robot moving slower than its encoder resolves (a real 8-joint log at rest or creeping:
16 % of its last 20 s, not one with a repeated velocity), and is kept.
:func:`robodyn.logs.load_log` drops them (the first of each run stays) before resampling
onto a grid, and warns with their count.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_RUN", "repeated_rows"]

#: Longest run of repeated rows taken for stale reads (longer runs are the robot at rest).
MAX_RUN = 10


def repeated_rows(q: np.ndarray, qd: np.ndarray | None = None) -> np.ndarray:
    """Rows that repeat the row before on every joint (see the module), (N,) bool: q (N, n)
    rad, and the measured velocity qd (N, n) rad/s where the log records it."""
    same = np.zeros(len(q) + 1, dtype=bool)
    if len(q) > 1:
        same[1:-1] = np.all(q[1:] == q[:-1], axis=1)
        if qd is not None:
            same[1:-1] &= np.all(qd[1:] == qd[:-1], axis=1)
    edges = np.flatnonzero(np.diff(np.r_[False, same].astype(np.int8)))  # run starts and ends
    out = np.zeros(len(q), dtype=bool)
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a <= MAX_RUN and b < len(q):  # moving again after the run
            out[a:b] = True
    return out
