"""The rigid-body fit's least squares: episodes into chunks, each chunk's R factors, the solve.

Units: those of :mod:`robodyn.models.rigid_body` (q rad, τ N·m or the log's effort units).

The steps :meth:`robodyn.models.rigid_body.RigidBody.fit` takes, in order:

1. :func:`chunk_items`: each episode's rows in chunks of ``chunk_size`` (none straddles a
   seam), the last part of each episode marked held out where the consistent solve chooses
   its prior weight; with candidate effort delays (:mod:`.rigid_body_delay`) each chunk
   carries τ_in(k + L) for every lag.
2. :func:`chunk_factor`: per joint the R factor of ``[Y_b,j  τ_j …]`` of one chunk.
3. :func:`delay_factors`: the lags chosen (or given), and the usual ``[Y_b,j τ_j]`` factors.
4. :func:`weighted_solve`: OLS, or two-step WLS, from the merged factors.

Before them, with ``velocity="auto"``, :func:`choose_velocity` decides whether a measured
velocity is used, and with ``acceleration="auto"``, :func:`choose_acceleration` where γ(k)
comes from.

Memory is bounded: ``chunk_size`` samples of the regressor at a time, each chunk reduced per
joint to the (r+1)-square R factor of ``[Y_b,j  τ_j]`` and merged by QR. These give the
solution, each joint's residual ``‖R_j [π; −1]‖`` exactly (no normal equations), the
condition number and the covariance: ``σ² (YᵀY)⁻¹`` for OLS, ``(Σ_j Y_jᵀY_j / σ_j²)⁻¹`` for
the usual two-step WLS (σ_j² from the OLS residuals of joint j). Both assume uncorrelated
residuals: with ``"zoh"``, white torque noise is averaged over two samples and the
deviations come out low by up to √2.
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any

import numpy as np

from ..errors import DataError, RobodynError, check_choice
from ..parallel import parallel_map, single_threaded_blas
from ..progress import progress_bar
from ..signals.filtering import ACCELERATIONS
from ..signals.velocity import velocity_agrees, velocity_disagreement
from .base import TP_RTOL
from .qr_solve import joint_rss, merge_factors, solve_factors
from .rigid_body_delay import choose_lags, lagged_efforts, select_lags

__all__ = ["ACCELERATION_CHOICES", "MIN_TAIL", "VALIDATION_FRACTION", "VELOCITY_CHOICES", "check_acceleration_choice",
           "check_episodes", "check_velocity_choice", "choose_acceleration", "choose_velocity", "chunk_factor",
           "chunk_items", "delay_factors", "factor_and_solve", "weighted_solve", "without_velocity"]

#: The part of each episode, at its end, that chooses the consistent solve's prior weight
#: (and, with ``acceleration="auto"``, the source of γ).
VALIDATION_FRACTION = 0.2
#: ``acceleration`` of a rigid-body model: a source of γ, or "auto" (:func:`choose_acceleration`).
ACCELERATION_CHOICES = ACCELERATIONS + ("auto",)
#: The fewest samples of an episode's tail that :func:`choose_acceleration` scores.
MIN_TAIL = 50
#: ``velocity`` of a rigid-body model (:func:`choose_velocity`).
VELOCITY_CHOICES = ("measured", "positions", "auto")


def check_velocity_choice(value: object) -> str:
    """``value`` if it is one of :data:`VELOCITY_CHOICES`; else a one-line SettingsError."""
    return check_choice(value, VELOCITY_CHOICES, "velocity",
                        "'measured' (the data's velocity where given), 'positions' (their derivative) or 'auto' "
                        "(the measured one where it is the positions' derivative)")


def without_velocity(dataset: Any) -> Any:
    """``dataset`` without its measured velocity (the same one if it has none)."""
    return dataset if dataset.qd is None else dataclasses.replace(dataset, qd=None)


def choose_velocity(model: Any, episodes: list[Any]) -> tuple[str, dict[str, list] | None, list[Any]]:
    """The velocity a fit uses ("measured" or "positions"), the comparison behind an "auto"
    choice (None otherwise) and the episodes as the fit takes them (without ``qd`` for "positions").

    "auto" compares the measured velocity with the positions' derivative
    (:func:`robodyn.signals.velocity.velocity_disagreement`, through the model's filter) and
    keeps it where it agrees (:func:`~robodyn.signals.velocity.velocity_agrees`)."""
    if model.velocity == "positions":
        return "positions", None, [without_velocity(e) for e in episodes]
    if model.velocity == "measured" or all(e.qd is None for e in episodes):
        return "measured", None, episodes
    share, lag = velocity_disagreement(episodes, model.filter)
    check = {"disagreement": [None if not np.isfinite(x) else float(x) for x in share], "lag_s": lag.tolist()}
    if velocity_agrees(share):
        return "measured", check, episodes
    return "positions", check, [without_velocity(e) for e in episodes]


def check_acceleration_choice(value: object) -> str:
    """``value`` if it is one of :data:`ACCELERATION_CHOICES`; else a one-line SettingsError."""
    return check_choice(value, ACCELERATION_CHOICES, "acceleration",
                        "'position' (the second difference of q), 'velocity' (the difference of a measured q̇) "
                        "or 'auto' (whichever predicts the data's last part better)")


def choose_acceleration(model: Any, episodes: list[Any]) -> tuple[str, dict[str, float]]:
    """The source of γ(k) for ``acceleration="auto"``, and each source's score.

    Without a measured velocity in any episode: ``"position"`` (no extra fit). Else the model
    is fitted with each source on the first 80 % of every episode and scored on the rest: the
    mean over the fitted joints of the relative RMS error of its torque for the log against
    the (filtered) torque input, ``‖τ̂ − τ‖ / ‖τ‖``; the lower wins, "position" on a tie or
    where no episode has a tail of :data:`MIN_TAIL` samples. The trial fits' warnings are not
    shown (the final fit gives its own). A source whose trial fit fails scores inf.
    """
    if all(e.qd is None for e in episodes):
        return "position", {}
    heads, tails = [], []
    for e in episodes:
        cut = e.N - int(round(VALIDATION_FRACTION * e.N))
        if e.N - cut >= MIN_TAIL:
            heads.append(e.slice(0, cut))
            tails.append(e.slice(cut, e.N))
    if not tails:
        return "position", {}
    fitted = np.asarray(episodes[0].effort_joints, dtype=int)
    scores: dict[str, float] = {}
    for source in ACCELERATIONS:
        # the velocity is decided (the episodes carry it or not): the trials use what they are given
        trial = type(model)(**{**model.get_params(deep=False), "acceleration": source, "velocity": "measured",
                               "progress": False})
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                trial.fit(heads if len(heads) > 1 else heads[0])
                tau_hat = np.concatenate([trial.predict_torque(e) for e in tails])
                tau = np.concatenate([trial.torque_input(e) for e in tails])
        except RobodynError:
            scores[source] = float("inf")
            continue
        error = np.linalg.norm(tau_hat - tau, axis=0) / np.maximum(np.linalg.norm(tau, axis=0), 1e-300)
        scores[source] = float(np.mean(error[fitted]))
    return min(ACCELERATIONS, key=lambda s: (scores[s], ACCELERATIONS.index(s))), scores


def check_episodes(episodes: list[Any], robot: Any) -> None:
    """DataError unless every episode has the robot's n joints and episode 0's Tp."""
    Tp, n = episodes[0].Tp, robot.n
    for i, episode in enumerate(episodes):
        label = "the data" if len(episodes) == 1 else f"episode {i} of the data"
        if episode.n != n:
            raise DataError(f"<data>: {label} have {episode.n} joints but the robot {robot.name} has "
                            f"{n}; fix: pass data of this robot, or its robot=")
        if abs(episode.Tp - Tp) > TP_RTOL * Tp:
            raise DataError(f"<data>: {label} have Tp = {episode.Tp:g} s but episode 0 has {Tp:g} s; "
                            "fix: resample the episodes to one Tp")


def chunk_items(model: Any, episodes: list[Any], Tp: float, hold: bool,
                lags: np.ndarray) -> tuple[list[tuple[np.ndarray, ...]], list[bool]]:
    """The fit's chunks and whether each is held out (the last :data:`VALIDATION_FRACTION` of
    each episode, where ``hold``).

    A chunk is ``(q, τ)`` of samples k−1 … k+1 (no filter, no measured q̇: its signals are
    formed in it), or the slice of the episode's signals ``(q, q̇, γ, τ_in, coulomb, offset)``;
    with more than one lag, τ_in runs on by the longest lag (the chunk's lag columns are formed
    in it, :func:`chunk_factor`: memory stays a chunk's) and a seventh entry marks the rows
    whose every lag lies inside the episode.
    """
    step, search = int(model.chunk_size), len(lags) > 1
    items: list[tuple[np.ndarray, ...]] = []
    held: list[bool] = []
    for episode in episodes:
        rows = episode.N - 2
        cut = rows - int(round(VALIDATION_FRACTION * rows)) if hold else rows
        signals = None if model._raw() and episode.qd is None and not search else model._episode(episode, Tp)
        longest = int(lags[-1])
        for lo, hi in ((0, cut), (cut, rows)):
            for a in range(lo, hi, step):
                b = min(a + step, hi)
                if signals is None:  # the samples k−1 … k+1 of each chunk; the signals are formed in it
                    items.append((episode.q[a:b + 2], episode.tau[a:b + 2]))
                elif search:  # τ_in on to k + L_max, and the rows whose every lag is inside the episode
                    items.append(tuple(None if x is None else x[a:b] for x in signals[:3]) + (signals[3][a:b + longest],)
                                 + tuple(None if x is None else x[a:b] for x in signals[4:6])
                                 + (np.arange(a, b) + longest < rows,))
                else:
                    items.append(tuple(None if x is None else x[a:b] for x in signals))
                held.append(lo > 0)
    return items, held


def chunk_factor(model: Any, pin_model: Any, item: tuple[np.ndarray, ...], Tp: float, cols: list[int],
                 fitted: np.ndarray, lags: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per joint the R factor of one chunk's ``[Y_b,j  τ_j …]`` (n, r+w, r+w), w τ columns (one,
    or one per lag), and the rows each joint kept (n,): not below ``min_speed``, a fitted
    joint, every lag inside the episode."""
    n, r = len(fitted), len(cols)
    qk, qd, gamma, tau_in, coulomb, offset = (model._chunk(*item, Tp) if len(item) == 2 else item)[:6]
    Y = model._regress(pin_model, pin_model.createData(), np.ascontiguousarray(qk), qd, gamma, coulomb, offset)
    used = (np.abs(qd) >= model.min_speed) & fitted  # (c, n): the rows each joint's equations keep
    if len(item) == 7:  # with candidate lags: τ_in(k + L) per lag, the rows whose every lag is inside the episode
        tau_in = lagged_efforts(tau_in, lags)[0][:len(qk)]
        used &= item[6][:, None]
    width = tau_in.shape[2] if tau_in.ndim == 3 else 1
    A = np.zeros((n, max(len(qk), r + width), r + width))
    for j in range(n):
        A[j, :len(qk), :r] = Y[:, j, cols]
        A[j, :len(qk), r:] = tau_in[:, j].reshape(len(qk), width)
        A[j, :len(qk)][~used[:, j]] = 0.0
    del Y  # before the QR copies A: the peak is two chunk-sized arrays, not three
    return np.linalg.qr(A, mode="r"), used.sum(axis=0)


def delay_factors(parts: tuple[Any, Any], r: int, fitted: np.ndarray, rcond: float | None,
                  choice: np.ndarray | None) -> tuple[tuple[Any, Any], np.ndarray]:
    """The train and held-out (R factors, counts) of the chosen lags (``choice``: each joint's
    index into the candidates, None: chosen here by :func:`~.rigid_body_delay.choose_lags`) and the choice."""
    present = [p for p in parts if p is not None]
    if choice is None:
        total = int(sum(p[1].sum() for p in present))
        ext = merge_factors(present)[0]
        choice = choose_lags(ext, r, lambda Rs: solve_factors(Rs, fitted.astype(float), rcond, total)[0], fitted)
    selected = tuple(None if p is None else (select_lags(p[0], r, choice), p[1]) for p in parts)
    return selected, choice


def factor_and_solve(model: Any, pin_model: Any, items: list, held: list[bool], Tp: float, cols: list[int],
                     fitted: np.ndarray, given: np.ndarray, lags: np.ndarray, choice: np.ndarray | None):
    """Steps 2–4 of the module for the chunks ``items`` (``held``: held out), in ``model.n_jobs``
    workers with one BLAS thread each (the same sums for any number of workers).

    Returns
    -------
    Rj, counts : ndarray (n, r+1, r+1), (n,)
        The merged factors of the chosen lags and each joint's rows.
    parts : dict
        ``"all"``, ``"train"``, ``"held_out"`` factors (the last two None where nothing is held out).
    choice : ndarray (n,) of int
        Each joint's lag, an index into ``lags``.
    solution : dict
        :func:`weighted_solve`'s.
    """
    r = len(cols)
    quiet = None if model.progress is None else not model.progress
    with single_threaded_blas(), progress_bar(total=len(items), desc=model.kind, unit="chunk",
                                              leave=False, disable=quiet) as bar:
        factors = parallel_map(lambda item: chunk_factor(model, pin_model, item, Tp, cols, fitted, lags), items,
                               n_jobs=model.n_jobs, poll=lambda k: bar.update(k - bar.n))
        train = merge_factors([f for f, h in zip(factors, held) if not h])
        held_out = merge_factors([f for f, h in zip(factors, held) if h])
        for part in (train, held_out) if model.effort_scale is not None else ():
            if part is not None:  # τ = s_j · effort: the R factor's τ columns scale
                part[0][:, :, r:] *= given[:, None, None]
        if len(lags) > 1:  # each joint's lag, then the usual [Y_j τ_j] factors of the chosen ones
            (train, held_out), choice = delay_factors((train, held_out), r, fitted, model.rcond, choice)
        Rj, counts = merge_factors([x for x in (train, held_out) if x is not None])
        parts = {"all": Rj, "train": None if held_out is None else train[0],
                 "held_out": None if held_out is None else held_out[0]}
        return Rj, counts, parts, choice, weighted_solve(Rj, counts, fitted, model.weighting, model.rcond)


def weighted_solve(Rj: np.ndarray, counts: np.ndarray, fitted: np.ndarray, weighting: str,
                   rcond: float | None) -> dict[str, Any]:
    """OLS (``weighting="ols"``) or two-step WLS from the merged factors (n, r+1, r+1).

    Returns
    -------
    dict
        ``pi`` (r,), ``cov`` (r, r), ``rank``, ``null`` (r,), ``R`` (r, r), ``rss`` (n,),
        ``sigma2`` (n,) the OLS σ_j², ``weights`` (n,), ``singular`` (r,) of R.
    """
    r = Rj.shape[1] - 1
    total = int(counts.sum())
    pi, cov, rank, null, R = solve_factors(Rj, fitted.astype(float), rcond, total)
    if rank == 0:
        raise DataError("<data>: the data excite none of the robot's base parameters (no motion, "
                        "no torque); fix: record a moving trajectory")
    rss = joint_rss(Rj, pi)
    floor = (np.finfo(float).eps * np.linalg.norm(Rj[:, :, r], axis=1)) ** 2 + 1e-300
    sigma2 = np.maximum(rss / np.maximum(counts - rank / max(fitted.sum(), 1), 1.0), floor)
    weights = fitted / sigma2 if weighting == "wls" else fitted.astype(float)
    if weighting == "wls":
        pi, cov, rank, null, R = solve_factors(Rj, weights, rcond, total)
        rss = joint_rss(Rj, pi)
    else:
        cov = cov * (rss.sum() / max(total - rank, 1))
    return {"pi": pi, "cov": cov, "rank": rank, "null": null, "R": R, "rss": rss, "sigma2": sigma2,
            "weights": weights, "singular": np.linalg.svd(R, compute_uv=False)}
