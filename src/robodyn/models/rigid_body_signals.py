"""The rigid-body model's signals that are not :mod:`robodyn.signals.discretisation`'s plain ones.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s.

:func:`chunk_signals` forms q(k), q̇(k), γ(k), the torque input and the Coulomb columns inside
a chunk of consecutive samples (the fit's unit of memory, never across an episode's seam),
:func:`episode_columns` the same of a whole episode through a filter;
:func:`predict_gamma_columns` is one-step γ for a model whose Coulomb columns are not sign(q̇(k))
of the raw velocity (:mod:`robodyn.signals.friction`).

A measured velocity (``Dataset.qd``) replaces the difference of q wherever it is given:
such episodes go through :func:`episode_columns` (the chunked path differences q).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..data import Dataset
from ..signals import discretisation as disc
from ..signals.filtering import FilterSettings, filtered_signals
from ..signals.friction import coulomb_columns

__all__ = ["COLUMN_ITERATIONS", "chunk_signals", "episode_columns", "predict_gamma_columns"]

#: Passes of :func:`predict_gamma_columns` after the first (as ``discretisation.ZOH_ITERATIONS``).
COLUMN_ITERATIONS = 3


def chunk_signals(qe: np.ndarray, te: np.ndarray, Tp: float, d: str, column: str = "sign"):
    """q(k), q̇(k), γ(k), τ_in(k) and the Coulomb and offset columns (None for "sign": the
    regressor's own sign(q̇)) for the samples inside ``qe``, ``te`` (rows k−1 … k+1)."""
    gamma = (qe[2:] - 2.0 * qe[1:-1] + qe[:-2]) / Tp**2  # as Dataset.gamma
    qk, qd, tau_in = qe[1:-1], disc.velocity(qe, Tp, d), disc.torque_input(te, d)
    if column == "sign":
        return qk, qd, gamma, tau_in, None, None
    return (qk, qd, gamma, tau_in) + coulomb_columns(qd, gamma, Tp, d, column)


def episode_columns(episode: Dataset, Tp: float, d: str, column: str, settings: FilterSettings,
                    acceleration: str = "position"):
    """:func:`robodyn.signals.filtering.filtered_signals` of one episode and its Coulomb and offset
    columns through the same filter, (N−2, n) each. Where the episode has a measured
    velocity (``Dataset.qd``) it is q̇(k), in the regressor and in the friction columns."""
    q, qd, gamma, tau_in = filtered_signals(episode, settings, d, measured_velocity=True, acceleration=acceleration)
    return (q, qd, gamma, tau_in) + coulomb_columns(qd, gamma, Tp, d, column, settings,
                                                    measured=episode.qd is not None)


def predict_gamma_columns(model: Any, q_k: np.ndarray, backward: np.ndarray, tau_in: np.ndarray,
                          Tp: float) -> np.ndarray:
    """γ(k) of a fitted model whose Coulomb columns are not sign(q̇(k)) of the raw velocity,
    along one episode's consecutive samples, (K, n) rad/s².

    The columns depend on γ (where the window's reversal lies; the "zoh" velocity is
    ``backward + (Tp/2) γ``) and, through a filter, on the neighbouring samples, so
    ``M(q) γ + bias_without_Coulomb(q, q̇) + c(q̇, γ)·coulomb + offset = τ_in`` is solved by
    fixed-point passes over the whole episode: γ = 0 first, then 1 + COLUMN_ITERATIONS
    passes, each with the columns of the previous γ. M (K, n, n) is kept for the passes.

    Parameters
    ----------
    model : RigidBody
    q_k, backward, tau_in : ndarray, shape (K, n)
        q(k) rad, (q(k) − q(k−1))/Tp rad/s and the torque input N·m, filtered as the model's.
    Tp : float
        s.
    """
    d, zeros = model.discretisation, np.zeros_like(q_k)
    M = model.inertia(q_k)
    gamma = zeros
    for _ in range(1 + COLUMN_ITERATIONS):
        qd = backward if d == "paper" else backward + 0.5 * Tp * gamma
        coulomb, offset = coulomb_columns(qd, gamma, Tp, d, model.coulomb_column,
                                          None if model._raw() else model.filter)
        h = model._torque(q_k, qd, zeros, coulomb, offset)
        gamma = np.linalg.solve(M, (tau_in - h)[..., None])[..., 0]
    return gamma
