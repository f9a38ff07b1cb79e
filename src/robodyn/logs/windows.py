"""Parts of a log in time, and dense logs decimated without aliasing.

Units: t, START, END and Tp in s; q in rad, q̇ in rad/s, τ in N·m; the anti-aliasing
cut-off in Hz.

- :func:`time_window`: the samples with START ≤ t < END of each episode, t the log's own
  time: its time column in s (:func:`robodyn.logs.load_log` counts t from the first stamp
  and keeps that stamp as ``meta["t_offset"]``, added back here), or a dataset file's
  ``t``; episodes left with fewer than :data:`MIN_WINDOW_SAMPLES` samples are dropped.
  ``parse_window("60:")`` is 60 s to the end.
- :func:`decimate`: every K-th sample after a zero-phase low-pass of q, τ (and q̇): a
  Butterworth filter of order 4, forward and backward (:func:`robodyn.signals.filtering.smooth`,
  with its edge extension), at :data:`ANTI_ALIAS` × the new Nyquist frequency 1/(2 K Tp).
  Keeping every K-th sample of an unfiltered 1 kHz log aliases everything between 50 and
  500 Hz into a 100 Hz one (motor ripple, encoder noise, the drives' current loops).
  ``target_factor`` turns a target Tp into K (an integer within 10⁻⁶).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..checks import check_int, is_real
from ..data import Dataset
from ..errors import SettingsError
from ..signals.filtering import FilterSettings, smooth

__all__ = ["ANTI_ALIAS", "MIN_WINDOW_SAMPLES", "decimate", "parse_window", "target_factor", "time_window"]

#: The anti-aliasing cut-off as a share of the decimated data's Nyquist frequency.
ANTI_ALIAS = 0.8
#: Episodes a window leaves shorter than this are dropped (γ needs 3 samples; a filter more).
MIN_WINDOW_SAMPLES = 10


def parse_window(text: str, option: str = "--window") -> tuple[float, float]:
    """``"START:END"`` in s (either may be empty: the log's start, its end) as two numbers."""
    start, sep, end = str(text).partition(":")
    try:
        lo = float(start) if start.strip() else -math.inf
        hi = float(end) if end.strip() else math.inf
    except ValueError:
        lo = hi = math.nan
    if not sep or math.isnan(lo) or math.isnan(hi) or not lo < hi:
        raise SettingsError(f"{option} {str(text)[:40]!r} is not START:END in s with START < END; fix: e.g. "
                            f"{option} 0:60 (the first minute) or {option} 60: (from 60 s to the end)")
    return lo, hi


def time_window(episodes: Sequence[Dataset], start: float, end: float, *, option: str = "--window"
                ) -> list[Dataset]:
    """The samples with ``start <= t < end`` of each episode (see the module docstring).

    Raises
    ------
    SettingsError
        If no episode keeps :data:`MIN_WINDOW_SAMPLES` samples (the log's time range named).
    """
    out = []
    for episode in episodes:
        t = episode.t + _clock(episode)
        inside = np.flatnonzero((t >= start) & (t < end))
        if len(inside) >= MIN_WINDOW_SAMPLES:
            out.append(episode.slice(int(inside[0]), int(inside[-1]) + 1))
    if not out:
        first = min(float(e.t[0]) + _clock(e) for e in episodes)
        last = max(float(e.t[-1]) + _clock(e) for e in episodes)
        raise SettingsError(f"{option} {start:g}:{end:g} s keeps fewer than {MIN_WINDOW_SAMPLES} samples of the "
                            f"data, whose time runs from {first:g} s to {last:g} s; fix: choose a window "
                            "inside that range")
    return out


def _clock(episode: Dataset) -> float:
    offset = episode.meta.get("t_offset")
    return float(offset) if is_real(offset) and math.isfinite(offset) else 0.0


def target_factor(Tp: float, target: float) -> int:
    """The decimation factor K that turns steps of `Tp` s into `target` s (an integer ≥ 1)."""
    k = target / Tp
    if not (k >= 1.0 - 1e-6 and abs(k - round(k)) <= 1e-6 * k):
        raise SettingsError(f"--Tp {target:g} s is not a whole multiple of the data's step {Tp:g} s; fix: give "
                            f"--Tp as K x {Tp:g} s (e.g. {Tp * max(1, round(k)):g}), or resample first")
    return int(round(k))


def decimate(episode: Dataset, factor: int) -> Dataset:
    """Every `factor`-th sample of `episode` after the anti-aliasing low-pass (module docstring).

    Parameters
    ----------
    episode : Dataset
        One episode, uniform at Tp.
    factor : int
        K ≥ 1 (1: the episode unchanged).

    Returns
    -------
    Dataset
        At K·Tp; ``meta["decimation"]`` records K, the cut-off (Hz) and the filter.
    """
    check_int(factor, f"--decimate {factor!r} is not a whole number >= 1; fix: e.g. --decimate 10", low=1, numpy=False)
    if factor == 1:
        return episode
    Tp = episode.Tp
    cutoff = ANTI_ALIAS * 0.5 / (factor * Tp)
    settings = FilterSettings("butterworth", cutoff_hz=cutoff, order=4)
    keep = slice(None, None, factor)
    q, tau = smooth(episode.q, Tp, settings)[keep], smooth(episode.tau, Tp, settings)[keep]
    qd = None if episode.qd is None else smooth(episode.qd, Tp, settings)[keep]
    effort = episode.effort_joints
    if len(effort) < episode.n:  # a joint without effort keeps its zeros, exactly
        tau[:, np.setdiff1d(np.arange(episode.n), effort)] = 0.0
    t = float(episode.t[0]) + factor * Tp * np.arange(len(q))
    meta = {**episode.meta, "Tp": factor * Tp,
            "decimation": {"factor": factor, "cutoff_hz": cutoff, "filter": "butterworth order 4, zero-phase"}}
    return Dataset(t, q, tau, meta, qd)
