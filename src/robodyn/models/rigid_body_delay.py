"""The recorded effort's delay behind the motion: a whole-sample lag per joint, identified in the fit.

Units: lags in samples of the model's grid (Tp), delays in s; τ in the log's effort units.

On a real log the effort is often not simultaneous with the positions beside it: a torque
sensor's filter, a drive's current loop or a bus between them delay it. On the Panda log of
``docs/real_robots.md`` the rigid-body model's torque of joint 7 leads the recorded effort by
about 32 ms (a fit with the delay: held-out error 20.9 → 15.1 %). The model of the log is

    effort_j(k) = g_j · τ_j(k − L_j),   L_j ≥ 0 whole samples,

τ the physical torque of the motion at sample k (``inverse_dynamics``, ``inertia``, ``bias``
stay physical: a controller wants them without the sensor's delay). ``predict_torque`` gives
the effort as the log records it (delayed: its first L_j samples of an episode hold τ̂ of the
first sample); a model fed a log's efforts (``predict``) reads them advanced by L_j (the last
L_j samples hold the last effort).

Identification (``effort_delay="auto"``). The candidate lags are 0, s, 2s, … up to
:data:`MAX_DELAY` (s whole samples, at most :data:`MAX_CANDIDATES` candidates). Each chunk's
R factor is that of ``[Y_j  τ_j(k + L) for every candidate L]`` (one QR with a column per
candidate; rows whose k + L_max lies past the episode's end are left out for every lag), from
which the usual ``[Y_j τ_j(k + L)]`` factor of any one lag follows exactly
(:func:`select_lags`). From the least-squares parameters with every lag 0, each joint's
residual at every candidate is a closed form (:func:`lag_rss`); a joint keeps the lag of its
least residual if it lowers the residual sum of squares by at least :data:`MIN_GAIN` of the
lag-0 one, else 0 (a lag that explains nothing is not kept); the parameters are refitted with
the chosen lags and the choice made again, until it stands. Only delays (L ≥ 0) are searched:
an effort that leads the motion it causes is not a sensor's artefact.
Given delays (a tuple, s per joint) are rounded to whole samples and used as they are.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..errors import SettingsError

__all__ = ["DELAY_CHOICES", "MAX_CANDIDATES", "MAX_DELAY", "MIN_GAIN", "advanced", "advanced_dataset", "candidate_lags",
           "check_effort_delay", "choose_lags", "delayed", "lag_rss", "lagged_efforts", "select_lags"]

#: ``effort_delay`` as a name: no delay, or identified (a tuple of s per joint is the third form).
DELAY_CHOICES = ("none", "auto")
#: The longest delay searched, s (sensor filters and buses are milliseconds to tens of ms).
MAX_DELAY = 0.08
#: At most this many candidate lags (the step grows on a dense grid: 4 ms at 1 kHz).
MAX_CANDIDATES = 21
#: A lag is kept if it lowers its joint's residual sum of squares by this share at least.
MIN_GAIN = 0.05
#: Rounds of choosing the lags and refitting (the choice stands after one or two on real logs).
ROUNDS = 4


def check_effort_delay(value: object) -> object:
    """``value`` (a sequence as a tuple) if it is ``"none"``, ``"auto"`` or delays ≥ 0 (s);
    else a one-line SettingsError."""
    if isinstance(value, str) and value in DELAY_CHOICES:
        return value
    if isinstance(value, (list, np.ndarray)):
        value = tuple(np.ravel(value).tolist())
    if isinstance(value, tuple) and value and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0 <= v <= 1.0
            for v in value):
        return value
    raise SettingsError(f"<settings>: effort_delay must be 'none', 'auto' or delays in s (0 to 1) per joint, "
                        f"got {str(value)[:60]}; fix: 'auto' identifies them from the data")


def candidate_lags(setting: object, Tp: float, n: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The lags the fit's factors carry, (nL,) whole samples ascending, and for given delays
    the index of each joint's lag among them ((n,) int), None where they are to be chosen.

    ``"none"``: (0,); ``"auto"``: 0, s, 2s, … ≤ :data:`MAX_DELAY`/Tp; a tuple: one delay for
    every joint or one per joint, rounded to whole samples."""
    if isinstance(setting, str) and setting == "none":
        return np.zeros(1, dtype=int), np.zeros(n, dtype=int)
    if isinstance(setting, str) and setting == "auto":
        longest = int(math.floor(MAX_DELAY / Tp + 1e-9))
        step = max(1, math.ceil(longest / (MAX_CANDIDATES - 1)))
        return np.arange(0, longest + 1, step), None
    delays = np.asarray(setting, dtype=float)
    if delays.size not in (1, n):
        raise SettingsError(f"<settings>: effort_delay has {delays.size} delays for {n} joints; "
                            "fix: give one delay, s, or one per joint")
    lags = np.rint(np.broadcast_to(delays, (n,)) / Tp).astype(int)
    unique = np.unique(np.append(lags, 0))
    return unique, np.searchsorted(unique, lags)


def lagged_efforts(tau_in: np.ndarray, lags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """τ_in(k + L) for every lag, (N, n, nL), and the rows k where every lag stays inside the
    episode, (N,) bool (the others hold 0 and are left out of the fit)."""
    N = len(tau_in)
    out = np.zeros(tau_in.shape + (len(lags),))
    for i, L in enumerate(lags):
        out[: max(N - L, 0), :, i] = tau_in[L:]
    valid = np.arange(N) + int(lags[-1]) < N
    return out, valid


def select_lags(R: np.ndarray, r: int, choice: np.ndarray) -> np.ndarray:
    """The R factors (n, r+1, r+1) of ``[Y_j  τ_j(k + L_choice[j])]`` from those of ``[Y_j  τ_j(k + L) …]``
    (n, r+nL, r+nL), exactly: the same Gram matrix."""
    n = R.shape[0]
    out = np.zeros((n, r + 1, r + 1))
    rows = np.arange(n)
    out[:, :r, :r] = R[:, :r, :r]
    column = R[rows, :, r + choice]  # (n, r+nL): the chosen lag's column
    out[:, :r, r] = column[:, :r]
    out[:, r, r] = np.linalg.norm(column[:, r:], axis=1)
    return out


def lag_rss(R: np.ndarray, r: int, pi: np.ndarray) -> np.ndarray:
    """‖Y_j π − τ_j(k + L)‖² per joint and lag, (n, nL), from the factors of :func:`select_lags`'s input."""
    fit = R[:, :r, :r] @ pi  # (n, r)
    return (np.sum((fit[:, :, None] - R[:, :r, r:]) ** 2, axis=1)
            + np.sum(R[:, r:, r:] ** 2, axis=1))


def choose_lags(R: np.ndarray, r: int, solve: Any, fitted: np.ndarray) -> np.ndarray:
    """Each joint's lag (index into the candidates, (n,) int) by the rule of the module.

    ``solve(R_selected)`` is the least-squares π (r,) of selected factors; ``fitted`` (n,) bool
    the joints whose efforts are fitted (the others keep lag 0)."""
    choice = np.zeros(R.shape[0], dtype=int)
    for _ in range(ROUNDS):
        rss = lag_rss(R, r, solve(select_lags(R, r, choice)))
        best = np.argmin(rss, axis=1)
        keep = fitted & (rss[np.arange(len(best)), best] <= (1.0 - MIN_GAIN) * rss[:, 0])
        new = np.where(keep, best, 0)
        if np.array_equal(new, choice):
            break
        choice = new
    return choice


def _shifted(tau: np.ndarray, lags: np.ndarray, later: bool) -> np.ndarray:
    """``tau`` (N, n) shifted by ``lags`` (n,) samples per joint, later or earlier, its ends held."""
    if not np.any(lags):
        return tau
    out = np.array(tau, dtype=float, copy=True)
    for j, L in enumerate(lags):
        if L > 0 and later:
            out[L:, j], out[:L, j] = tau[:-L, j], tau[0, j]
        elif L > 0:
            out[:-L, j], out[-L:, j] = tau[L:, j], tau[-1, j]
    return out


def delayed(tau: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """``tau`` (N, n) delayed by ``lags`` (n,) samples per joint: out(k) = tau(k − L), the first L rows tau(0)."""
    return _shifted(tau, lags, later=True)


def advanced(tau: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """``tau`` (N, n) advanced by ``lags`` (n,) samples per joint: out(k) = tau(k + L), the last L rows tau(N−1)."""
    return _shifted(tau, lags, later=False)


def advanced_dataset(dataset: Any, lags: np.ndarray) -> Any:
    """``dataset`` (one episode) with its efforts advanced by ``lags`` (the same one if all are 0)."""
    if not np.any(lags):
        return dataset
    return dataclasses.replace(dataset, tau=advanced(dataset.tau, lags))
