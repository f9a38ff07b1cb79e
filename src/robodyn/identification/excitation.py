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
from numpy.typing import ArrayLike
from scipy.optimize import minimize

from .. import interrupt
from ..checks import in_range, is_int, is_real
from ..errors import SettingsError
from ..parallel import single_threaded_blas
from ..robots.base import Robot
from ..trajectories import Trajectory
from .fourier import (
    ExcitationLimits,
    FourierTrajectory,
    limits_from_robot,
    paper_box,
)
from .regressor import (
    BaseParameters,
    base_parameters,
    condition_number,
    pinocchio_model,
    regressor,
)
from .excitation_search import Objective, linear_limits, make_feasible, random_start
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


def optimise_excitation(
    robot: Robot, limits: ExcitationLimits, *, harmonics: int = 5, period: float = 10.0, samples: int = 100,
    eval_samples: int = 1000, starts: int = DEFAULT_STARTS, seed: int = 0, time_budget: float | None = None,
    max_iter: int = 200, armature: bool = True, viscous: bool = True, coulomb: bool = True,
    progress: Callable[[int, int, float], None] | None = None,
) -> tuple[FourierTrajectory, ExcitationInfo]:
    """A Fourier excitation that minimises the condition number of the base regressor.

    The objective, its gradient, the constraints and the feasibility step are those of
    :mod:`robodyn.identification.excitation_search`, whose docstring says why they are so.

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
    L = int(harmonics)
    kwargs = dict(armature=flags[0], viscous=flags[1], coulomb=flags[2])
    with single_threaded_blas():
        # The structural base does not depend on the trajectory, nor (so that figures of
        # different seeds compare) on the seed.
        base = structural_base(robot, limits, **kwargs)
        best, records, reason = _run_starts(robot, limits, base, L, period, samples, eval_samples, starts, seed,
                                            max_iter, deadline, flags, progress)
    settings = dict(harmonics=L, period=float(period), samples=int(samples),
                    eval_samples=int(eval_samples), starts=int(starts), seed=int(seed),
                    max_iter=int(max_iter), time_budget=time_budget, **kwargs)
    info = ExcitationInfo(condition_number=best[0], start_condition_number=best[2],
                          starts=records, wall_time=time.perf_counter() - start_time,
                          reason=reason, base=base, settings=settings)
    return best[1], info


def _run_starts(robot: Robot, limits: ExcitationLimits, base: BaseParameters, L: int, period: float,
                samples: int, eval_samples: int, starts: int, seed: int, max_iter: int, deadline: float,
                flags: tuple[bool, bool, bool], progress: Callable[[int, int, float], None] | None,
                ) -> tuple[tuple[float, FourierTrajectory, float], list[dict[str, Any]], str]:
    """SLSQP from each random start until the starts or the time (``deadline``, of
    ``time.perf_counter``) run out: the best (condition number, trajectory, its start's
    condition number), every start's record and why the search ended."""
    n = robot.n
    kwargs = dict(armature=flags[0], viscous=flags[1], coulomb=flags[2])
    if samples * n < 2 * base.rank:
        raise SettingsError(
            f"<argument>: samples = {samples} gives {samples * n} regressor rows for "
            f"{base.rank} base parameters; fix: use samples >= {-(-2 * base.rank // n)}"
        )
    t = np.arange(samples) * period / samples
    t_eval = np.arange(eval_samples) * period / eval_samples
    objective = Objective(robot, base, t, L, period, flags)
    A, lo, hi = linear_limits(limits, t, L, period, math.cos(math.pi * L / samples))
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
        x0 = random_start(np.random.default_rng([int(seed), start]), limits, L, period)
        res = minimize(objective, x0, jac=True, method="SLSQP", constraints=[constraint],
                       callback=stop_at_deadline, options={"maxiter": int(max_iter)})
        x = res.x if np.all(np.isfinite(res.x)) else x0
        q0, C, shrink = make_feasible(x[:n], x[n:].reshape(2 * L, n), limits, period,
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
    return best, records, reason


def _check_settings(robot: Robot, limits: ExcitationLimits, harmonics: int, period: float,
                    samples: int, eval_samples: int, starts: int, time_budget: float | None,
                    max_iter: int) -> None:
    def bad(what: str, value: Any, fix: str) -> SettingsError:
        return SettingsError(f"<argument>: {what} = {value!r}; fix: {fix}")

    if not isinstance(limits, ExcitationLimits):
        raise bad("limits", type(limits).__name__, "pass ExcitationLimits (see paper_box)")
    if limits.n != robot.n:
        raise bad("limits.n", limits.n, f"give one limit per joint ({robot.n})")
    if not (is_int(harmonics, numpy=False) and 1 <= harmonics <= 100):
        raise bad("harmonics", harmonics, "use an integer 1 … 100")
    if not (is_real(period) and in_range(period, 0, low_open=True, finite=True)):
        raise bad("period", period, "use a finite period > 0 in s")
    for what, value, least in (("samples", samples, 4 * harmonics + 1),
                               ("eval_samples", eval_samples, 4 * harmonics + 1),
                               ("starts", starts, 1), ("max_iter", max_iter, 1)):
        if not (is_int(value, numpy=False) and value >= least):
            raise bad(what, value, f"use an integer >= {least}")
    if time_budget is not None and not (math.isfinite(time_budget) and time_budget > 0):
        raise bad("time_budget", time_budget, "use a number of seconds > 0, or None")
