"""The nearest consistent parameters under a linear equality, by a barrier method.

Units: none. Everything here is in scaled coordinates z (each standard parameter divided
by its scale, :mod:`.physical`), in which body i's scaled pseudo-inertia is simply
``pseudo_inertia(z_i)``.

Problem: minimise ``½‖z − z₀‖²`` subject to ``M z = t``, every body's
``pseudo_inertia(z_i) ⪰ MARGIN·1`` and the bounded drive coefficients ``z_j ≥ 0``. It is
convex (a quadratic objective, linear matrix inequalities), and a barrier method solves it
(Boyd and Vandenberghe, *Convex Optimization*, §10.3 and §11.3): for μ falling by factors
of 10, minimise ``½‖z − z₀‖² + μ (Σ −log det(J_i − ε1) − Σ log z_j)`` subject to
``M z = t`` by infeasible-start Newton steps, in the null space of M, with a line search on
the norm of the residual (projected gradient, equality) that keeps z strictly inside.
Each Newton step is a stacked least-squares problem built from a square root of the
barrier's Hessian (:func:`~.pseudo_inertia.log_det_barrier`), so that points near the
boundary lose no precision.

If the steps cannot reach ``M z = t`` (the residual stalls: the affine set misses the
interior of the consistent set), :func:`nearest` minimises instead
``½‖z − z₀‖² + ½ w² ‖M z − t‖²`` with w = ``NEAREST_WEIGHT``: the consistent z of least
mismatch, the prior only breaking ties.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .pseudo_inertia import log_det_barrier

__all__ = ["MARGIN", "Solution", "nearest"]

#: ``pseudo_inertia(z_i) ⪰ MARGIN·1``: definite after rounding and after decimal output.
MARGIN = 1e-6
#: The weight w of the mismatch when the equality cannot be met (least mismatch first).
NEAREST_WEIGHT = 1e6
#: ‖M z − t‖ at or below which the equality counts as met.
CONSISTENT_TOL = 1e-10
#: μ relative to the objective at the start of a solve: first and last; Newton steps per μ.
MU_START, MU_END, MAX_NEWTON = 1e-2, 1e-11, 80


@dataclass(frozen=True)
class Solution:
    """``z`` (p,), its mismatch ‖M z − t‖, whether the equality was met, Newton steps."""

    z: NDArray[np.float64]
    mismatch: float
    met: bool
    newton_steps: int


class _Barrier:
    """``½‖A z − b‖² + μ (Σ −log det(J(z_i) − ε1) − Σ log z_bounded)`` with Newton pieces."""

    def __init__(self, A: NDArray[np.float64], b: NDArray[np.float64], nb: int, bounded: NDArray[np.bool_]):
        self.A, self.b, self.nb, self.bounded = A, b, nb, np.flatnonzero(bounded)

    def value(self, z: NDArray[np.float64], mu: float) -> float | None:
        """The objective, None outside the domain."""
        barrier = log_det_barrier(z[: 10 * self.nb].reshape(self.nb, 10), MARGIN)
        if barrier is None or np.any(z[self.bounded] <= 0):
            return None
        r = self.A @ z - self.b
        return 0.5 * float(r @ r) + mu * (barrier[0] - float(np.sum(np.log(z[self.bounded]))))

    def pieces(self, z: NDArray[np.float64], mu: float):
        """(value, gradient, r = A z − b, C, c) with ``CᵀC = μ ∇²barrier``, ``Cᵀc = −μ ∇barrier``;
        None outside the domain."""
        nb, p = self.nb, len(z)
        barrier = log_det_barrier(z[: 10 * nb].reshape(nb, 10), MARGIN)
        if barrier is None or np.any(z[self.bounded] <= 0):
            return None
        value, g_bodies, roots = barrier
        r = self.A @ z - self.b
        f = 0.5 * float(r @ r) + mu * (value - float(np.sum(np.log(z[self.bounded]))))
        gradient = self.A.T @ r
        gradient[: 10 * nb] += mu * g_bodies.ravel()
        gradient[self.bounded] -= mu / z[self.bounded]
        root, m = np.sqrt(mu), len(self.bounded)
        C = np.zeros((16 * nb + m, p))
        c = np.zeros(16 * nb + m)
        for i in range(nb):  # Hessian F Fᵀ, gradient −F vec(1): C = √μ Fᵀ, c = √μ vec(1)
            C[16 * i:16 * i + 16, 10 * i:10 * i + 10] = root * roots[i].T
            c[16 * i:16 * i + 16] = root * np.eye(4).ravel()
        C[16 * nb + np.arange(m), self.bounded] = root / z[self.bounded]  # −log z: H = 1/z², g = −1/z
        c[16 * nb:] = root
        return f, gradient, r, C, c

    def solve(self, z: NDArray[np.float64], M: NDArray[np.float64] | None = None,
              t: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], int, bool]:
        """Barrier method from a strictly feasible z, μ from ``MU_START·f`` to ``MU_END·f``.

        With M and t, subject to ``M z = t`` (infeasible-start Newton in M's null space).
        Returns z, the Newton steps taken and whether every step succeeded (False: the
        equality residual stalled).
        """
        p = len(z)
        if M is None:
            N, pinv = np.eye(p), np.zeros((p, 0))
            M, t = np.zeros((0, p)), np.zeros(0)
        else:
            _, s, Vt = np.linalg.svd(M)
            N, pinv = Vt[len(s):].T, np.linalg.pinv(M)
        r0 = self.A @ z - self.b
        size = max(1.0, 0.5 * float(r0 @ r0))
        mu, steps = MU_START * size, 0
        while mu >= MU_END * size * 0.999:
            for _ in range(MAX_NEWTON):
                f, gradient, r, C, c = self.pieces(z, mu)
                e = M @ z - t
                dz_p = -pinv @ e  # the least correction onto the affine set
                A_N, C_N = self.A @ N, C @ N
                dy = np.linalg.lstsq(np.vstack([A_N, C_N]), np.concatenate([-(r + self.A @ dz_p), c - C @ dz_p]),
                                     rcond=None)[0]
                dz = dz_p + N @ dy
                if np.linalg.norm(e) > 0.1 * CONSISTENT_TOL:
                    z, ok = self._residual_step(z, dz, N, M, t, gradient, e, mu)
                    steps += 1
                    if not ok:
                        return z, steps, False
                    continue
                decrement = -float(gradient @ dz)
                if decrement <= 1e-14 * (1.0 + abs(f)):
                    break
                step = 1.0
                while step > 1e-12:
                    trial = self.value(z + step * dz, mu)
                    if trial is not None and trial <= f - 0.25 * step * decrement:
                        break
                    step *= 0.5
                else:
                    break
                z, steps = z + step * dz, steps + 1
            mu *= 0.1
        return z, steps, True

    def _residual_step(self, z, dz, N, M, t, gradient, e, mu):
        """Backtrack on ‖(Nᵀ∇f, M z − t)‖ (the infeasible-start Newton line search)."""
        norm = np.hypot(np.linalg.norm(N.T @ gradient), np.linalg.norm(e))
        step = 1.0
        while step > 1e-10:
            trial = self.pieces(z + step * dz, mu)
            if trial is not None:
                e_new = M @ (z + step * dz) - t
                new = np.hypot(np.linalg.norm(N.T @ trial[1]), np.linalg.norm(e_new))
                if new <= (1.0 - 0.01 * step) * norm:
                    return z + step * dz, True
            step *= 0.5
        return z, False


def nearest(z0: NDArray[np.float64], start: NDArray[np.float64], M: NDArray[np.float64],
            t: NDArray[np.float64], nb: int, bounded: NDArray[np.bool_]) -> Solution:
    """The consistent z nearest ``z0`` with ``M z = t``, or else of least ``‖M z − t‖``.

    Parameters
    ----------
    z0 : ndarray (p,)
        The scaled prior.
    start : ndarray (p,)
        A strictly feasible point (every ``pseudo_inertia(z_i) ≻ MARGIN·1``, bounded > 0).
    M, t : ndarray (r, p) of full row rank, (r,)
        The equality; ‖M z − t‖ should be a relative mismatch (‖t‖ ≈ 1).
    nb : int
        Bodies: z[:10 nb] are their parameters.
    bounded : ndarray of bool (p,)
        The entries that must stay ≥ 0 (none of the bodies').
    """
    p = len(z0)
    z, steps, _ = _Barrier(np.eye(p), z0, nb, bounded).solve(start.copy(), M, t)
    mismatch = float(np.linalg.norm(M @ z - t))
    if mismatch <= CONSISTENT_TOL:
        return Solution(z, mismatch, True, steps)
    penalty = _Barrier(np.vstack([np.eye(p), NEAREST_WEIGHT * M]), np.concatenate([z0, NEAREST_WEIGHT * t]),
                       nb, bounded)
    z, more, _ = penalty.solve(start.copy())
    return Solution(z, float(np.linalg.norm(M @ z - t)), False, steps + more)
