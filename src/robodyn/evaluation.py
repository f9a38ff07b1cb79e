"""Quality indexes of one-step prediction (paper eqs. 17–19) and the floors beside them.

Units: predictions and data in rad; Qav and Qmax reported in degrees (where a person reads).

Every score is reported beside two floors (READING.md, finding 1):

- naive: ``q(k+1) = 2q(k) − q(k−1)``, i.e. γ = 0; a model that does not beat it has learnt
  nothing usable for one-step prediction;
- oracle: the same one-step formula with the true M and H of the robot that made the data
  (velocity estimated by the backward difference ``(q(k) − q(k−1))/Tp``, as the discrete
  model (1) has it); it shows what the discrete model itself allows (READING.md, finding 4).
"""

from __future__ import annotations

import warnings

import numpy as np

from .data import Dataset
from .errors import SettingsError

__all__ = [
    "quality_indexes",
    "naive_prediction",
    "oracle_prediction",
    "lagged_prediction",
    "robot_from_meta",
    "evaluate",
]


def quality_indexes(q_pred: np.ndarray, q_true: np.ndarray) -> dict:
    """Qav,i = mean_k |e_i(k)| and Qmax,i = max_k |e_i(k)|, e = q_pred − q_true, in degrees.

    Parameters
    ----------
    q_pred, q_true : ndarray, shape (K, n)
        Predicted and measured positions, rad.

    Returns
    -------
    dict
        ``{"Qav_deg": [n], "Qmax_deg": [n]}`` (lists of float).
    """
    q_pred, q_true = np.asarray(q_pred, dtype=float), np.asarray(q_true, dtype=float)
    if q_pred.shape != q_true.shape or q_pred.ndim != 2:
        raise SettingsError(f"q_pred and q_true must be equal (K, n) arrays, got {q_pred.shape} and {q_true.shape}")
    error = np.rad2deg(np.abs(q_pred - q_true))
    return {"Qav_deg": error.mean(axis=0).tolist(), "Qmax_deg": error.max(axis=0).tolist()}


def naive_prediction(dataset: Dataset) -> np.ndarray:
    """``q(k+1) ≈ 2q(k) − q(k−1)`` for k = 1 … N−2, (N−2, n) rad."""
    q = dataset.q
    return 2.0 * q[1:-1] - q[:-2]


def lagged_prediction(dataset: Dataset) -> np.ndarray:
    """``q(k−1)`` offered as a prediction of ``q(k+1)``, (N−2, n) rad.

    Not a predictor: the two-sample misalignment that reproduces the paper's IIM rows of
    Table 2 (READING.md, finding 2). Kept so the report can compute that claim.
    """
    return dataset.q[:-2]


def oracle_gamma(dataset: Dataset, robot) -> np.ndarray:
    """γ(k) by the true robot's forward dynamics at q(k), backward-difference q̇, τ(k)."""
    q, tau = dataset.q, dataset.tau
    if robot.n != dataset.n:
        raise SettingsError(f"the robot has {robot.n} joints but the data have {dataset.n}")
    qd = (q[1:-1] - q[:-2]) / dataset.Tp
    return np.asarray(robot.forward_dynamics(q[1:-1], qd, tau[1:-1]))


def oracle_prediction(dataset: Dataset, robot) -> np.ndarray:
    """One-step prediction (7) with the true M and H of ``robot``, (N−2, n) rad."""
    q = dataset.q
    return dataset.Tp**2 * oracle_gamma(dataset, robot) + 2.0 * q[1:-1] - q[:-2]


def robot_from_meta(meta: dict):
    """The robot that made a dataset, rebuilt from its ``meta["robot"]``, or None.

    Real logs (no robot in the metadata) and robots robodyn cannot rebuild give None.
    """
    from . import robots

    description = meta.get("robot") if isinstance(meta, dict) else None
    if not isinstance(description, dict) or "name" not in description:
        return None
    try:
        return robots.get(**description)
    except (ValueError, TypeError, KeyError, OSError):
        return None


def evaluate(model, dataset: Dataset, *, robot=None) -> dict:
    """One-step Qav/Qmax of ``model`` on ``dataset``, beside the naive and oracle floors.

    Parameters
    ----------
    model : NIIM or IIM (fitted)
    dataset : Dataset
    robot : Robot, optional
        The true robot for the oracle floor; default rebuilt from ``dataset.meta``. Where
        none is known, ``"oracle"`` is absent from the result.

    Returns
    -------
    dict
        ``Qav_deg``, ``Qmax_deg`` (lists, n); ``naive`` and, where known, ``oracle`` in the
        same shape; ``target_error``: RMS and max of the network's own output error (τ in
        N·m for NIIM, γ in rad/s² for IIM); ``condition_number``: max and median of the
        identified matrix's condition number along the data; ``protocol``, ``N``.
    """
    q_true = dataset.q[2:]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        q_pred = model.predict(dataset)
    singular_warnings = [str(w.message) for w in caught]
    result = quality_indexes(q_pred, q_true)
    result["naive"] = quality_indexes(naive_prediction(dataset), q_true)
    if robot is None:
        robot = robot_from_meta(dataset.meta)
    if robot is not None:
        result["oracle"] = quality_indexes(oracle_prediction(dataset, robot), q_true)
    target_error = model.predict_target(dataset) - model.true_target(dataset)
    result["target_error"] = {
        "quantity": model.target_name,
        "unit": model.target_unit,
        "rms": np.sqrt(np.mean(target_error**2, axis=0)).tolist(),
        "max": np.abs(target_error).max(axis=0).tolist(),
    }
    cond = model.condition_number(dataset.q[1:-1])
    result["condition_number"] = {"max": float(np.max(cond)), "median": float(np.median(cond))}
    result["warnings"] = singular_warnings
    result["protocol"] = "one-step: q(k+1) predicted from measured q(k), q(k-1), tau(k), k = 1..N-2"
    result["N"] = int(len(q_true))
    result["model"] = model.kind
    beats = np.asarray(result["Qav_deg"]) < np.asarray(result["naive"]["Qav_deg"])
    result["beats_naive_Qav"] = beats.tolist()
    return result
