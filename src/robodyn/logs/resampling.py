"""Logs onto a uniform time grid: time-stamp checks, episodes at gaps, resampling, jitter.

Units: t, Tp and max_gap in s; jitter in µs; q in rad; τ in N·m.

A logger's clock jitters (10 µs on a 100 Hz loop is common), drops samples and
sometimes stops; robodyn's :class:`~robodyn.data.Dataset` needs a uniform grid (each step
within 10⁻⁶·Tp of the median). This module:

1. **Checks the stamps** (:func:`clean_times`). Repeated stamps keep the last sample of
   each run (the value in force from then on) and are counted. A stamp that goes *back*
   is refused: it means two runs were concatenated or the clock was reset, and sorting
   would interleave them; the fix is to split the log into runs (``train --data A B``).
   Rows written a few steps late are sorted before this, by :func:`robodyn.logs.read_log`
   (:mod:`robodyn.logs.repair`), and ROS bags by their reader, which knows why.
2. **Splits at gaps** (:func:`split_episodes`): a step longer than ``max_gap`` (default
   :data:`GAP_STEPS` = 3.5 median steps: two missing samples are bridged, three split)
   ends an episode; an episode is never bridged across a gap. Episodes shorter than
   ``min_samples`` are dropped and counted.
3. **Resamples** each episode onto ``t_first + k·Tp`` (:func:`resample`):

   - positions by a cubic spline (``scipy.interpolate.CubicSpline``, not-a-knot) per
     joint. Measured on a 0.5–5 Hz multi-sine at 100 Hz: with 10 µs of stamp jitter the
     RMS error of γ (the second difference) was 1.8·10⁻⁵ rad/s² by the spline, 2.0·10⁻²
     by PCHIP and 3.6·10⁻² by linear interpolation; with two missing samples bridged every
     5 s it was 0.11, 1.9 and 7.3 rad/s². On quantised (2¹⁸ counts) positions all three
     were within 1 % of each other (the quantisation dominates), so the spline's overshoot
     did not show. ``method="pchip"`` and ``"linear"`` remain available.
   - torques as held (zero-order hold): each grid time takes the raw torque in force
     there, with each raw sample's onset rounded to the nearest grid time, i.e. the last
     raw sample stamped at or before ``t_grid + Tp/2``. So stamp jitter below Tp/2 never
     moves a torque by a sample (taken literally, "in force at t_grid" would pick the
     previous torque whenever a stamp jitters late), and a torque is never interpolated
     between two commands.

The jitter reported is ``dt − Tp`` over the raw steps inside the episodes: its standard
deviation and its largest magnitude, in µs. A grid step more than 1 % coarser than the
log's mean step is refused: decimating by picking samples aliases positions and drops
torques (filter first, :mod:`robodyn.signals.filtering`, then decimate); a step below half the
mean step is allowed with a warning (it invents samples between the measured ones).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from ..checks import check_real
from ..errors import DataError, SettingsError
from ..io.meta import clean_source

__all__ = ["Episode", "Resampled", "clean_times", "split_episodes", "resample", "jitter_us",
           "GAP_STEPS", "MIN_EPISODE_SAMPLES", "METHODS", "COARSE_TOLERANCE"]

#: Default largest step bridged, in median raw steps (3.5: two missing samples bridged).
GAP_STEPS = 3.5
#: Episodes with fewer samples are dropped (a 4th-order filter needs about 27 to settle).
MIN_EPISODE_SAMPLES = 10
#: Interpolation of positions.
METHODS = ("cubic", "pchip", "linear")
#: Raw samples per interpolation block, and the samples either side each block also uses.
BLOCK, OVERLAP = 65536, 40
#: A grid step this much (relative) above the log's mean step is refused as coarser.
COARSE_TOLERANCE = 0.01


@dataclass(frozen=True)
class Episode:
    """One uninterrupted stretch of a log: t (N,) s, q (N, n) rad, tau (N, n) N·m, and the
    measured velocity qd (N, n) rad/s or None.

    ``start`` and ``stop`` are the raw sample indices ``[start, stop)`` it came from.
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    start: int
    stop: int
    qd: np.ndarray | None = None


@dataclass(frozen=True)
class Resampled:
    """The result of :func:`resample`: uniform episodes and what was found on the way.

    Attributes
    ----------
    episodes : list of Episode
        On grids ``t_first + k·Tp``.
    Tp : float
        Grid step, s.
    info : dict
        JSON-ready: ``Tp``, ``method``, ``mean_step``, ``median_step`` (s), ``jitter_std_us``,
        ``jitter_max_us``, ``max_gap`` (s), ``gaps`` (count split at), ``duplicates``,
        ``dropped_episodes``.
    warnings : list of str
        For the user (a grid finer than the log, dropped episodes).
    """

    episodes: list[Episode]
    Tp: float
    info: dict[str, Any]
    warnings: list[str] = field(default_factory=list)


def clean_times(t: np.ndarray, q: np.ndarray, tau: np.ndarray, *, source: str, also: tuple = ()
                ) -> tuple[np.ndarray, ...]:
    """Drop repeated stamps (keeping the last of each run) and refuse stamps that go back.

    Returns
    -------
    t, q, tau : ndarray
        Strictly increasing `t`, (M,), and the rows kept.
    duplicates : int
        Rows dropped.
    *also : ndarray or None
        The rows kept of each array of `also` (rows as `t`; None stays None), last.

    Raises
    ------
    DataError
        At the first stamp earlier than the one before it (index and both values named).
    """
    dt = np.diff(t)
    back = np.flatnonzero(dt < 0)
    if back.size:
        k = int(back[0]) + 1
        raise DataError(f"{clean_source(source)}: time goes back at sample {k} (t = {t[k - 1]:.9g} s "
                        f"then {t[k]:.9g} s, from the log's start; {back.size} such steps), further back than "
                        "rows written out of order (sorted where each step back is short): a clock "
                        "that was reset; fix: split the log where the clock was reset (train takes the parts as "
                        "runs: --data part1.csv part2.csv)")
    repeated = np.flatnonzero(dt == 0)
    if not repeated.size:
        return (t, q, tau, 0, *also)
    keep = np.ones(len(t), dtype=bool)
    keep[repeated] = False  # the earlier of each equal pair: the last of a run stays
    return (t[keep], q[keep], tau[keep], int(repeated.size), *(None if v is None else v[keep] for v in also))


def split_episodes(t: np.ndarray, max_gap: float) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges between steps longer than `max_gap` s."""
    cuts = np.flatnonzero(np.diff(t) > max_gap) + 1
    bounds = [0, *cuts.tolist(), len(t)]
    return list(zip(bounds[:-1], bounds[1:]))


def jitter_us(t: np.ndarray, ranges: list[tuple[int, int]], Tp: float) -> tuple[float, float, float]:
    """Std and largest |dt − Tp| in µs over the steps inside `ranges`, and their mean step (s)."""
    steps = [np.diff(t[a:b]) for a, b in ranges if b - a > 1]
    dt = np.concatenate(steps) if steps else np.empty(0)
    if not dt.size:
        return 0.0, 0.0, float("nan")
    dev = dt - Tp
    return float(np.std(dev) * 1e6), float(np.max(np.abs(dev)) * 1e6), float(np.mean(dt))


def _interpolate(t: np.ndarray, q: np.ndarray, grid: np.ndarray, method: str) -> np.ndarray:
    """q (N, n) at the grid times, in blocks of :data:`BLOCK` raw samples.

    Each block's interpolant is built on the block and :data:`OVERLAP` samples either side:
    a cubic spline's dependence on a far sample decays by about 0.27 per knot, so 40 knots
    make the blocks agree with one global spline to rounding (0.27⁴⁰ ≈ 10⁻²³), while the
    coefficients in memory stay 4 × (BLOCK + 80) × n instead of 4 × N × n.
    """
    out = np.empty((len(grid), q.shape[1]))
    if method == "linear" or len(t) < 4:
        for j in range(q.shape[1]):
            out[:, j] = np.interp(grid, t, q[:, j])
        return out
    kind = PchipInterpolator if method == "pchip" else CubicSpline
    edges = np.searchsorted(grid, t[::BLOCK][1:])  # grid indices where each raw block begins
    bounds = [0, *edges.tolist(), len(grid)]
    for b, (g0, g1) in enumerate(zip(bounds[:-1], bounds[1:])):
        if g1 <= g0:
            continue
        lo, hi = max(0, b * BLOCK - OVERLAP), min(len(t), (b + 1) * BLOCK + OVERLAP)
        out[g0:g1] = kind(t[lo:hi], q[lo:hi], axis=0)(grid[g0:g1])
    return out


def _hold(t: np.ndarray, tau: np.ndarray, grid: np.ndarray, Tp: float) -> np.ndarray:
    idx = np.searchsorted(t, grid + 0.5 * Tp, side="right") - 1
    return tau[np.clip(idx, 0, len(t) - 1)]


def resample(t: np.ndarray, q: np.ndarray, tau: np.ndarray, Tp: float, *, max_gap: float | None = None,
             method: str = "cubic", min_samples: int = MIN_EPISODE_SAMPLES,
             source: str = "<array>", qd: np.ndarray | None = None,
             stale: np.ndarray | None = None) -> Resampled:
    """Resample a log onto uniform grids, one per episode (see the module docstring).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time stamps, s (repeats allowed, never decreasing).
    q : ndarray, shape (N, n)
        Joint positions, rad.
    tau : ndarray, shape (N, n)
        Joint torques, N·m.
    Tp : float
        Grid step, s; at most 1 % above the log's mean step.
    max_gap : float, optional
        Longest raw step bridged, s; default 3.5 × the median raw step.
    method : {"cubic", "pchip", "linear"}
        Interpolation of positions.
    min_samples : int
        Episodes with fewer grid samples are dropped (counted in the warnings).
    source : str
        The file, for messages.
    qd : ndarray, shape (N, n), optional
        Measured velocities, rad/s: interpolated as the positions are.
    stale : ndarray, shape (N,) bool, optional
        Rows whose q and qd are not used (a logger's repeated reads,
        :mod:`robodyn.logs.repeats`): the positions are interpolated between the others;
        their stamps still count for the gaps and the jitter, their torques are held.

    Returns
    -------
    Resampled

    Raises
    ------
    SettingsError
        Tp or max_gap not a positive number, an unknown method, Tp coarser than the log.
    DataError
        Time going back; no episode long enough.
    """
    src = clean_source(source)
    check_real(Tp, f"{src}: resample step Tp = {Tp!r} is not a positive number of seconds; "
               "fix: give e.g. 0.01 for 100 Hz", low=0, low_open=True, numpy=True)
    if method not in METHODS:
        raise SettingsError(f"{src}: unknown resampling method {method!r}; fix: use one of "
                            f"{', '.join(METHODS)}")
    t, q, tau, duplicates, qd, stale = clean_times(np.asarray(t, float), q, tau, source=source, also=(qd, stale))
    if len(t) < 2:
        raise DataError(f"{src}: fewer than 2 distinct time stamps; fix: give a longer log")
    median = float(np.median(np.diff(t)))
    gap = _max_gap(max_gap, median, src)
    ranges = split_episodes(t, gap)
    std, largest, mean = jitter_us(t, ranges, Tp)
    if stale is not None and stale.any() and np.count_nonzero(~stale) > 2:  # the logger's own samples decide
        read = t[~stale]
        mean = max(mean, jitter_us(read, split_episodes(read, gap), Tp)[2])
    if Tp > mean * (1 + COARSE_TOLERANCE):
        raise SettingsError(f"{src}: resample step Tp = {Tp:.6g} s is coarser than the log's mean step "
                            f"{mean:.6g} s; fix: resample at Tp <= {mean:.6g} s, and to go coarser "
                            "low-pass filter (robodyn.signals.filtering) and decimate afterwards")
    warnings = []
    if Tp < 0.5 * mean:
        warnings.append(f"{src}: the resample step {Tp:.6g} s is less than half the log's mean step "
                        f"{mean:.6g} s: the samples in between are interpolated, not measured")
    episodes, dropped = _on_grids(t, q, tau, qd, stale, ranges, Tp, method, min_samples)
    if dropped:
        warnings.append(f"{src}: {dropped} episode(s) shorter than {max(3, min_samples)} samples "
                        "between gaps were dropped")
    if not episodes:
        raise DataError(f"{src}: no stretch between gaps longer than {max(3, min_samples)} samples "
                        f"(gaps are steps over {gap:.6g} s); fix: raise max_gap, or give a longer log")
    info = {"Tp": float(Tp), "method": method, "mean_step": mean, "median_step": median,
            "jitter_std_us": std, "jitter_max_us": largest, "max_gap": gap, "gaps": len(ranges) - 1,
            "duplicates": duplicates, "dropped_episodes": dropped}
    return Resampled(episodes=episodes, Tp=float(Tp), info=info, warnings=warnings)


def _on_grids(t: np.ndarray, q: np.ndarray, tau: np.ndarray, qd: np.ndarray | None, stale: np.ndarray | None,
              ranges: list[tuple[int, int]], Tp: float, method: str, min_samples: int) -> tuple[list[Episode], int]:
    """Each stretch between gaps (``ranges`` of samples) on a grid of step Tp from its first
    stamp: q (and q̇) interpolated past the stale rows, τ held; and how many were too short."""
    episodes, dropped = [], 0
    for a, b in ranges:
        span = t[b - 1] - t[a]
        count = int(np.floor(span / Tp + 1e-9)) + 1
        if count < max(3, min_samples):
            dropped += 1
            continue
        grid = t[a] + np.arange(count) * Tp
        ok = slice(a, b) if stale is None else a + np.flatnonzero(~stale[a:b])
        episodes.append(Episode(t=grid, q=_interpolate(t[ok], q[ok], grid, method),
                                tau=_hold(t[a:b], tau[a:b], grid, Tp), start=a, stop=b,
                                qd=None if qd is None else _interpolate(t[ok], qd[ok], grid, method)))
    return episodes, dropped


def _max_gap(max_gap: float | None, median: float, src: str) -> float:
    if max_gap is None:
        return GAP_STEPS * median
    check_real(max_gap, f"{src}: max_gap = {max_gap!r} is not a positive number of seconds; fix: "
               "give the longest step to bridge, e.g. 0.05 (inf: never split)", low=0, low_open=True,
               finite=False, numpy=True)
    return float(max_gap)
