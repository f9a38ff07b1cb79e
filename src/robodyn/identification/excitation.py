"""Excitation trajectories that minimise the condition number of the base regressor.

Units: SI and radians (s, rad, rad/s, rad/s², N·m).

:func:`optimise_excitation` chooses the Fourier coefficients of a
:class:`~robodyn.identification.fourier.FourierTrajectory` (re-exported here, with
:class:`ExcitationLimits`, :func:`paper_box`, :func:`limits_from_robot` and the file
functions :func:`save_trajectory`, :func:`load_trajectory`) that minimise the condition
number of the base regressor (:mod:`robodyn.identification.regressor`) inside a box.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from .. import interrupt
from ..errors import SettingsError
from ..parallel import single_threaded_blas
from ..robots.base import Robot
from ..trajectories import Trajectory
from .fourier import (
    ExcitationLimits,
    FourierTrajectory,
    fourier_basis,
    limits_from_robot,
    paper_box,
)
from .regressor import (
    BaseParameters,
    base_parameters,
    condition_number,
    pinocchio_model,
    regressor,
    regressor_batch,
)
from .trajectory_file import load_trajectory, save_trajectory

__all__ = [
    "ExcitationInfo",
    "ExcitationLimits",
    "FourierTrajectory",
    "limits_from_robot",
    "load_trajectory",
    "optimise_excitation",
    "paper_box",
    "save_trajectory",
    "structural_base",
    "trajectory_condition_number",
]

#: Optimiser starts of :func:`optimise_excitation` (and ``robodyn excite``) by default: a
#: fixed number, so that the same seed gives the same excitation on any machine.
DEFAULT_STARTS = 8


def structural_base(
    robot: Robot, limits: ExcitationLimits, *, seed: int = 0, states: int | None = None,
    armature: bool = True, viscous: bool = True, coulomb: bool = True,
) -> BaseParameters:
    """Base parameters from random states drawn uniformly in the limits' box.

    Independent random q, qd, qdd excite every combination the structure allows, so the
    base found is the robot's structural one: no trajectory has more identifiable
    combinations. `states` defaults to ``max(200, 10 p / n)`` (p columns of Y).
    """
    rng = np.random.default_rng([int(seed), 0xBA5E])
    q_min, q_max, qd_max, qdd_max = limits.arrays()
    n = robot.n
    if limits.n != n:
        raise SettingsError(
            f"<argument>: the limits have {limits.n} joints but {robot.name} has {n}; "
            "fix: give one limit per joint"
        )
    p = 10 * (pinocchio_model(robot).njoints - 1) + n * (armature + viscous + coulomb)
    N = states if states is not None else max(200, 10 * p // n)
    q = rng.uniform(q_min, q_max, (N, n))
    qd = rng.uniform(-qd_max, qd_max, (N, n))
    qdd = rng.uniform(-qdd_max, qdd_max, (N, n))
    Y = regressor(robot, q, qd, qdd, armature=armature, viscous=viscous, coulomb=coulomb)
    return base_parameters(Y)


def trajectory_condition_number(
    robot: Robot, trajectory: Trajectory, base: BaseParameters, t: ArrayLike,
    *, armature: bool = True, viscous: bool = True, coulomb: bool = True,
) -> float:
    """Condition number (SI, unscaled) of the base regressor sampled at times `t` (s)."""
    q, qd, qdd = trajectory.evaluate(np.asarray(t, dtype=float).reshape(-1))
    Y = regressor(robot, q, qd, qdd, armature=armature, viscous=viscous, coulomb=coulomb)
    return condition_number(base.select(Y))


@dataclass(frozen=True, eq=False)
class ExcitationInfo:
    """What :func:`optimise_excitation` did.

    Attributes
    ----------
    condition_number : float
        Of the returned trajectory's base regressor at `eval_samples` samples per period.
    start_condition_number : float
        Of the same start before optimisation (same sampling).
    starts : list of dict
        Per start run: ``{"start", "initial", "final", "iterations", "shrink", "message"}``.
    wall_time : float
        s.
    reason : str
        ``"all starts done"`` or ``"time budget reached"`` (then fewer starts ran, or the
        last was cut short, and the result depends on the machine's speed).
    base : BaseParameters
        The base columns used.
    settings : dict
        Harmonics, period, samples, eval_samples, starts, seed, max_iter, time_budget.
    """

    condition_number: float
    start_condition_number: float
    starts: list[dict[str, Any]]
    wall_time: float
    reason: str
    base: BaseParameters
    settings: dict[str, Any] = field(default_factory=dict)


class _Objective:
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


def _linear_limits(limits: ExcitationLimits, t: NDArray, harmonics: int, period: float,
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


def _make_feasible(q0: NDArray, C: NDArray, limits: ExcitationLimits, period: float,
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


def _random_start(rng: np.random.Generator, limits: ExcitationLimits, harmonics: int,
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


def optimise_excitation(
    robot: Robot,
    limits: ExcitationLimits,
    *,
    harmonics: int = 5,
    period: float = 10.0,
    samples: int = 100,
    eval_samples: int = 1000,
    starts: int = DEFAULT_STARTS,
    seed: int = 0,
    time_budget: float | None = None,
    max_iter: int = 200,
    armature: bool = True,
    viscous: bool = True,
    coulomb: bool = True,
    progress: Callable[[int, int, float], None] | None = None,
) -> tuple[FourierTrajectory, ExcitationInfo]:
    """A Fourier excitation that minimises the condition number of the base regressor.

    Objective: ``log cond(Y_base)`` over `samples` equispaced samples of one period, with
    Y_base the rigid-body, armature, viscous and Coulomb columns (switchable) in SI units,
    unscaled, and its base columns found once by :func:`structural_base` (the structural
    base does not depend on the trajectory). The log has the same minimiser as cond but a
    scale-free gradient, which keeps the quasi-Newton model sane when cond starts in the
    hundreds; maximising log det (D-optimality) would optimise a different figure (the
    volume of the confidence ellipsoid) from the one the issue measures, and cond is
    what makes a least-squares fit sensitive to noise. The gradient is exact (see
    :class:`_Objective`): one evaluation with it costs about 5 ms for the PUMA at 100
    samples, against about 0.2 s for finite differences.

    Constraints are linear in ``x = (q0, a, b)``: the position box, ``|qd| <= qd_max`` and
    ``|qdd| <= qdd_max`` at the samples, tightened by ``cos(π L / samples)`` (the worst
    overshoot of the top harmonic between samples). SLSQP solves each start: it handles
    the thousands of linear inequalities (3600 for the PUMA at 100 samples) and the
    non-smooth extreme singular values better than a quadratic penalty with L-BFGS-B or
    BFGS (measured on the PUMA 560, three starts: cond 35–47 against 46–80; the
    penalty's line searches stall). The result is then
    made feasible for *every* t (:func:`_make_feasible`: each joint's harmonics shrink
    if needed, checked on a fine grid with a Bernstein margin; in practice it shrinks
    nothing or a few per cent), and its condition number is measured on `eval_samples`
    samples. q0 is free (the starts centre the motion in the box). Each start is a
    local optimum (35–56 for the PUMA); more starts buy a little (PUMA, seed 0: 8 starts
    39.0 in 20 s of CPU, 16 starts 38.2 in 66 s, one core, 2026-12-22).

    Parameters
    ----------
    robot : Robot
        A robot with a Pinocchio model.
    limits : ExcitationLimits
        The box (one entry per joint).
    harmonics : int
        L (1 … 100).
    period : float
        s; also the trajectory's duration of interest.
    samples : int
        Samples per period during optimisation (cost is linear in it).
    eval_samples : int
        Samples per period for the reported condition number (1000: Tp = period / 1000).
    starts : int
        Random starts (seeded by ``(seed, start)``); the best result is returned.
    seed : int
        Seed of the starts (the base is found from :func:`structural_base`'s default seed).
    time_budget : float or None
        s of wall time; no new start begins after it and a running one stops early. None
        (the default): no limit, and the result depends on `seed` and `starts` only (BLAS
        runs on one thread, so the floating-point sums do not depend on the machine's
        threads). A budget makes the result depend on the machine's speed and load: how
        many starts finish in time.
    max_iter : int
        SLSQP iterations per start.
    armature, viscous, coulomb : bool
        Regressor columns in the objective.
    progress : callable, optional
        ``progress(done, starts, best_condition_number)`` after each start.

    Returns
    -------
    trajectory : FourierTrajectory
        Inside `limits` for every t.
    info : ExcitationInfo

    Raises
    ------
    SettingsError
        Impossible settings (harmonics, period, samples, starts, budget, limits size).
    RobotError
        A robot without a Pinocchio model.
    """
    _check_settings(robot, limits, harmonics, period, samples, eval_samples, starts,
                    time_budget, max_iter)
    flags = (bool(armature), bool(viscous), bool(coulomb))
    start_time = time.perf_counter()
    deadline = math.inf if time_budget is None else start_time + float(time_budget)
    n, L = robot.n, int(harmonics)
    kwargs = dict(armature=flags[0], viscous=flags[1], coulomb=flags[2])
    with single_threaded_blas():
        # The structural base does not depend on the trajectory, nor (so that figures of
        # different seeds compare) on the seed.
        base = structural_base(robot, limits, **kwargs)
        if samples * n < 2 * base.rank:
            raise SettingsError(
                f"<argument>: samples = {samples} gives {samples * n} regressor rows for "
                f"{base.rank} base parameters; fix: use samples >= {-(-2 * base.rank // n)}"
            )
        t = np.arange(samples) * period / samples
        t_eval = np.arange(eval_samples) * period / eval_samples
        objective = _Objective(robot, base, t, L, period, flags)
        A, lo, hi = _linear_limits(limits, t, L, period, math.cos(math.pi * L / samples))
        A2, b2 = np.vstack([A, -A]), np.concatenate([-lo, hi])
        constraint = {"type": "ineq", "fun": lambda x: A2 @ x + b2, "jac": lambda x: A2}

        def stop_at_deadline(intermediate_result: Any) -> None:
            interrupt.check()  # a stop request ends the optimisation between iterations
            if time.perf_counter() > deadline:
                raise StopIteration

        best: tuple[float, FourierTrajectory, float] | None = None
        records: list[dict[str, Any]] = []
        reason = "all starts done"
        for start in range(starts):
            interrupt.check()
            if start > 0 and time.perf_counter() > deadline:
                reason = "time budget reached"
                break
            x0 = _random_start(np.random.default_rng([int(seed), start]), limits, L, period)
            res = minimize(objective, x0, jac=True, method="SLSQP", constraints=[constraint],
                           callback=stop_at_deadline, options={"maxiter": int(max_iter)})
            x = res.x if np.all(np.isfinite(res.x)) else x0
            q0, C, shrink = _make_feasible(x[:n], x[n:].reshape(2 * L, n), limits, period,
                                           grid=max(4096, 400 * L))
            trajectory = FourierTrajectory.from_coefficients(period, q0, C)
            initial = FourierTrajectory.from_coefficients(period, x0[:n], x0[n:].reshape(2 * L, n))
            c = trajectory_condition_number(robot, trajectory, base, t_eval, **kwargs)
            c0 = trajectory_condition_number(robot, initial, base, t_eval, **kwargs)
            records.append({"start": start, "initial": c0, "final": c, "iterations": int(res.nit),
                            "shrink": shrink.tolist(), "message": str(res.message)})
            if best is None or c < best[0]:
                best = (c, trajectory, c0)
            if progress is not None:
                progress(start + 1, starts, best[0])
            if time.perf_counter() > deadline and start + 1 < starts:
                reason = "time budget reached"
                break
    assert best is not None
    settings = dict(harmonics=L, period=float(period), samples=int(samples),
                    eval_samples=int(eval_samples), starts=int(starts), seed=int(seed),
                    max_iter=int(max_iter), time_budget=time_budget, **kwargs)
    info = ExcitationInfo(condition_number=best[0], start_condition_number=best[2],
                          starts=records, wall_time=time.perf_counter() - start_time,
                          reason=reason, base=base, settings=settings)
    return best[1], info


def _check_settings(robot: Robot, limits: ExcitationLimits, harmonics: int, period: float,
                    samples: int, eval_samples: int, starts: int, time_budget: float | None,
                    max_iter: int) -> None:
    def bad(what: str, value: Any, fix: str) -> SettingsError:
        return SettingsError(f"<argument>: {what} = {value!r}; fix: {fix}")

    if not isinstance(limits, ExcitationLimits):
        raise bad("limits", type(limits).__name__, "pass ExcitationLimits (see paper_box)")
    if limits.n != robot.n:
        raise bad("limits.n", limits.n, f"give one limit per joint ({robot.n})")
    if not (isinstance(harmonics, int) and 1 <= harmonics <= 100):
        raise bad("harmonics", harmonics, "use an integer 1 … 100")
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise bad("period", period, "use a finite period > 0 in s")
    for what, value, least in (("samples", samples, 4 * harmonics + 1),
                               ("eval_samples", eval_samples, 4 * harmonics + 1),
                               ("starts", starts, 1), ("max_iter", max_iter, 1)):
        if not (isinstance(value, int) and value >= least):
            raise bad(what, value, f"use an integer >= {least}")
    if time_budget is not None and not (math.isfinite(time_budget) and time_budget > 0):
        raise bad("time_budget", time_budget, "use a number of seconds > 0, or None")
