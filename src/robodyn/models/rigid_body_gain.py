"""Per-joint effort gains identified with the consistent solve: the log's efforts are g_j × N·m.

Units: the standard parameters φ in SI units (:mod:`robodyn.identification.regressor`);
a gain g_j in the log's effort units per N·m (per N for a prismatic joint), negative where
the recorded effort has the opposite sign of the torque.

A real log's efforts are rarely N·m (motor currents, raw counts) and may be sign-flipped. A
physically consistent model cannot absorb that (a flipped joint would need negative inertia),
so the recorded effort of joint j is modelled as ``g_j · (Y_j K φ)``, N·m times a gain, and
the consistent fit minimises, over φ and g,

    Σ_j w_j ‖g_j R_j[:, :r] K φ − R_j[:, r]‖² / c²  +  ρ ‖Λ (φ − φ_URDF)‖²,

R_j the R factor of joint j's ``[Y_b,j  τ_j]`` (its Gram information: ``‖Y_j π‖²`` and
``⟨Y_j π, τ_j⟩`` are those of ``R_j[:, :r] π`` and ``R_j[:, r]``). Bilinear, solved by
alternation (:func:`alternate`): g from the regression of each effort on the URDF's own torque
(:func:`~robodyn.models.rigid_body_consistent.check_efforts`, its sign included); then, with
g fixed, the consistent SDP with joint j's parameter columns scaled by g_j (ρ chosen by the
held-out rule on this first pass, kept after); with φ fixed, each g_j in closed form
``⟨Y_j π, τ_j⟩ / ‖Y_j π‖²``; repeated until the objective changes by less than
:data:`RTOL` (relative) or :data:`MAX_PASSES` passes. Each step lowers the same objective (c
is fixed at the first pass). The data term is invariant only under a *global* rescale of φ
against g; the URDF prior pins that scale. On efforts in N·m the gains come out 1 within the
noise. (A gain as a variable of the convex problem, ‖Y_j φ − s_j τ_j‖, is degenerate: s → 0
shrinks the data term.)

Where the URDF's rigid-body torque carries little of a joint's effort (below
:data:`~robodyn.models.rigid_body_consistent.MIN_SHARE` of its RMS along the log: a light
wrist whose effort is mostly its drive's friction and armature) the gain trades against the
joint's own drive terms, which the prior pulls toward the URDF's (usually none): there it is
identified only if the URDF regression says plainly that the effort is not N·m (negative, or
outside 0.2 … 5 effort units per N·m, the URDF check's range), else held at 1 (:func:`identifiable`;
measured on the own-robot example: a wrist's gain of 1 came out at 15.5 when free, and the
model's computed torque left by 18°; the PUMA friction log's wrist lost its torque target with
its gain free). So the joints the URDF's torque explains decide: if one of them is plainly not
N·m, every fitted joint's gain is identified; else only none.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from typing import Any

import numpy as np

__all__ = ["EffortGainWarning", "MAX_PASSES", "PLAUSIBLE_DECADES", "RTOL", "alternate", "closed_form_gains",
           "gain_warnings", "identifiable", "initial_gains", "scaled_columns"]

#: The alternation stops when the objective changes by less than this, relative ...
RTOL = 1e-6
#: ... or after this many (φ, g) passes.
MAX_PASSES = 10
#: A gain with |log10 |g|| above this is reported (the effort is probably not N·m).
PLAUSIBLE_DECADES = 1.0


class EffortGainWarning(UserWarning):
    """An identified effort gain is negative or far from 1: the log's efforts are not N·m."""


def initial_gains(urdf_gain: np.ndarray | None, free: np.ndarray) -> np.ndarray:
    """g (n,) to start from: effort per N·m of the URDF's torque (the inverse of
    ``check_efforts``' URDF torque per unit effort) on the ``free`` joints (n,) bool, 1 elsewhere
    or where not finite."""
    n = len(free)
    g = np.ones(n)
    if urdf_gain is None:
        return g
    with np.errstate(divide="ignore"):
        inverse = 1.0 / np.asarray(urdf_gain, dtype=float)
    ok = np.asarray(free, bool) & np.isfinite(inverse) & (inverse != 0)
    g[ok] = inverse[ok]
    return g


def identifiable(start: np.ndarray, shares: np.ndarray | None, weights: np.ndarray, min_share: float,
                 plausible: tuple[float, float]) -> np.ndarray:
    """The joints (n,) bool whose gain is identified: fitted, and either the URDF's rigid-body
    torque carries at least ``min_share`` of the effort's RMS, or the starting gain says the
    effort is plainly not N·m: negative, or its inverse (N·m per effort unit) outside
    ``plausible`` (the URDF check's range,
    :data:`~robodyn.models.rigid_body_consistent.PLAUSIBLE_GAIN`). With the shares, one
    well-explained joint that is plainly not N·m frees every fitted joint; else none is."""
    fitted = np.asarray(weights) > 0
    low, high = 1.0 / plausible[1], 1.0 / plausible[0]  # effort per N·m
    plain = (start < low) | (start > high)
    if shares is None:
        return fitted & plain
    # the joints whose effort the URDF's torque explains well enough to judge decide whether
    # the log is in N·m: where one of them is plainly not, the log's efforts are in other
    # units and every fitted joint's gain is identified (a vertical axis, light for gravity,
    # too: TIAGo's arm_1); where none is, the light joints' regression says nothing and a
    # free gain there trades against their drive terms (measured: the PUMA friction log's
    # wrist and the own-robot example's lost their targets), so they stay at 1
    confident = fitted & (np.asarray(shares) >= min_share)
    if (confident & plain).any():
        return fitted.copy()  # the log is not in N·m: none of its joints is (a plausible-looking one too)
    return np.zeros_like(fitted)


def scaled_columns(Rj: np.ndarray | None, g: np.ndarray) -> np.ndarray | None:
    """R factors (n, r+1, r+1) with joint j's parameter columns times g_j (the data term of
    the model ``effort_j = g_j Y_j π``, linear in π)."""
    if Rj is None:
        return None
    out = np.array(Rj, dtype=float)
    out[:, :, :-1] *= np.asarray(g, dtype=float)[:, None, None]
    return out


def closed_form_gains(Rj: np.ndarray, pi_b: np.ndarray, free: np.ndarray, g: np.ndarray) -> np.ndarray:
    """argmin_g of the data term at fixed base parameters π_b (r,): per ``free`` joint
    ``⟨Y_j π, τ_j⟩ / ‖Y_j π‖²`` from the R factors; ``g`` (n,) elsewhere or where Y_j π = 0."""
    r = Rj.shape[1] - 1
    a = np.einsum("jab,b->ja", Rj[:, :, :r], pi_b)
    num, den = np.einsum("ja,ja->j", a, Rj[:, :, r]), np.einsum("ja,ja->j", a, a)
    g = np.array(g, dtype=float)
    ok = np.asarray(free, bool) & (den > 0)
    g[ok] = num[ok] / den[ok]
    return g


def alternate(factors: dict[str, np.ndarray | None], weights: np.ndarray, KS: np.ndarray, z0: np.ndarray,
              nb: int, bounded: np.ndarray, rho: float | None, g0: np.ndarray,
              free: np.ndarray | None = None) -> tuple[Any, np.ndarray, list[float]]:
    """The consistent solution and gains of the bilinear problem (module docstring).

    Parameters
    ----------
    factors : dict
        ``"all"``, ``"train"``, ``"held_out"`` per-joint R factors (n, r+1, r+1) (the last two None
        where nothing is held out), in the log's effort units.
    weights : ndarray (n,)
        Per-joint weights (0: not fitted, gain 1).
    KS : ndarray (r, p)
        Scaled parameters to base parameters.
    z0 : ndarray (p,)
        The scaled prior.
    nb : int
    bounded : ndarray of bool (p,)
    rho : float or None
        The prior's weight (None: chosen on the held-out factors on the first pass).
    g0 : ndarray (n,)
        The starting gains.
    free : ndarray of bool (n,), optional
        The joints whose gain is identified (default: the fitted ones); the others keep g0's.

    Returns
    -------
    solution : ConsistentSolution
        Of the last pass (z scaled, ρ, method, the first pass's validation scores).
    g : ndarray (n,)
        The gains, effort units per N·m.
    history : list of float
        The objective after each step (φ, g, φ, g, ...): non-increasing up to the solver's tolerance.
    """
    from ..identification.consistent import LeastSquares, Program, fit_consistent  # deferred: scipy.optimize (through robodyn.identification.consistent)

    g = np.asarray(g0, dtype=float).copy()
    free = weights > 0 if free is None else np.asarray(free, bool) & (weights > 0)
    everything = LeastSquares.from_factors(scaled_columns(factors["all"], g), weights, KS)
    c = everything.c  # fixed: the objective must stay one function of (φ, g)
    held, train = None, everything
    if factors.get("held_out") is not None and factors.get("train") is not None:
        train = LeastSquares.from_factors(scaled_columns(factors["train"], g), weights, KS, c=c)
        held = LeastSquares.from_factors(scaled_columns(factors["held_out"], g), weights, KS, c=c)
    solution = fit_consistent(train, held, everything, z0, nb, bounded, rho)
    rho, z = solution.rho, solution.z

    def objective(data: Any, z: np.ndarray) -> float:
        return data.value(z) + rho * float(np.sum((z - z0) ** 2))

    history = [objective(everything, z)]
    program = Program(len(z0), nb, bounded)
    for _ in range(MAX_PASSES):
        g = closed_form_gains(factors["all"], KS @ z, free, g)
        everything = LeastSquares.from_factors(scaled_columns(factors["all"], g), weights, KS, c=c)
        history.append(objective(everything, z))
        z, method = program.solve(everything, rho, z0)
        history.append(objective(everything, z))
        solution = replace(solution, z=z, method=method)
        if abs(history[-3] - history[-1]) <= RTOL * max(abs(history[-3]), 1e-300):
            break
    return solution, g, history


def gain_warnings(g: np.ndarray, fitted: np.ndarray, names: list[str]) -> None:
    """One :class:`EffortGainWarning` naming every fitted joint whose gain is negative or more
    than :data:`PLAUSIBLE_DECADES` decades from 1 (none where every gain is plausible)."""
    odd = [j for j in np.flatnonzero(fitted) if g[j] < 0 or abs(np.log10(abs(g[j]))) > PLAUSIBLE_DECADES]
    if not odd:
        return
    shown = ", ".join(f"{names[j]} {g[j]:.3g}" + (" (negative: its sign is flipped against the torque)" if g[j] < 0
                                                  else "") for j in odd)
    which = "joint" if len(odd) == 1 else "joints"
    warnings.warn(f"identified effort gain of {which} {shown}, negative or far from 1: the model's torques are N.m "
                  "and the log's efforts are the gain x that (predictions for the log are in its units); fix: none "
                  "needed, or --effort-scale to give the scales, --no-effort-gain to fit the efforts as N.m",
                  EffortGainWarning, stacklevel=4)
