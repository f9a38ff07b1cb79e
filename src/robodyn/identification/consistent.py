"""Physically consistent identification: a convex problem over the standard parameters.

Units: the solver works on dimensionless scaled parameters ``z = φ / s`` (φ the standard
parameters in SI units, s their scales, :func:`robodyn.export.priors.scales`: per body
``m_s, m_s l ×3, m_s l² ×6``, armature ``m_s l²``, friction 1), in which body i's scaled
pseudo-inertia is ``pseudo_inertia(z_i)`` (a congruence of the physical one, so definite
exactly when the body is consistent).

The problem (Wensing, Kim and Slotine 2017; Sousa and Cortesão 2014)::

    minimise   ‖T z − t‖²  +  ρ ‖z − z₀‖²
    subject to pseudo_inertia(z_i) − ε 1 ⪰ 0 for every body   (one 4×4 PSD cone each),
               z_k ≥ 0 for the bounded drive coefficients (armature, viscous, Coulomb, ...),

where ``‖T z − t‖² = Σ_j w_j ‖R_j [K S z; −1]‖² / c²`` is the data: R_j the (r+1)-square
R factor of joint j's ``[Y_b,j  τ_j]`` (:mod:`robodyn.models.qr_solve`), K the map from
standard to base parameters (``π_b = K φ``), S = diag(s), w_j = 1/σ_j² (WLS) or 1 (OLS; 0
for a joint whose effort is not recorded) and c² = tr(AᵀA)/p the data's mean curvature per
parameter, so that ρ is dimensionless: the prior's weight relative to the data's. Nothing
here scales with the number of samples: T is a (p, p) triangle. ε = :data:`MARGIN` keeps
every body definite after rounding and decimal output.

ρ (:func:`fit_consistent`): the solutions for each value of :data:`RHO_GRID` on the first
80 % of each episode (in time) are scored on the last 20 % (the same weighted residual), and
ρ is the smallest value within 5 % (:data:`SCORE_TOLERANCE`) of the best score: the prior
decides only where it clearly predicts better (a URDF without drive terms biases friction
where a flat validation curve would let it; on the own-robot example of the README a
weight chosen on near-ties cost 0.8 points of joint 1's held-out torque). Then the problem
is solved once more on all the data with that ρ. Held-out choice rather than a
fixed rule because the right weight depends on how much the log excites: a rich simulated
trajectory wants a tiny ρ (the data alone are exact), a short real log a larger one.

Solver: cvxpy with Clarabel (an interior-point conic solver). When the unconstrained
minimiser (ridge regression toward z₀, in closed form) is itself strictly consistent, it
*is* the solution (the constraints are inactive), and it is returned without the SDP: exact
to rounding rather than to the solver's tolerance.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import RobodynError
from .pseudo_inertia import BASIS, from_pseudo_inertia, pseudo_inertia

__all__ = ["MARGIN", "RHO_GRID", "ConsistentSolution", "LeastSquares", "Program", "SolverError", "fit_consistent",
           "is_consistent", "nearest_consistent", "solve"]

#: ``pseudo_inertia(z_i) ⪰ MARGIN·1`` in scaled units.
MARGIN = 1e-6
#: The prior weights ρ tried by held-out validation (dimensionless, see the module).
RHO_GRID = (1e-9, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)
#: ρ is the smallest value whose held-out score is within this fraction of the best one.
SCORE_TOLERANCE = 0.05
#: The part of each episode, at its end, held out to choose ρ.
VALIDATION_FRACTION = 0.2
#: Clarabel's tolerances (its defaults are 1e-8).
_TOLERANCES = dict(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9, max_iter=400)
#: Clarabel's static regularisation tried, in turn, after its default fails to factorise.
_REGULARISATIONS = (1e-7, 1e-6)


class SolverError(RobodynError):
    """The conic solver failed (numerically): not a user's error."""


@dataclass(frozen=True)
class LeastSquares:
    """A least-squares term ``‖A z − b‖²`` in scaled parameters, reduced to its triangle.

    Attributes
    ----------
    T : ndarray (p, p)
        The R factor of A (normalised by c, see the module).
    t : ndarray (p,)
        Qᵀ b / c.
    rest : float
        ‖b‖² / c² − ‖t‖²: the part of ‖A z − b‖² / c² no z removes.
    c : float
        The normalisation, √(tr(AᵀA)/p).
    """

    T: NDArray[np.float64]
    t: NDArray[np.float64]
    rest: float
    c: float

    @classmethod
    def from_factors(cls, Rj: NDArray[np.float64], weights: NDArray[np.float64], KS: NDArray[np.float64],
                     c: float | None = None) -> "LeastSquares":
        """The data term of per-joint R factors (n, r+1, r+1) of ``[Y_b,j τ_j]``, joint
        weights (n,) ≥ 0 and the map KS (r, p) from scaled to base parameters."""
        n, r1, _ = Rj.shape
        r, p = r1 - 1, KS.shape[1]
        root = np.sqrt(np.asarray(weights, dtype=float))[:, None, None]
        A = np.einsum("jab,bp->jap", Rj[:, :, :r] * root, KS).reshape(n * r1, p)
        b = (Rj[:, :, r] * root[:, :, 0]).reshape(n * r1)
        return cls.from_matrix(A, b, c)

    @classmethod
    def from_matrix(cls, A: NDArray[np.float64], b: NDArray[np.float64], c: float | None = None) -> "LeastSquares":
        """``‖A z − b‖²`` for A (m, p), b (m,); c defaults to √(tr(AᵀA)/p)."""
        p = A.shape[1]
        if c is None:
            c = float(np.linalg.norm(A) / np.sqrt(p))
            c = c if c > 0 else 1.0
        S = np.linalg.qr(np.column_stack([A, b]) / c, mode="r")
        S = np.vstack([S, np.zeros((max(0, p + 1 - len(S)), p + 1))])
        return cls(T=S[:p, :p], t=S[:p, p], rest=float(S[p, p] ** 2), c=c)

    def value(self, z: NDArray[np.float64]) -> float:
        """‖A z − b‖² / c²."""
        e = self.T @ z - self.t
        return float(e @ e) + self.rest


@dataclass(frozen=True)
class ConsistentSolution:
    """The scaled solution ``z`` (p,), the ρ used, how it was found (``"closed form"`` or the
    solver's status) and the validation scores ``{ρ: held-out value}`` (empty if none)."""

    z: NDArray[np.float64]
    rho: float
    method: str
    validation: dict[float, float] = field(default_factory=dict)


def is_consistent(z: NDArray[np.float64], nb: int, bounded: NDArray[np.bool_], margin: float = MARGIN) -> bool:
    """Every body's scaled pseudo-inertia ⪰ margin·1 and the bounded entries ≥ 0."""
    J = pseudo_inertia(np.asarray(z[: 10 * nb]).reshape(nb, 10))
    return bool(np.all(np.linalg.eigvalsh(J - margin * np.eye(4))[:, 0] >= 0) and np.all(z[bounded] >= 0))


def _constraints(z: Any, nb: int, bounded: NDArray[np.bool_], margin: float) -> list[Any]:
    """cvxpy constraints: one PSD 4×4 variable per body equal to ``J(z_i) − ε1``; bounds."""
    import cvxpy as cp  # deferred: cvxpy, slow to import (0.8 s), only for the consistent solve

    flat = BASIS.reshape(10, 16).T  # vec J(z_i) = flat @ z_i
    out = []
    for i in range(nb):
        X = cp.Variable((4, 4), PSD=True)
        out.append(cp.vec(X, order="C") == flat @ z[10 * i:10 * i + 10] - margin * np.eye(4).ravel())
    if np.any(bounded):
        out.append(z[np.flatnonzero(bounded)] >= 0)
    return out


def _run(problem: Any) -> str:
    """Solve a cvxpy problem with Clarabel; its status, or SolverError.

    Where Clarabel's factorisation fails at its default static regularisation (1e-8; seen on
    a two-link arm's log with a sign-flipped effort gain), it is tried again with each of
    :data:`_REGULARISATIONS` before giving up."""
    import cvxpy as cp  # deferred: cvxpy, only for the consistent solve

    failure = None
    for extra in ({},) + tuple({"static_regularization_constant": c} for c in _REGULARISATIONS):
        try:
            with warnings.catch_warnings():  # "may be inaccurate": the status says so, and the caller records it
                warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
                problem.solve(solver=cp.CLARABEL, **_TOLERANCES, **extra)
            return str(problem.status)
        except cp.error.SolverError as exc:
            failure = exc
    raise SolverError(f"the conic solver failed ({' '.join(str(failure).split())[:160]})") from None


def _ridge(data: LeastSquares, rho: float, z0: NDArray[np.float64],
           fixed: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
    """argmin ‖T z − t‖² + ρ ‖z − z₀‖², unconstrained but for ``z[fixed] = 0`` (least-norm
    where ρ = 0)."""
    p = len(z0)
    free = np.ones(p, bool) if fixed is None else ~fixed
    A = np.vstack([data.T, np.sqrt(rho) * np.eye(p)])[:, free]
    z = np.zeros(p)
    z[free] = np.linalg.lstsq(A, np.concatenate([data.t, np.sqrt(rho) * z0]), rcond=None)[0]
    return z


class Program:
    """The SDP of :func:`solve` for one shape, compiled once (cvxpy parameters T, t, ρ, z₀),
    re-solved for each data term and ρ.

    Parameters
    ----------
    p, nb : int
        Parameters and bodies.
    bounded : ndarray of bool (p,)
        The entries that must be ≥ 0.
    """

    def __init__(self, p: int, nb: int, bounded: NDArray[np.bool_], margin: float = MARGIN):
        import cvxpy as cp  # deferred: cvxpy, slow to import (0.8 s), only for the consistent solve

        self.nb, self.bounded, self.margin = nb, np.asarray(bounded, bool), margin
        self.T, self.t = cp.Parameter((p, p)), cp.Parameter(p)
        self.rho, self.z0 = cp.Parameter(nonneg=True), cp.Parameter(p)
        self.z, e, d = cp.Variable(p), cp.Variable(p), cp.Variable(p)  # e, d: auxiliaries that keep it DPP
        objective = cp.sum_squares(e) + self.rho * cp.sum_squares(d)
        constraints = [e == self.T @ self.z - self.t, d == self.z - self.z0]
        self.problem = cp.Problem(cp.Minimize(objective),
                                  constraints + _constraints(self.z, nb, self.bounded, margin))

    def solve(self, data: LeastSquares, rho: float, z0: NDArray[np.float64]) -> tuple[NDArray[np.float64], str]:
        """The consistent minimiser of ``data.value(z) + ρ ‖z − z₀‖²`` and how it was found.

        The closed form where the unconstrained minimiser is consistent; else the SDP, then
        polished: with the bounded entries the SDP left at zero held there, the rest in
        closed form, if that is consistent (exact where only bounds are active)."""
        guess = _ridge(data, rho, z0)
        if is_consistent(guess, self.nb, self.bounded, 2 * self.margin):
            return guess, "closed form"
        self.T.value, self.t.value, self.rho.value, self.z0.value = data.T, data.t, float(rho), z0
        status = _run(self.problem)
        if self.z.value is None or status not in ("optimal", "optimal_inaccurate", "user_limit"):
            raise SolverError(f"the consistent solve ended {status}; fix: report it (the problem is always feasible)")
        z = np.asarray(self.z.value, dtype=float)  # at the iteration limit: the last iterate, made consistent
        if status == "user_limit":
            z = _inside(z, self.nb, self.margin)
        zero = self.bounded & (z <= 1e-4 * max(1.0, float(np.abs(z).max())))  # tried, kept only if better
        polished = _ridge(data, rho, z0, zero)
        if np.any(zero) and is_consistent(polished, self.nb, self.bounded, 2 * self.margin) and \
                self.objective(data, rho, z0, polished) <= self.objective(data, rho, z0, z):
            return polished, status + ", polished"
        z[self.bounded] = np.maximum(z[self.bounded], 0.0)  # −1e-12 from the solver's tolerance
        return z, status

    def objective(self, data: LeastSquares, rho: float, z0: NDArray[np.float64], z: NDArray[np.float64]) -> float:
        """The objective at z."""
        return data.value(z) + rho * float(np.sum((z - z0) ** 2))


def solve(data: LeastSquares, rho: float, z0: NDArray[np.float64], nb: int, bounded: NDArray[np.bool_],
          margin: float = MARGIN) -> tuple[NDArray[np.float64], str]:
    """The consistent minimiser of ``data.value(z) + ρ ‖z − z₀‖²`` (see the module), and how
    (one :class:`Program` solve).

    Parameters
    ----------
    data : LeastSquares
    rho : float
        ≥ 0, dimensionless.
    z0 : ndarray (p,)
        The scaled prior.
    nb : int
        Bodies: the first 10 nb entries of z.
    bounded : ndarray of bool (p,)
        The entries that must be ≥ 0.
    """
    return Program(len(z0), nb, bounded, margin).solve(data, rho, z0)


def fit_consistent(train: LeastSquares, held_out: LeastSquares | None, everything: LeastSquares,
                   z0: NDArray[np.float64], nb: int, bounded: NDArray[np.bool_],
                   rho: float | None = None) -> ConsistentSolution:
    """ρ by held-out validation (or the given one), then the solve on all the data.

    ``train``, ``held_out`` and ``everything`` share one normalisation c (build them with
    ``c=everything.c``); without ``held_out`` (nothing held out) and without ``rho``, ρ is
    1e-4, the grid's middle.
    """
    scores: dict[float, float] = {}
    program = Program(len(z0), nb, bounded)
    if rho is None and held_out is not None:
        for value in RHO_GRID:
            scores[value] = held_out.value(program.solve(train, value, z0)[0])
        best = min(scores.values())
        rho = min(k for k, v in scores.items() if v <= (1 + SCORE_TOLERANCE) * best)
    elif rho is None:
        rho = 1e-4
    z, method = program.solve(everything, float(rho), z0)
    return ConsistentSolution(z=z, rho=float(rho), method=method, validation=scores)


def _inside(z: NDArray[np.float64], nb: int, margin: float) -> NDArray[np.float64]:
    """z with every body's scaled pseudo-inertia's eigenvalues raised to ``2·margin``."""
    z = z.copy()
    for i in range(nb):
        w, V = np.linalg.eigh(pseudo_inertia(z[10 * i:10 * i + 10]))
        z[10 * i:10 * i + 10] = from_pseudo_inertia((V * np.maximum(w, 2 * margin)) @ V.T)
    return z


def _affine(M: NDArray[np.float64], target: NDArray[np.float64], zero: NDArray[np.bool_]):
    """A point z_p and an orthonormal basis N (p, k) of ``{z : M z = target (least squares),
    z[zero] = 0}``."""
    p = M.shape[1]
    A = np.vstack([M, np.eye(p)[zero]])
    b = np.concatenate([target, np.zeros(int(zero.sum()))])
    U, s, Vt = np.linalg.svd(A, full_matrices=True)
    k = int(np.sum(s > max(A.shape) * np.finfo(float).eps * (s[0] if len(s) else 0.0)))
    return Vt[:k].T @ ((U[:, :k].T @ b) / s[:k]), Vt[k:].T


def nearest_consistent(M: NDArray[np.float64], target: NDArray[np.float64], z0: NDArray[np.float64], nb: int,
                       bounded: NDArray[np.bool_]) -> tuple[NDArray[np.float64], bool, str]:
    """The consistent z nearest z₀ with ``M z = target`` if one exists (met True), else the
    consistent z of least ``‖M z − target‖``, z₀ breaking ties (met False); and how.

    Exact equality by construction: z = z_p + N y with N a basis of M's null space."""
    import cvxpy as cp  # deferred: cvxpy, slow to import (0.8 s), only for the consistent solve

    zp, N = _affine(M, target, np.zeros(len(z0), bool))
    guess = zp + N @ (N.T @ (z0 - zp))  # the projection of z₀ onto the affine set
    if is_consistent(guess, nb, bounded, 2 * MARGIN):
        return guess, True, "closed form"
    y = cp.Variable(N.shape[1])
    z = zp + N @ y
    # twice the margin: an inaccurate end stays inside the cone without a correction that would
    # break the equality
    problem = cp.Problem(cp.Minimize(cp.sum_squares(z - z0)), _constraints(z, nb, bounded, 2 * MARGIN))
    status = _run(problem)
    if status in ("optimal", "optimal_inaccurate") and y.value is not None:
        found = zp + N @ np.asarray(y.value)
        zero = bounded & (found <= 1e-6 * max(1.0, float(np.abs(found).max())))
        if np.any(zero):  # polish: those held at zero, the rest the projection (exact)
            zq, Nq = _affine(M, target, zero)
            polished = zq + Nq @ (Nq.T @ (z0 - zq))
            if np.linalg.norm(M @ polished - target) <= 1e-9 * max(1.0, float(np.linalg.norm(target))) and \
                    is_consistent(polished, nb, bounded, MARGIN):
                return polished, True, status + ", polished"
        found[bounded] = np.maximum(found[bounded], 0.0)
        if not is_consistent(found, nb, bounded, 0.5 * MARGIN):  # too inaccurate an end: made consistent
            found = _inside(found, nb, MARGIN)
        return found, True, status
    data = LeastSquares.from_matrix(M, target)
    solution, status = solve(data, 1e-9, z0, nb, bounded)
    return solution, False, status
