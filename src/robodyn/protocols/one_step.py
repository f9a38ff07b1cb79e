"""Per-sample protocols: skill against the naive predictor, and the torque error.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s; Qav in degrees (as reported);
skill dimensionless; torque error in percent.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..data import Dataset
from ..errors import SettingsError, check_fitted
from ..signals.discretisation import check_discretisation, torque_input
from ..signals.filtering import FilterSettings, filtered_signals
from ..signals.friction import friction_torque
from .plant import check_compatible

__all__ = ["skill", "torque_error", "CHUNK"]

#: Samples per chunk where (N, n, n) matrices are formed: memory stays bounded for long data.
CHUNK = 20000


def _per_joint(values: Any, what: str) -> np.ndarray:
    if isinstance(values, dict):
        values = values.get("Qav_deg")
    if values is None:
        raise SettingsError(f"{what} must hold per-joint 'Qav_deg' (a dict from evaluate/quality_indexes "
                            "or a list); fix: pass rd.evaluate(model, data) and its 'naive' entry")
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def skill(scores: Any, naive: Any) -> dict[str, Any]:
    """Per joint Qav / naive Qav (dimensionless; below 1 beats the naive predictor).

    Parameters
    ----------
    scores, naive : dict or sequence
        The model's and the naive predictor's scores: dicts holding ``"Qav_deg"`` (as
        :func:`robodyn.evaluation.evaluate` and ``quality_indexes`` return them, None for
        an overflowed score) or the per-joint Qav lists themselves, degrees.

    Returns
    -------
    dict
        ``{"skill": [n]}``: NaN where a score is missing, inf where the naive Qav is 0.
    """
    ours, floor = _per_joint(scores, "scores"), _per_joint(naive, "naive")
    if ours.shape != floor.shape:
        raise SettingsError(f"scores have {ours.size} joints but naive has {floor.size}")
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = ours / floor
    return {"skill": ratio.tolist(), "definition": "Qav / naive Qav per joint (below 1 beats naive)"}


def torque_error(model: Any, dataset: Dataset, *, discretisation: str | None = None,
                 chunk: int = CHUNK, keep_series: bool = False, robot: Any = None) -> dict[str, Any]:
    """Relative RMS torque error of the model's inverse dynamics along the data, per joint.

    ``τ̂(k) = M(q(k)) γ(k) + bias(q(k), q̇(k))`` for k = 1 … N−2 of each episode (or the
    model's own ``predict_torque(dataset)`` where it has one and no discretisation is
    forced), with γ(k) the central second difference and q̇(k), τ(k) as the model's
    discretisation has them (:mod:`robodyn.signals.discretisation`): "paper" the backward
    difference and τ(k), "zoh" the central difference and (τ(k−1) + τ(k))/2. A model with
    a ``filter`` (:class:`~robodyn.signals.filtering.FilterSettings`) predicts on its filtered
    signals, as it was fitted; its error is reported against the MEASURED torque input
    (unfiltered: a lower cut-off cannot make it look better), and against the filtered
    one beside it, named ``filtered_``. Joints whose torque is not recorded
    (``Dataset.effort_joints``) are not scored: NaN (null in JSON) in every per-joint list,
    and ``recorded`` says which are.

    With ``robot``, the true model goes through the same pipeline as a floor:
    ``M γ + bias`` of the robot on the same signals, its friction F at q̇(k), or,
    for a model with ``coulomb_column="window"``, F's mean over the γ window, and through
    the model's filter (:func:`robodyn.signals.friction.friction_torque`).

    Parameters
    ----------
    model : identified model
        ``inertia``, ``bias``; its ``discretisation`` attribute ("paper" if absent) is used
        unless ``discretisation`` is given.
    dataset : Dataset
        One record or several episodes joined (:func:`robodyn.data.join_episodes`).
    discretisation : {"paper", "zoh"}, optional
    chunk : int
        Samples per chunk (memory bound).
    keep_series : bool
        Also return ``series``: ``t`` (K,) s, ``tau_hat`` and ``tau`` (K, n) N·m.
    robot : Robot, optional
        The true robot (same n), for the floor.

    Returns
    -------
    dict
        ``torque_rel_rms_pct`` [n]: 100·‖τ̂_i − τ_i‖₂ / ‖τ_i‖₂ over the samples, percent,
        τ the measured torque input (inf where τ_i is zero throughout); ``torque_rms_error``
        [n], N·m; with a filter, ``filtered_torque_rel_rms_pct`` and
        ``filtered_torque_rms_error`` against the filtered τ; ``recorded`` [n] (bool);
        ``discretisation``; ``filter`` (its text form); ``N`` (samples compared); with a
        robot, ``oracle_torque_rel_rms_pct`` and ``oracle_torque_rms_error`` [n], the same
        figures of the true model (against the measured torque).
    """
    check_fitted(model)
    check_compatible(model, dataset)
    d = check_discretisation(getattr(model, "discretisation", "paper") if discretisation is None
                             else discretisation)
    flt = getattr(model, "filter", None)
    flt = flt if isinstance(flt, FilterSettings) else FilterSettings()
    episodes = dataset.episodes()
    q_k, qd, gamma, tau = filtered_signals(dataset if len(episodes) == 1 else episodes, flt, d)
    step = max(1, int(chunk))
    with np.errstate(all="ignore"):
        tau_hat = _predicted_torque(model, dataset, discretisation is None, (q_k, qd, gamma), tau, step)
        measured = np.concatenate([torque_input(e.tau, d) for e in episodes]) if flt.kind != "none" else tau
        out: dict[str, Any] = _errors(tau_hat, measured, "")
        if flt.kind != "none":
            out.update(_errors(tau_hat, tau, "filtered_"))
            out["filtered_torque_rms"] = np.sqrt(np.mean(tau**2, axis=0)).tolist()
    recorded = np.zeros(dataset.n, dtype=bool)
    recorded[dataset.effort_joints] = True
    out.update({"discretisation": d, "filter": flt.text(), "N": int(len(tau)), "recorded": recorded.tolist(),
                "torque_rms": np.sqrt(np.mean(measured**2, axis=0)).tolist(),
                "units": {"torque_rel_rms_pct": "%", "torque_rms_error": "N·m", "torque_rms": "N·m"}})
    if robot is not None:
        _oracle_errors(out, model, robot, dataset, episodes, flt, d, step, measured)
    for key, values in out.items():  # a joint without a recorded torque is not scored
        if key.endswith(("torque_rel_rms_pct", "torque_rms_error", "torque_rms")) and not recorded.all():
            out[key] = [v if r else float("nan") for v, r in zip(values, recorded)]
    if keep_series:
        t = np.concatenate([e.t[1:-1] for e in episodes])
        out["series"] = {"t": t, "tau_hat": tau_hat, "tau": measured}
        if flt.kind != "none":
            out["series"]["tau_filtered"] = tau
    return out


def _predicted_torque(model: Any, dataset: Dataset, own_form: bool,
                      signals: tuple[np.ndarray, np.ndarray, np.ndarray], tau: np.ndarray, step: int) -> np.ndarray:
    """τ̂ (K, n) N·m: the model's own ``predict_torque`` (``own_form``, where it has one), else
    ``M(q) γ + bias(q, q̇)`` on the signals (q, q̇, γ), ``step`` samples at a time."""
    q_k, qd, gamma = signals
    own = getattr(model, "predict_torque", None)
    if own is not None and own_form:
        # a model with a discrete form of its own (the paper's networks) says best what
        # torque it holds responsible: M_NN γ + H_NN(q(k), q(k−1)) as it was trained
        return np.asarray(own(dataset), dtype=float)
    tau_hat = np.empty_like(tau)
    for start in range(0, len(tau), step):
        sl = slice(start, start + step)
        M = np.asarray(model.inertia(q_k[sl]), dtype=float)
        tau_hat[sl] = np.einsum("kij,kj->ki", M, gamma[sl]) + model.bias(q_k[sl], qd[sl])
    return tau_hat


def _oracle_errors(out: dict[str, Any], model: Any, robot: Any, dataset: Dataset, episodes: list[Dataset],
                   flt: FilterSettings, d: str, step: int, measured: np.ndarray) -> None:
    """The true robot's torque errors through the same pipeline, as ``oracle_*`` in ``out``."""
    if robot.n != dataset.n:
        raise SettingsError(f"the robot has {robot.n} joints but the data have {dataset.n}; "
                            "fix: pass the robot that recorded the data")
    column = getattr(model, "coulomb_column", "sign")
    with np.errstate(all="ignore"):
        oracle = np.concatenate([_true_torque(robot, e, flt, d, column, step) for e in episodes])
        out.update(_errors(oracle, measured, "oracle_"))
    out["units"].update({"oracle_torque_rel_rms_pct": "%", "oracle_torque_rms_error": "N·m"})


def _errors(tau_hat: np.ndarray, tau: np.ndarray, prefix: str) -> dict[str, list[float]]:
    error = tau_hat - tau
    rms = np.sqrt(np.mean(error**2, axis=0))
    rel = 100.0 * np.linalg.norm(error, axis=0) / np.linalg.norm(tau, axis=0)
    return {f"{prefix}torque_rel_rms_pct": rel.tolist(), f"{prefix}torque_rms_error": rms.tolist()}


def _true_torque(robot: Any, episode: Dataset, flt: FilterSettings, d: str, column: str, step: int) -> np.ndarray:
    """The true robot's torque on one episode's (filtered) signals, (N−2, n) N·m."""
    q_k, qd, gamma, _ = filtered_signals(episode, flt, d)
    out = np.empty_like(q_k)
    for start in range(0, len(q_k), step):
        sl = slice(start, start + step)
        M = np.asarray(robot.inertia(q_k[sl]), dtype=float)
        # the rigid-body part at q̇(k); the friction as the model's columns see it, below
        out[sl] = np.einsum("kij,kj->ki", M, gamma[sl]) + robot.bias(q_k[sl], qd[sl]) - robot.friction(qd[sl])
    return out + friction_torque(robot.friction, qd, gamma, episode.Tp, d, column, flt)
