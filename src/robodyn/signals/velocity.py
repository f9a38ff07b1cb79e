"""Whether a log's measured velocity is the derivative of its positions.

Units: q in rad (m for a prismatic joint), q̇ in rad/s, Tp and lags in s; the disagreement is
dimensionless.

A logger's velocity can come from a sensor, from the drive's own estimate, or through a filter
that delays it. The TIAGo log of ``docs/real_robots.md`` records a velocity that lags its
positions by 140–190 ms and differs from their derivative by 13–20 % of its RMS; the Panda's
lags by 5 ms and differs by 1 %. A rigid-body model whose q̇ and friction columns come from a
delayed velocity fits worse than one that differentiates the positions (the TIAGo's arm_1,
held out: 37.4 % with its velocity, 33.6 % without).

:func:`velocity_disagreement` compares, per joint, the measured velocity with the central
difference of the positions, both through one zero-phase low-pass, over the samples away from
each episode's edges: ``‖v − dq/dt‖ / ‖dq/dt‖``, and the lag at which ``v(k + L)`` matches
``dq/dt(k)`` best (0 … :data:`MAX_LAG`), which names the likely cause. With
``velocity="auto"`` (the real-log recipe) a rigid-body fit uses the measured velocity only
where the median disagreement over the moving joints is at most :data:`MAX_DISAGREEMENT`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..data import Dataset
from .filtering import FilterSettings, default_cutoff, smooth

__all__ = ["MAX_DISAGREEMENT", "MAX_LAG", "MAX_LAGS", "MIN_SPEED", "velocity_agrees", "velocity_disagreement"]

#: A measured velocity is the positions' derivative where it differs from it by at most this share.
MAX_DISAGREEMENT = 0.05
#: The longest lag searched, s, in at most MAX_LAGS + 1 steps (1 ms apart at 1 kHz, 2 ms at 2 kHz…).
MAX_LAG = 0.3
MAX_LAGS = 300
#: A joint whose positions' derivative has a smaller RMS (rad/s) does not move: not compared.
MIN_SPEED = 1e-3


def velocity_disagreement(episodes: Sequence[Dataset],
                          settings: FilterSettings | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per joint: ``‖v − dq/dt‖ / ‖dq/dt‖`` (n,) pooled over the episodes with a velocity (NaN
    for a joint that does not move), and the lag of v behind the positions, s (n,).

    Parameters
    ----------
    episodes : sequence of Dataset
        Episodes of one Tp; those without ``qd`` are skipped.
    settings : FilterSettings, optional
        The low-pass both signals go through (a "none" filter or None: a Butterworth at the
        default cut-off, :func:`~robodyn.signals.filtering.default_cutoff`).
    """
    with_velocity = [e for e in episodes if e.qd is not None]
    n, Tp = episodes[0].n, episodes[0].Tp
    if not with_velocity:
        return np.full(n, np.nan), np.zeros(n)
    if settings is None or settings.kind == "none":
        settings = FilterSettings("butterworth", cutoff_hz=default_cutoff(Tp))
    edge = max(1, int(round(1.0 / (settings.resolve(Tp, with_velocity[0].N).cutoff_hz or default_cutoff(Tp)) / Tp)))
    longest = int(round(MAX_LAG / Tp))
    lags = np.arange(0, longest + 1, max(1, math.ceil(longest / MAX_LAGS)))
    diff2, ref2 = np.zeros(n), np.zeros(n)
    lag_sse = np.zeros((len(lags), n))
    for e in with_velocity:
        if e.N <= 2 * edge + longest + 2:
            continue
        dq = np.gradient(smooth(e.q, Tp, settings), Tp, axis=0)
        v = smooth(e.qd, Tp, settings)
        inside = slice(edge, e.N - edge - longest)
        diff2 += np.sum((v[inside] - dq[inside]) ** 2, axis=0)
        ref2 += np.sum(dq[inside] ** 2, axis=0)
        for i, L in enumerate(lags):
            lag_sse[i] += np.sum((v[edge + L:e.N - edge - longest + L] - dq[inside]) ** 2, axis=0)
    count = max(1, sum(max(0, e.N - 2 * edge - longest) for e in with_velocity))
    moving = np.sqrt(ref2 / count) >= MIN_SPEED
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(moving, np.sqrt(diff2 / np.where(ref2 > 0, ref2, 1.0)), np.nan)
    return share, lags[np.argmin(lag_sse, axis=0)] * Tp


def velocity_agrees(share: np.ndarray) -> bool:
    """Whether the median disagreement over the moving joints is at most :data:`MAX_DISAGREEMENT`
    (True where no joint moves: nothing contradicts the velocity)."""
    moving = share[np.isfinite(share)]
    return bool(moving.size == 0 or np.median(moving) <= MAX_DISAGREEMENT)
