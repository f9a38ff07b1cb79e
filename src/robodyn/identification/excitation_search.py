"""The search behind :func:`robodyn.identification.excitation.optimise_excitation`: its
objective with an exact gradient, its linear constraints, its random starts and the step
that makes a result feasible for every t.

Units: SI and radians (s, rad, rad/s, rad/s², N·m).

Objective: ``log cond(Y_base)`` over `samples` equispaced samples of one period, with
Y_base the rigid-body, armature, viscous and Coulomb columns (switchable) in SI units,
unscaled, and its base columns found once by
:func:`~robodyn.identification.excitation.structural_base` (the structural base does not
depend on the trajectory). The log has the same minimiser as cond but a
scale-free gradient, which keeps the quasi-Newton model sane when cond starts in the
hundreds; maximising log det (D-optimality) would optimise a different figure (the
volume of the confidence ellipsoid) from the one the issue measures, and cond is
what makes a least-squares fit sensitive to noise. The gradient is exact (see
:class:`Objective`): one evaluation with it costs about 5 ms for the PUMA at 100
samples, against about 0.2 s for finite differences.

Constraints are linear in ``x = (q0, a, b)``: the position box, ``|qd| <= qd_max`` and
``|qdd| <= qdd_max`` at the samples, tightened by ``cos(π L / samples)`` (the worst
overshoot of the top harmonic between samples). SLSQP solves each start: it handles
the thousands of linear inequalities (3600 for the PUMA at 100 samples) and the
non-smooth extreme singular values better than a quadratic penalty with L-BFGS-B or
BFGS (measured on the PUMA 560, three starts: cond 35–47 against 46–80; the
penalty's line searches stall). The result is then
made feasible for *every* t (:func:`make_feasible`: each joint's harmonics shrink
if needed, checked on a fine grid with a Bernstein margin; in practice it shrinks
nothing or a few per cent), and its condition number is measured on `eval_samples`
samples. q0 is free (the starts centre the motion in the box). Each start is a
local optimum (35–56 for the PUMA); more starts buy a little (PUMA, seed 0: 8 starts
39.0 in 20 s of CPU, 16 starts 38.2 in 66 s, one core, 2026-12-22).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..robots.base import Robot
from .fourier import ExcitationLimits, fourier_basis
from .regressor import BaseParameters, pinocchio_model, regressor_batch

__all__ = ["Objective", "linear_limits", "make_feasible", "random_start"]


class Objective:
    """``log cond`` of the base regressor on a sample grid, and its exact gradient.

    With ``W = U Σ Vᵀ`` and simple extreme singular values, ``d log σ_j = u_jᵀ dW v_j / σ_j``
    (Magnus & Neudecker).
    For sample k, ``u_kᵀ (∂Y_k/∂x) v`` is the derivative of ``u_kᵀ τ(x; π = v)``, the
    inverse dynamics of a robot whose parameters are the singular vector v, which
    Pinocchio's analytic RNEA derivatives give. RNEA needs positive masses, so τ is
    evaluated at ``v + o`` and at ``o`` (o: 2 kg point masses) and subtracted (τ is linear
    in π). Three RNEA-derivative calls per sample replace about 4n regressor calls of finite
    differences; viscous columns add ``diag(v_viscous)`` to ∂τ/∂qd, Coulomb ones nothing.
    """

    def __init__(self, robot: Robot, base: BaseParameters, t: NDArray, harmonics: int,
                 period: float, flags: tuple[bool, bool, bool]) -> None:
        self.model = pinocchio_model(robot)
        self.data = self.model.createData()
        self.n, self.nb = robot.n, self.model.njoints - 1
        self.flags = flags
        self.Bq, self.Bqd, self.Bqdd = fourier_basis(t, harmonics, period)
        self.ind = np.array(base.independent)
        self.p = base.p
        self.offset = np.r_[2.0, np.zeros(9)]
        self.models = [pin.Model(self.model) for _ in range(3)]
        self.datas = [m.createData() for m in self.models]
        self._set_parameters(self.models[0], np.zeros(self.p))

    def trajectory(self, x: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        C = x[self.n:].reshape(-1, self.n)
        return x[: self.n] + self.Bq @ C, self.Bqd @ C, self.Bqdd @ C

    def __call__(self, x: NDArray) -> tuple[float, NDArray]:
        q, qd, qdd = self.trajectory(x)
        K, n = q.shape
        Y = regressor_batch(self.model, self.data, q, qd, qdd, self.flags)
        W = Y[:, :, self.ind].reshape(K * n, self.ind.size)
        lam, V = np.linalg.eigh(W.T @ W)  # σ² ascending: far cheaper than an SVD of W
        if not lam[0] > 1e-20 * lam[-1]:
            return 25.0, np.zeros_like(x)  # numerically rank deficient: flat and high
        # Left factors u_j / σ_j = W v_j / σ_j², signed for log σ_max - log σ_min.
        lefts, rights = [], []
        for col, sign in ((-1, 1.0), (0, -1.0)):
            v = np.zeros(self.p)
            v[self.ind] = V[:, col]
            lefts.append(sign * (W @ V[:, col]).reshape(K, n) / lam[col])
            rights.append(v)
        self._set_parameters(self.models[1], rights[0])
        self._set_parameters(self.models[2], rights[1])
        g = np.zeros((3, K, n))
        rd = pin.computeRNEADerivatives
        m0, m1, m2 = self.models
        d0, d1, d2 = self.datas
        u1, u2 = lefts
        for k in range(K):
            z = rd(m0, d0, q[k], qd[k], qdd[k])
            a = rd(m1, d1, q[k], qd[k], qdd[k])
            b = rd(m2, d2, q[k], qd[k], qdd[k])
            for j in range(3):
                g[j, k] = u1[k] @ (a[j] - z[j]) + u2[k] @ (b[j] - z[j])
        if self.flags[1]:
            off = 10 * self.nb + self.n * self.flags[0]
            g[1] += u1 * rights[0][off: off + n] + u2 * rights[1][off: off + n]
        gC = self.Bq.T @ g[0] + self.Bqd.T @ g[1] + self.Bqdd.T @ g[2]
        return 0.5 * math.log(lam[-1] / lam[0]), np.concatenate([g[0].sum(axis=0), gC.ravel()])

    def _set_parameters(self, model: pin.Model, v: NDArray) -> None:
        rigid = v[: 10 * self.nb].reshape(self.nb, 10)
        for i in range(self.nb):
            model.inertias[i + 1] = pin.Inertia.FromDynamicParameters(rigid[i] + self.offset)
        arm = v[10 * self.nb: 10 * self.nb + self.n] if self.flags[0] else np.zeros(self.n)
        model.armature = np.array(arm)


def linear_limits(limits: ExcitationLimits, t: NDArray, harmonics: int, period: float,
                   margin: float) -> tuple[NDArray, NDArray, NDArray]:
    """``lo <= A x <= hi`` for the position, speed and acceleration at times t."""
    q_min, q_max, qd_max, qdd_max = limits.arrays()
    n, L2 = limits.n, 2 * harmonics
    bases = fourier_basis(t, harmonics, period)
    centre, half = (q_max + q_min) / 2, (q_max - q_min) / 2
    blocks, lo, hi = [], [], []
    for i in range(n):
        for B, c, h, with_q0 in zip(bases, (centre[i], 0.0, 0.0),
                                    (half[i], qd_max[i], qdd_max[i]), (True, False, False)):
            A = np.zeros((t.size, n + L2 * n))
            A[:, n + i:: n] = B
            if with_q0:
                A[:, i] = 1.0
            blocks.append(A)
            lo.append(np.full(t.size, c - margin * h))
            hi.append(np.full(t.size, c + margin * h))
    return np.vstack(blocks), np.concatenate(lo), np.concatenate(hi)


def make_feasible(q0: NDArray, C: NDArray, limits: ExcitationLimits, period: float,
                   grid: int) -> tuple[NDArray, NDArray, NDArray]:
    """Shrink each joint's harmonics (``C[:, i] *= s_i <= 1``) so that the limits hold for
    every t, not only on a grid.

    On ``grid`` equispaced samples the bounds are tightened by ``1 - π L / grid``: by
    Bernstein's inequality (``|p'| <= L ω_f max|p|`` for a trigonometric polynomial p of
    degree L) a polynomial within ``(1 - π L / grid) h`` at every sample stays within h
    between them. q0 is first clipped into the tightened box.
    """
    q_min, q_max, qd_max, qdd_max = limits.arrays()
    L = C.shape[0] // 2
    m = 1.0 - math.pi * L / grid
    centre, half = (q_max + q_min) / 2, m * (q_max - q_min) / 2
    q0 = np.clip(q0, centre - half, centre + half)
    Bq, Bqd, Bqdd = fourier_basis(np.arange(grid) * period / grid, L, period)
    osc, qd, qdd = Bq @ C, Bqd @ C, Bqdd @ C
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(osc > 0, (centre + half - q0) / osc,
                        np.where(osc < 0, (centre - half - q0) / osc, np.inf))
        s = np.minimum.reduce([np.ones(limits.n), room.min(axis=0),
                               m * qd_max / np.abs(qd).max(axis=0),
                               m * qdd_max / np.abs(qdd).max(axis=0)])
    s = np.clip(np.nan_to_num(s, nan=1.0), 0.0, 1.0)
    return q0, C * s, s


def random_start(rng: np.random.Generator, limits: ExcitationLimits, harmonics: int,
                  period: float, fill: float = 0.9) -> NDArray:
    """Normal random coefficients, scaled per joint to `fill` of its tightest limit, and
    q0 centring the motion in the position box."""
    n = limits.n
    C = rng.standard_normal((2 * harmonics, n))
    q_min, q_max, qd_max, qdd_max = limits.arrays()
    Bq, Bqd, Bqdd = fourier_basis(np.arange(512) * period / 512, harmonics, period)
    osc = Bq @ C
    lo, hi = osc.min(axis=0), osc.max(axis=0)
    s = fill * np.minimum.reduce([(q_max - q_min) / (hi - lo),
                                  qd_max / np.abs(Bqd @ C).max(axis=0),
                                  qdd_max / np.abs(Bqdd @ C).max(axis=0)])
    q0 = (q_max + q_min) / 2 - s * (hi + lo) / 2
    return np.concatenate([q0, (C * s).ravel()])
