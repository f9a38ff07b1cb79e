"""What a log reader returns, :class:`RawLog`, and where its time counts from (:func:`first_stamp`).

Units: ``t`` in s, ``q`` in rad, ``tau`` in N·m (already converted by the mapping).

A :class:`RawLog` is the log as recorded: time stamps that may jitter, repeat, go back or
jump, before :mod:`robodyn.logs.resampling` and :func:`robodyn.logs.load_log` turn it into
uniform :class:`~robodyn.data.Dataset` episodes. ``t`` is relative to the first sample
(``t0``, the absolute start in s, is kept apart): a Unix time of 1.7·10⁹ s keeps only
0.24 µs in a float64, less than a uniform grid needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


__all__ = ["RawLog", "first_stamp", "MAX_SAMPLES"]

#: Most samples a log may hold (10⁸: 10 GB of 6-joint float64 data).
MAX_SAMPLES: int = 100_000_000


@dataclass(frozen=True)
class RawLog:
    """A log as read, in SI units, before resampling.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time stamps relative to the first one, s (as recorded: not necessarily uniform).
    q : ndarray, shape (N, n)
        Joint positions, rad.
    tau : ndarray, shape (N, n)
        Joint torques, N·m.
    t0 : float
        Absolute time of the first sample in the log's clock, s.
    columns : dict
        Source names per role (``{"t": ["time"], "q": [...], "tau": [...]}``), for meta.
    meta : dict
        Provenance: ``source`` (file name), ``format``, ``mapping``, ``units``, ...
    notes : list of str
        Things the reader did that the user should know (fallbacks, skipped messages).
    qd : ndarray, shape (N, n), optional
        Measured joint velocities, rad/s; None when the log has none.
    effort : tuple of int, optional
        The 0-based joints whose torque was recorded (the others' τ columns hold 0.0);
        None: every joint.
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    t0: float
    columns: dict[str, list[str]]
    meta: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    qd: np.ndarray | None = None
    effort: tuple[int, ...] | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])


def first_stamp(t_file: np.ndarray) -> float:
    """The log's first finite stamp in the file's unit, what ``t`` counts from (0.0 without one:
    :func:`robodyn.logs.repair.drop_missing` then refuses the time column)."""
    finite = t_file[np.isfinite(t_file)][:1]
    return float(finite[0]) if finite.size else 0.0
