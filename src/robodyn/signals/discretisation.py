"""The two discretisations of the Lagrange–Euler model on sampled data.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s.

With ``γ(k) = (q(k+1) − 2q(k) + q(k−1))/Tp²`` (the paper's eq. 4), sample k = 1 … N−2:

- ``"paper"``: eq. (1)/(7) as printed: ``M(q(k)) γ(k) + H(q(k), q̇(k)) = τ(k)`` with the
  backward-difference velocity ``q̇(k) ≈ (q(k) − q(k−1))/Tp``.
- ``"zoh"``: consistent with a torque held over each sampling period (zero-order hold).
  The central second difference integrates the acceleration over [(k−1)Tp, (k+1)Tp] with a
  triangular weight centred on kTp, so it responds to ``τ̄(k) = (τ(k−1) + τ(k))/2``, and the
  velocity that goes with it is the central one, ``q̇(k) ≈ (q(k+1) − q(k−1))/(2Tp) =
  (q(k) − q(k−1))/Tp + (Tp/2) γ(k)``. Both are second-order accurate; the paper's torque
  and velocity are off by half a sample (``docs/paper.md``, finding 4).

In one-step prediction γ(k) is the unknown, so the "zoh" velocity depends on it:
:func:`predict_gamma` solves ``M γ + H(q, q̇_b + (Tp/2) γ) = τ̄`` by a few fixed-point
steps (each contracts by about ``Tp·‖M⁻¹ ∂H/∂q̇‖/2``, 10⁻³ or less at Tp = 10 ms).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import SettingsError

__all__ = ["DISCRETISATIONS", "check_discretisation", "predict_gamma", "torque_input", "velocity"]

#: The names of the discretisations.
DISCRETISATIONS = ("paper", "zoh")
#: Fixed-point steps of :func:`predict_gamma` for "zoh" (the third changes γ by ~1e-9 relative).
ZOH_ITERATIONS = 3


def check_discretisation(name: object) -> str:
    """``name`` if it is a discretisation; else SettingsError naming the choices."""
    if name not in DISCRETISATIONS:
        raise SettingsError(f"discretisation must be one of {list(DISCRETISATIONS)}, got {name!r}; "
                            "fix: 'paper' (eq. 7 with tau(k)) or 'zoh' ((tau(k-1) + tau(k))/2)")
    return str(name)


def torque_input(tau: np.ndarray, discretisation: str) -> np.ndarray:
    """The discrete model's torque for k = 1 … N−2 from τ (N, n): (N−2, n) N·m."""
    if discretisation == "paper":
        return tau[1:-1]
    return 0.5 * (tau[:-2] + tau[1:-1])


def velocity(q: np.ndarray, Tp: float, discretisation: str) -> np.ndarray:
    """The discrete model's velocity for k = 1 … N−2 from measured q (N, n): (N−2, n) rad/s."""
    if discretisation == "paper":
        return (q[1:-1] - q[:-2]) / Tp
    return (q[2:] - q[:-2]) / (2.0 * Tp)


def predict_gamma(inertia: Callable[[np.ndarray], np.ndarray], bias: Callable[[np.ndarray, np.ndarray], np.ndarray],
                  q_k: np.ndarray, q_prev: np.ndarray, tau_in: np.ndarray, Tp: float,
                  discretisation: str) -> np.ndarray:
    """γ(k) of a continuous model (``inertia(q)`` (N, n, n), ``bias(q, qd)`` (N, n)) from
    q(k), q(k−1) and the discrete torque input, all (N, n): (N, n) rad/s².

    ``bias`` includes friction where the model has it (τ = M q̈ + bias).
    """
    M = inertia(q_k)
    backward = (q_k - q_prev) / Tp

    def solve(qd: np.ndarray) -> np.ndarray:
        return np.linalg.solve(M, (tau_in - bias(q_k, qd))[..., None])[..., 0]

    gamma = solve(backward)
    if discretisation == "zoh":
        for _ in range(ZOH_ITERATIONS):
            gamma = solve(backward + 0.5 * Tp * gamma)
    return gamma
