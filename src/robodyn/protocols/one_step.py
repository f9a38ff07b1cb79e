"""Per-sample protocols: skill against the naive predictor, and the torque error.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s; Qav in degrees (as reported);
skill dimensionless; torque error in percent.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..data import Dataset
from ..discretisation import check_discretisation, torque_input, velocity
from ..errors import SettingsError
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
                 chunk: int = CHUNK, keep_series: bool = False) -> dict[str, Any]:
    """Relative RMS torque error of the model's inverse dynamics along the data, per joint.

    ``τ̂(k) = M(q(k)) γ(k) + bias(q(k), q̇(k))`` for k = 1 … N−2 (or the model's own
    ``predict_torque(dataset)`` where it has one and no discretisation is forced), with γ(k) the central
    second difference and q̇(k), τ(k) as the model's discretisation has them
    (:mod:`robodyn.discretisation`): "paper" the backward difference and τ(k), "zoh" the
    central difference and (τ(k−1) + τ(k))/2.

    Parameters
    ----------
    model : identified model
        ``inertia``, ``bias``; its ``discretisation`` attribute ("paper" if absent) is used
        unless ``discretisation`` is given.
    dataset : Dataset
    discretisation : {"paper", "zoh"}, optional
    chunk : int
        Samples per chunk (memory bound).
    keep_series : bool
        Also return ``series``: ``t`` (N−2,) s, ``tau_hat`` and ``tau`` (N−2, n) N·m.

    Returns
    -------
    dict
        ``torque_rel_rms_pct`` [n]: 100·‖τ̂_i − τ_i‖₂ / ‖τ_i‖₂ over the samples, percent
        (inf where τ_i is zero throughout); ``torque_rms_error`` [n], N·m;
        ``discretisation``; ``N`` (samples compared).
    """
    check_compatible(model, dataset)
    d = check_discretisation(getattr(model, "discretisation", "paper") if discretisation is None
                             else discretisation)
    q, Tp = dataset.q, dataset.Tp
    gamma = dataset.gamma()
    qd = velocity(q, Tp, d)
    tau = torque_input(dataset.tau, d)
    q_k = q[1:-1]
    step = max(1, int(chunk))
    with np.errstate(all="ignore"):
        own = getattr(model, "predict_torque", None)
        if own is not None and discretisation is None:
            # a model with a discrete form of its own (the paper's networks) says best what
            # torque it holds responsible: M_NN γ + H_NN(q(k), q(k−1)) as it was trained
            tau_hat = np.asarray(own(dataset), dtype=float)
        else:
            tau_hat = np.empty_like(tau)
            for start in range(0, len(tau), step):
                sl = slice(start, start + step)
                M = np.asarray(model.inertia(q_k[sl]), dtype=float)
                tau_hat[sl] = np.einsum("kij,kj->ki", M, gamma[sl]) + model.bias(q_k[sl], qd[sl])
        error = tau_hat - tau
        rms = np.sqrt(np.mean(error**2, axis=0))
        rel = 100.0 * np.linalg.norm(error, axis=0) / np.linalg.norm(tau, axis=0)
    out: dict[str, Any] = {"torque_rel_rms_pct": rel.tolist(), "torque_rms_error": rms.tolist(),
                           "discretisation": d, "N": int(len(tau)),
                           "units": {"torque_rel_rms_pct": "%", "torque_rms_error": "N·m"}}
    if keep_series:
        out["series"] = {"t": dataset.t[1:-1], "tau_hat": tau_hat, "tau": tau}
    return out
