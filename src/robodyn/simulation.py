"""Closed-loop simulation of a robot under a controller, sampled into a Dataset.

Units: time in s, q in rad, q̇ in rad/s, τ in N·m.

The controller is evaluated at each sampling instant t_k = k·Tp and its torque τ(k) is held
constant over [t_k, t_k + Tp) (a zero-order hold), so τ(k) is the torque that moves q(k) to
q(k+1). The plant is integrated with fixed-step classic RK4 on ``substeps`` steps per
sampling period: the run is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from .progress import progress_bar

from ._version import __version__
from .data import Dataset
from . import interrupt
from .errors import SettingsError, SimulationError
from .robot_match import identity

#: Most samples one simulation makes (10⁷: 28 hours at 100 Hz, 1.4 GB of q, τ and q̇ for 6 joints).
MAX_SAMPLES = 10**7

__all__ = ["TRACKING_TOLERANCE_DEG", "Measurement", "SimulationError", "simulate", "tracking_error_deg"]

#: How closely a simulated robot should follow its reference, degrees (max |q − q_d|).
TRACKING_TOLERANCE_DEG = 0.5


def tracking_error_deg(dataset, reference) -> np.ndarray:
    """Per-joint worst tracking error ``max_k |q(k) − q_d(t_k)|`` of a dataset, degrees.

    Parameters
    ----------
    dataset : Dataset
        ``t`` (N,) s and ``q`` (N, n) rad, e.g. from :func:`simulate` (its recorded q, so
        with any measurement noise; ``meta["tracking_error_deg"]`` is the noise-free value).
    reference : Trajectory or array_like, shape (N, n)
        The reference (``evaluate(t)`` gives q_d), or q_d itself, rad.

    Returns
    -------
    error : ndarray, shape (n,)
        Degrees (for a prismatic joint: its error in m times 180/π).
    """
    q = np.asarray(dataset.q, dtype=float)
    evaluate = getattr(reference, "evaluate", None)
    q_d = np.asarray(evaluate(np.asarray(dataset.t, dtype=float))[0] if callable(evaluate) else reference,
                     dtype=float)
    if q_d.shape != q.shape:
        raise SettingsError(f"<array>: the reference has shape {q_d.shape} but the data's q has shape {q.shape}; "
                            "fix: pass the reference the data were made with")
    return np.rad2deg(np.abs(q - q_d).max(axis=0))


@dataclass(frozen=True)
class Measurement:
    """How the recorded joint positions are measured (off by default).

    Only the recorded q is affected; the controller sees the true state, so that the
    dataset's noise can be varied without changing the motion.

    Parameters
    ----------
    noise_std : float
        Standard deviation of white Gaussian noise added to q, rad.
    quantum : float
        Encoder resolution, rad: recorded q is rounded to a multiple of it (0: off).
    seed : int
        Seed of the noise generator.
    """

    noise_std: float = 0.0
    quantum: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0):
            raise SettingsError(f"noise_std must be a non-negative number of rad, got {self.noise_std}")
        if not (np.isfinite(self.quantum) and self.quantum >= 0):
            raise SettingsError(f"quantum must be a non-negative number of rad, got {self.quantum}")

    def apply(self, q: np.ndarray) -> np.ndarray:
        """Return the measured copy of q (N, n)."""
        measured = np.array(q, dtype=float)
        if self.noise_std > 0:
            measured += np.random.default_rng(self.seed).normal(0.0, self.noise_std, measured.shape)
        if self.quantum > 0:
            measured = np.round(measured / self.quantum) * self.quantum
        return measured


class _NonFinite(ArithmeticError):
    """An RK4 stage reached a non-finite state (raised only when diagnosing a failed step)."""


def _checked(fd):
    def checked_fd(q, qd, tau):
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise _NonFinite
        return fd(q, qd, tau)

    return checked_fd


def _rk4_hold(robot, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float, steps: int,
              check: bool = False):
    """Integrate q̈ = FD(q, q̇, τ) with τ held, ``steps`` RK4 steps of ``dt``.

    With ``check`` every stage state is tested for finiteness first (raising ``_NonFinite``);
    that costs time, so it is used only to diagnose a step that failed.
    """
    fd = _checked(robot.forward_dynamics) if check else robot.forward_dynamics
    for _ in range(steps):
        a1 = fd(q, qd, tau)
        q2, qd2 = q + 0.5 * dt * qd, qd + 0.5 * dt * a1
        a2 = fd(q2, qd2, tau)
        q3, qd3 = q + 0.5 * dt * qd2, qd + 0.5 * dt * a2
        a3 = fd(q3, qd3, tau)
        q4, qd4 = q + dt * qd3, qd + dt * a3
        a4 = fd(q4, qd4, tau)
        q = q + dt / 6.0 * (qd + 2.0 * qd2 + 2.0 * qd3 + qd4)
        qd = qd + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q, qd


def simulate(
    robot,
    trajectory,
    controller,
    *,
    Tp: float = 0.01,
    T: float = 10.0,
    substeps: int = 10,
    measurement: Measurement | None = None,
    q0: np.ndarray | None = None,
    qd0: np.ndarray | None = None,
    progress: bool | None = None,
    meta: dict | None = None,
) -> Dataset:
    """Simulate ``robot`` tracking ``trajectory`` under ``controller``.

    Parameters
    ----------
    robot : Robot
        The plant.
    trajectory : Trajectory
        The reference; its ``n`` must equal ``robot.n``.
    controller : Controller
        Evaluated once per sample; its torque is held over the sampling period.
    Tp : float
        Sampling time, s.
    T : float
        Duration, s: ``N = round(T / Tp)`` samples at ``t = 0, Tp, …, (N−1)·Tp``.
    substeps : int
        RK4 steps per sampling period.
    measurement : Measurement, optional
        Noise and quantisation of the recorded q (off by default).
    q0, qd0 : ndarray, shape (n,), optional
        Initial state; default the reference at t = 0.
    progress : bool, optional
        Show a progress bar; default only on a terminal.
    meta : dict, optional
        Extra metadata merged into the dataset's ``meta``.

    Returns
    -------
    Dataset
        ``t`` (N,), ``q`` (N, n) rad, ``tau`` (N, n) N·m, ``meta`` with every setting and
        ``"tracking_error_deg"``: the per-joint max |q − q_d| of the true motion (before
        any measurement noise), degrees.

    Raises
    ------
    ValueError
        On inconsistent sizes or non-positive times.
    SimulationError
        If the closed loop diverges.
    """
    n_samples = _sample_count(Tp, T, substeps)
    if trajectory.n != robot.n:
        raise SettingsError(f"the trajectory has {trajectory.n} joints but the robot has {robot.n}")
    substeps = int(substeps)
    t = np.arange(n_samples) * Tp
    q_ref, qd_ref, qdd_ref = trajectory.evaluate(t)
    q = np.array(q_ref[0] if q0 is None else q0, dtype=float)
    qd = np.array(qd_ref[0] if qd0 is None else qd0, dtype=float)
    if q.shape != (robot.n,) or qd.shape != (robot.n,):
        raise SettingsError(f"q0 and qd0 must have shape ({robot.n},)")
    q_log, tau_log = _closed_loop(robot, controller, t, (q_ref, qd_ref, qdd_ref), q, qd, Tp / substeps, substeps,
                                  progress)
    tracking = np.rad2deg(np.abs(q_log - q_ref).max(axis=0))
    if measurement is not None:
        q_log = measurement.apply(q_log)
    info = _meta(robot, controller, trajectory, Tp, T, substeps, measurement, tracking)
    if meta:
        info.update(meta)
    return Dataset(t=t, q=q_log, tau=tau_log, meta=info)


def _sample_count(Tp: float, T: float, substeps: int) -> int:
    """``N = round(T / Tp)``, refused unless Tp, T and substeps are positive and 3 <= N <= MAX_SAMPLES."""
    if not (Tp > 0 and T > 0):
        raise SettingsError(f"Tp and T must be positive, got Tp={Tp}, T={T}")
    if int(substeps) < 1:
        raise SettingsError(f"substeps must be at least 1, got {substeps}")
    n_samples = int(round(T / Tp)) if T / Tp < 10 * MAX_SAMPLES else 10 * MAX_SAMPLES
    if n_samples < 3:
        raise SettingsError(f"T/Tp gives {n_samples} samples, and at least 3 are needed; fix: raise T or lower Tp")
    if n_samples > MAX_SAMPLES:
        raise SettingsError(f"T = {T:.4g} s at Tp = {Tp:g} s is more than {MAX_SAMPLES} samples; fix: simulate a "
                            "shorter duration (a trajectory file's period sets it unless --duration is given)")
    return n_samples


def _closed_loop(robot, controller, t: np.ndarray, reference: tuple[np.ndarray, np.ndarray, np.ndarray],
                 q: np.ndarray, qd: np.ndarray, dt: float, substeps: int,
                 progress: bool | None) -> tuple[np.ndarray, np.ndarray]:
    """The recorded q (N, n) rad and the held torque (N, n) N·m of the loop from (q, qd):
    the controller once per sample, RK4 ``substeps`` times in between (step ``dt`` s)."""
    q_ref, qd_ref, qdd_ref = reference
    n_samples = t.size
    q_log = np.empty((n_samples, robot.n))
    tau_log = np.empty((n_samples, robot.n))
    bar = progress_bar(range(n_samples), desc="simulate", unit="sample", leave=False,
               disable=None if progress is None else not progress)
    diverged = ("the closed loop diverged at t = {:.3f} s (non-finite state or torque); "
                "lower the controller gains or Tp")
    # Overflow on the way to divergence is detected and reported below, not warned about.
    with np.errstate(over="ignore", invalid="ignore"):
        for k in bar:
            interrupt.check()  # between samples: the record is never handed back half built
            tau = np.asarray(controller.torque(t[k], q, qd, q_ref[k], qd_ref[k], qdd_ref[k]), dtype=float)
            if tau.shape != (robot.n,):
                raise SettingsError(f"the controller returned a torque of shape {tau.shape}; expected ({robot.n},)")
            if not np.all(np.isfinite(tau)) or not np.all(np.isfinite(q)):
                raise SimulationError(diverged.format(t[k]))
            q_log[k] = q
            tau_log[k] = tau
            try:
                q_next, qd_next = _rk4_hold(robot, q, qd, tau, dt, substeps)
            except (ValueError, ArithmeticError) as exc:
                # A plant in scalar arithmetic (math.cos(inf)) raises where NumPy gives NaN:
                # redo the step checking every stage to tell divergence from a real error.
                try:
                    _rk4_hold(robot, q, qd, tau, dt, substeps, check=True)
                except _NonFinite:
                    raise SimulationError(diverged.format(t[k])) from exc
                raise
            q, qd = q_next, qd_next
    return q_log, tau_log


def _meta(robot, controller, trajectory, Tp: float, T: float, substeps: int, measurement: Measurement | None,
          tracking: np.ndarray) -> dict:
    """The dataset's ``meta``: every setting of the run and its tracking error (deg)."""
    return {
        "robodyn_version": __version__,
        "robot": robot.describe(),
        "robot_identity": _identity(robot),
        "controller": controller.describe(),
        "trajectory": trajectory.describe(),
        "Tp": Tp,
        "T": T,
        "substeps": substeps,
        "measurement": None if measurement is None else {
            "noise_std": measurement.noise_std,
            "quantum": measurement.quantum,
            "seed": measurement.seed,
        },
        "source": "simulation",
        "tracking_error_deg": tracking.tolist(),
    }


def _identity(robot) -> dict:
    """The robot's own name, n and joint names (:func:`robodyn.robot_match.identity`)."""
    return identity(robot)
