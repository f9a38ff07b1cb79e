"""Stick–slip one-step prediction: the Coulomb friction implicit in the time step.

Units: q in rad, v in rad/s, γ in rad/s², τ and the Coulomb bounds in N·m, M in kg·m², Tp in s.

The one-step prediction ``q(k+1) = 2q(k) − q(k−1) + Tp² γ(k)`` moves each joint by Tp v⁺ over
the next period, with v⁺ = v + Tp γ and v = (q(k) − q(k−1))/Tp. With the Coulomb law taken at
the present velocity (fc·sign(v), or tanh(v/v_s)), a joint at rest, whose velocity is
measurement noise, gets ±fc from sample to sample, and a torque that the friction holds (an
effort wound up inside the stiction band while nothing moves) accelerates it. On the TIAGo
log of ``docs/real_robots.md`` this made the one-step error at rest 28 to 135 times the naive
predictor's (``robodyn evaluate --window 68:`` on the held-out part).

With the friction implicit in the step (Moreau's time stepping), the Coulomb torque f is
whatever the new velocity calls for, within the identified bounds:

    M (v⁺ − v_free) = −Tp f,
    f_i = fc⁺_i if v⁺_i > 0,   f_i = −fc⁻_i if v⁺_i < 0,   f_i ∈ [−fc⁻_i, fc⁺_i] if v⁺_i = 0,

where v_free = v + Tp γ_free and γ_free is the model's acceleration without its Coulomb
torque. A joint that the friction can hold stays where it is (v⁺_i = 0, so q(k+1) = q(k)). A
joint that it cannot hold slides, with the full Coulomb torque against its new velocity.

v⁺ is the minimiser of the convex function

    ½ (v⁺ − v_free)ᵀ M (v⁺ − v_free) + Tp Σ_i (fc⁺_i max(v⁺_i, 0) + fc⁻_i max(−v⁺_i, 0)),

whose optimality conditions are the lines above. It is found by cyclic coordinate descent.
Each coordinate's minimiser is a soft threshold in closed form, and the descent runs on all
samples at once. A sample stops when none of its coordinates moves by more than
``TOLERANCE`` of its velocities' scale (so its answer does not depend on the others), and
every sample stops after ``MAX_SWEEPS`` sweeps. Where M is positive definite the descent
converges to the minimiser (the non-smooth part is separable), but slowly where M is ill
conditioned: on the Panda log of ``docs/real_robots.md`` about half the samples reach the cap,
and their predicted q differs from 2000 sweeps' by at most 2.7e-6 rad (a step moves the arm by
about 4.7e-4 rad; the skill changes in its fourth decimal).

Where the friction does not hold a joint, its Coulomb torque is fc·sign(v⁺), the sign of the
new velocity, where the law takes c(v) of the present one; with the sign law the two
predictions agree wherever that sign does not change across the step. Joints outside ``rows`` (efforts not
recorded) keep the γ they are given (:mod:`robodyn.protocols.partial_effort`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..signals.discretisation import ZOH_ITERATIONS

__all__ = ["CHUNK", "MAX_SWEEPS", "TOLERANCE", "coulomb_step", "stick_slip_gamma"]

#: Samples whose (n, n) inertia is held at once.
CHUNK = 20000
#: Coordinate-descent sweeps at most (each is one pass over the joints, all samples at once).
MAX_SWEEPS = 200
#: Stop when no velocity moves by more than this fraction of max(|v_free|, Tp·fc/M_ii, 1e-300).
TOLERANCE = 1e-12


def coulomb_step(M: np.ndarray, v_free: np.ndarray, Tp: float, bound_plus: np.ndarray,
                 bound_minus: np.ndarray) -> np.ndarray:
    """The velocity after one step with the Coulomb friction implicit (see the module).

    Parameters
    ----------
    M : ndarray, shape (K, m, m)
        Inertia of the joints that take part, kg·m² (positive definite).
    v_free : ndarray, shape (K, m)
        Their velocity after the step without the Coulomb torque, rad/s.
    Tp : float
        The step, s.
    bound_plus, bound_minus : ndarray, shape (m,)
        The Coulomb torque against positive and against negative motion, N·m (≥ 0).

    Returns
    -------
    ndarray, shape (K, m)
        v⁺, rad/s: 0 where the friction holds the joint.
    """
    M = np.asarray(M, dtype=float)
    v_free = np.asarray(v_free, dtype=float)
    diagonal = np.einsum("kii->ki", M)
    up = Tp * np.maximum(np.asarray(bound_plus, dtype=float), 0.0) / diagonal
    down = Tp * np.maximum(np.asarray(bound_minus, dtype=float), 0.0) / diagonal
    v = v_free.copy()  # the step without friction: where the bounds are 0 it is the answer at once
    scale = np.maximum(np.max(np.abs(v_free), axis=1, initial=0.0), np.max(np.maximum(up, down), axis=1, initial=0.0))
    scale = np.maximum(scale, 1e-300)[:, None]
    active = np.ones(len(v), dtype=bool)  # a sample stops when it has converged: its answer is its own
    for _ in range(MAX_SWEEPS):
        moved = np.zeros(len(v))
        for i in range(v.shape[1]):
            # the coordinate's unconstrained minimiser given the others, then the soft threshold
            coupling = np.einsum("kj,kj->k", M[:, i, :], v - v_free) - diagonal[:, i] * (v[:, i] - v_free[:, i])
            z = v_free[:, i] - coupling / diagonal[:, i]
            new = np.where(z > up[:, i], z - up[:, i], np.where(z < -down[:, i], z + down[:, i], 0.0))
            moved = np.maximum(moved, np.abs(new - v[:, i]) / scale[:, 0])
            v[:, i] = np.where(active, new, v[:, i])
        active &= moved > TOLERANCE
        if not active.any():
            break
    return v


def stick_slip_gamma(model: Any, q_k: np.ndarray, velocity: np.ndarray, backward: np.ndarray,
                     tau_in: np.ndarray, Tp: float, rows: np.ndarray | None = None,
                     gamma_given: np.ndarray | None = None, chunk: int = CHUNK) -> np.ndarray:
    """γ(k) of a rigid-body model with its Coulomb friction implicit in the step, (K, n) rad/s².

    Parameters
    ----------
    model : RigidBody
        ``inertia``, ``bias_without_coulomb``, ``coulomb_bounds`` and ``discretisation``.
    q_k, velocity : ndarray, shape (K, n)
        q(k), rad, and the model's (q(k) − q(k−1))/Tp, rad/s, as its explicit prediction has
        them (filtered, where it has a filter): the state of the Coriolis, viscous and
        gravity torques; for "zoh" their velocity is ``velocity + (Tp/2) γ``, iterated as
        :func:`robodyn.signals.discretisation.predict_gamma` does.
    backward : ndarray, shape (K, n)
        (q(k) − q(k−1))/Tp of the measured q, rad/s: the velocity the one-step formula moves on.
    tau_in : ndarray, shape (K, n)
        The torque input, N·m.
    Tp : float
        s.
    rows : ndarray of int, optional
        The joints whose torque drives the prediction (default all).
    gamma_given : ndarray, shape (K, n), optional
        γ of the other joints (required where ``rows`` leaves some out).
    chunk : int
        Samples at a time (each sample's step is its own): memory stays bounded for long logs.

    Returns
    -------
    ndarray, shape (K, n)
        ``(v⁺ − backward)/Tp`` on ``rows``, ``gamma_given`` elsewhere.
    """
    n = q_k.shape[1]
    E = np.arange(n) if rows is None else np.asarray(rows, dtype=int)
    given = np.zeros_like(q_k) if gamma_given is None else np.asarray(gamma_given, dtype=float)
    out, step = np.empty_like(given), max(1, int(chunk))
    for a in range(0, len(q_k), step):
        sl = slice(a, a + step)
        out[sl] = _chunk_gamma(model, q_k[sl], velocity[sl], backward[sl], tau_in[sl], Tp, E, given[sl])
    return out


def _chunk_gamma(model: Any, q_k: np.ndarray, velocity: np.ndarray, backward: np.ndarray, tau_in: np.ndarray,
                 Tp: float, E: np.ndarray, given: np.ndarray) -> np.ndarray:
    """:func:`stick_slip_gamma` on consecutive samples whose M (K, n, n) is held at once."""
    U = np.setdiff1d(np.arange(q_k.shape[1]), E)
    M = np.asarray(model.inertia(q_k), dtype=float)
    M_EE, M_EU = M[:, E][:, :, E], M[:, E][:, :, U]
    plus, minus = model.coulomb_bounds()
    gamma = given.copy()
    passes = 1 + (ZOH_ITERATIONS if model.discretisation == "zoh" else 0)
    for p in range(passes):
        qd = velocity + (0.5 * Tp * (gamma if p else given) if model.discretisation == "zoh" else 0.0)
        rhs = (tau_in - model.bias_without_coulomb(q_k, qd))[:, E] - np.einsum("kij,kj->ki", M_EU, given[:, U])
        v_free = backward[:, E] + Tp * np.linalg.solve(M_EE, rhs[..., None])[..., 0]
        gamma = given.copy()
        gamma[:, E] = (coulomb_step(M_EE, v_free, Tp, plus[E], minus[E]) - backward[:, E]) / Tp
    return gamma
