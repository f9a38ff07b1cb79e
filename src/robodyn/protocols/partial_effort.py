"""One-step prediction where efforts are recorded on some joints only.

Units: q rad, q̇ rad/s, γ rad/s², τ N·m, Tp s.

A record whose efforts are recorded on the joints E only (``Dataset.effort_joints``; the
others, U, hold τ = 0.0) cannot drive the whole one-step prediction: zero torque on U is no
input. The rows E of the dynamics still hold, given the motion of U:

    M_EE(q) γ_E = τ_E − h_E(q, q̇) − M_EU(q) γ_U,

with γ_U taken from the past: γ_U(k−1) = (q_U(k) − 2 q_U(k−1) + q_U(k−2)) / Tp², the
previous sample's second difference (0 at each episode's first row, which has no past), so
that no future sample of any joint enters the prediction of q(k+1). q̇(k) is the model's
discretisation's velocity (:mod:`robodyn.signals.discretisation`: backward for "paper"; for "zoh"
the backward difference plus Tp/2 γ, iterated as :func:`~robodyn.signals.discretisation.predict_gamma`
does, γ_U from the past in it too). The unrecorded joints are not predicted: NaN.

The paper's discrete forms take the same rows: NIIM (τ = M_NN γ + H_NN(q(k), q(k−1))) as
above with H_NN for h; IIM (γ = M̄_NN τ + P_NN) by eliminating the unknown τ_U from the rows
U: τ_U = M̄_UU⁻¹ (γ_U − P_U − M̄_UE τ_E), then γ_E = M̄_EE τ_E + M̄_EU τ_U + P_E.

The model's own signal refinements (a filter, windowed Coulomb columns, a measured q̇) are
not applied here: the rows E are predicted from the raw differences. A rigid-body model with
``stick_slip`` takes its Coulomb friction implicit in the step on the rows E
(:mod:`robodyn.models.stick_slip`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..data import Dataset
from ..models.stick_slip import stick_slip_gamma
from ..signals.discretisation import ZOH_ITERATIONS, check_discretisation, torque_input

__all__ = ["one_step_prediction", "partial_gamma", "partial_prediction"]


def _past_gamma(q: np.ndarray, Tp: float) -> np.ndarray:
    """γ(k−1) for k = 1 … N−2, (N−2, n) rad/s²: 0 in the first row (no q(−1))."""
    out = np.zeros((len(q) - 2, q.shape[1]))
    out[1:] = (q[2:-1] - 2.0 * q[1:-2] + q[:-3]) / Tp**2
    return out


def _solve_rows(M: np.ndarray, rhs: np.ndarray, gamma_u: np.ndarray, E: np.ndarray, U: np.ndarray) -> np.ndarray:
    """γ (K, n) with γ_E from M_EE γ_E = rhs_E − M_EU γ_U and γ_U given."""
    b = rhs[:, E] - np.einsum("kij,kj->ki", M[:, E][:, :, U], gamma_u[:, U])
    gamma = gamma_u.copy()
    gamma[:, E] = np.linalg.solve(M[:, E][:, :, E], b[..., None])[..., 0]
    return gamma


def _continuous(inertia, bias, q_k, backward, tau_in, gamma_u, Tp, d, E, U) -> np.ndarray:
    M = np.asarray(inertia(q_k), dtype=float)

    def solve(qd: np.ndarray) -> np.ndarray:
        return _solve_rows(M, tau_in - np.asarray(bias(q_k, qd), dtype=float), gamma_u, E, U)

    gamma = solve(backward + (0.5 * Tp * gamma_u if d == "zoh" else 0.0))
    if d == "zoh":
        for _ in range(ZOH_ITERATIONS):
            gamma = solve(backward + 0.5 * Tp * gamma)
    return gamma


def _inverse_form(Mbar: np.ndarray, P: np.ndarray, tau_in: np.ndarray, gamma_u: np.ndarray,
                  E: np.ndarray, U: np.ndarray) -> np.ndarray:
    """γ_E of γ = M̄ τ + P with τ_U eliminated by the rows U (see the module)."""
    rhs = gamma_u[:, U] - P[:, U] - np.einsum("kij,kj->ki", Mbar[:, U][:, :, E], tau_in[:, E])
    tau_u = np.linalg.solve(Mbar[:, U][:, :, U], rhs[..., None])[..., 0]
    gamma = gamma_u.copy()
    gamma[:, E] = (np.einsum("kij,kj->ki", Mbar[:, E][:, :, E], tau_in[:, E])
                   + np.einsum("kij,kj->ki", Mbar[:, E][:, :, U], tau_u) + P[:, E])
    return gamma


def partial_gamma(model: Any, episode: Dataset, discretisation: str | None = None) -> np.ndarray:
    """γ(k) for k = 1 … N−2 of one record with the effort joints' rows only, (N−2, n) rad/s².

    Parameters
    ----------
    model : identified model or Robot
        ``inertia(q)`` and ``bias(q, qd)`` (every continuous kind and every robot), or the
        paper's discrete NIIM/IIM (``_components(q, q_prev)`` and ``target_name``).
    episode : Dataset
        One record; ``effort_joints`` names E.
    discretisation : {"paper", "zoh"}, optional
        Default the model's own ("paper" if it has none).

    Returns
    -------
    ndarray, shape (N−2, n)
        γ_E predicted; γ_U the past second difference (see the module).
    """
    d = check_discretisation(discretisation or getattr(model, "discretisation", "paper"))
    n, Tp, q = episode.n, episode.Tp, episode.q
    E = np.asarray(episode.effort_joints, dtype=int)
    U = np.setdiff1d(np.arange(n), E)
    q_k, q_prev = q[1:-1], q[:-2]
    tau_in, gamma_u = torque_input(episode.tau, d), _past_gamma(q, Tp)
    gains = getattr(model, "effort_gain_", getattr(getattr(model, "rigid_body_", None), "effort_gain_", 1.0))
    tau_in = tau_in / np.asarray(gains)  # the log's units made N·m (a rigid body's, or a hybrid's rigid part's)
    components = getattr(model, "_components", None)
    if components is not None and hasattr(model, "target_name"):
        F, g = components(q_k, q_prev)
        F, g = np.asarray(F, dtype=float), np.asarray(g, dtype=float)
        if model.target_name == "tau":  # NIIM: τ = M_NN γ + H_NN
            return _solve_rows(F, tau_in - g, gamma_u, E, U)
        return _inverse_form(F, g, tau_in, gamma_u, E, U)  # IIM: γ = M̄_NN τ + P_NN
    if getattr(model, "stick_slip", False) is True:  # a rigid-body model's Coulomb friction implicit in the step
        backward = (q_k - q_prev) / Tp
        return stick_slip_gamma(model, q_k, backward, backward, tau_in, Tp, rows=E, gamma_given=gamma_u)
    return _continuous(model.inertia, model.bias, q_k, (q_k - q_prev) / Tp, tau_in, gamma_u, Tp, d, E, U)


def partial_prediction(model: Any, episode: Dataset, discretisation: str | None = None) -> np.ndarray:
    """One-step q(k+1) = Tp² γ(k) + 2q(k) − q(k−1) of the effort joints, NaN elsewhere,
    k = 1 … N−2 of one record: (N−2, n) rad (:func:`partial_gamma`)."""
    gamma = partial_gamma(model, episode, discretisation)
    q = episode.q
    out = episode.Tp**2 * gamma + 2.0 * q[1:-1] - q[:-2]
    out[:, np.setdiff1d(np.arange(episode.n), episode.effort_joints)] = np.nan
    return out


def one_step_prediction(model: Any, dataset: Dataset) -> np.ndarray:
    """The one-step prediction of ``robodyn predict``: the model's own ``predict`` where every
    effort is recorded, else :func:`partial_prediction` of each episode, stacked
    (Σ N_e−2, n) rad (NaN on the joints without an effort)."""
    if len(dataset.effort_joints) == dataset.n:
        return np.asarray(model.predict(dataset), dtype=float)
    return np.concatenate([partial_prediction(model, episode) for episode in dataset.episodes()])
