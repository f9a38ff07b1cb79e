"""Multi-step protocols: free run, closed loop with the model as the plant, control use.

Units: time in s, q in rad, q̇ in rad/s, τ in N·m; errors and deviations reported in
degrees, times in s.

Finding 5 of ``docs/paper.md``: replaying the recorded torque open loop (free run) diverges
within seconds even with the true PUMA model, because without the feedback that produced
the torque the arm falls under gravity; multi-step quality is judged in closed loop
(:func:`closed_loop`) and in use (:func:`computed_torque_tracking`). Measured here on the
paper's test trajectory (10 s): the true model replayed from the exact initial state stays
within 0.001°, but an error of 1e-9 rad/s in q̇(0) reaches 1° after about 8 s, 1e-6 rad/s
after about 5 s (errors e-fold every ~0.35 s late in the record); a planar arm without
gravity drifts only linearly. Divergence never raises here: it is reported with its time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checks import check_real
from ..control import ComputedTorque
from ..data import Dataset
from ..errors import SettingsError, check_fitted
from .plant import ModelPlant, ReplayTorque, Run, check_compatible, initial_velocity, run, substeps_from_meta

__all__ = ["DecoupledPD", "closed_loop", "computed_torque_tracking", "free_run"]

#: |q(0) − q_d(0)| below which a record is taken to start on its reference, rad.
ON_REFERENCE_ATOL = 1e-9


def _deg(a: np.ndarray) -> np.ndarray:
    return np.rad2deg(a)


class _AtRecordTimes:
    """A reference read at the record's own times: simulate's time 0 is the record's first
    stamp ``t0`` (s), so a slice of a record follows the part of the reference it recorded."""

    def __init__(self, reference: Any, t0: float):
        self.reference, self.t0 = reference, float(t0)
        self.n = reference.n

    def evaluate(self, t: Any):
        return self.reference.evaluate(np.asarray(t, dtype=float) + self.t0)

    def describe(self) -> dict[str, Any]:
        describe = getattr(self.reference, "describe", None)
        return {**(describe() if callable(describe) else {}), "t0": self.t0}


def _initial_state(dataset: Dataset, qd0: Any, reference: Any = None) -> tuple[np.ndarray, np.ndarray, str]:
    """q(0) from the data; q̇(0) given, or the reference's where the data start on it
    (robodyn's simulate starts there), else :func:`initial_velocity`."""
    q0 = np.array(dataset.q[0], dtype=float)
    if qd0 is not None:
        qd0 = np.asarray(qd0, dtype=float)
        if qd0.shape != q0.shape or not np.all(np.isfinite(qd0)):
            raise SettingsError(f"qd0 must be {q0.shape[0]} finite numbers (rad/s), got shape {qd0.shape}")
        return q0, qd0, "given"
    if reference is not None:
        q_d, qd_d, _ = reference.evaluate(np.zeros(1))  # an _AtRecordTimes: the record's first stamp
        if np.max(np.abs(q_d[0] - q0)) <= ON_REFERENCE_ATOL:
            return q0, np.array(qd_d[0], dtype=float), "reference velocity at t[0] (the data start on it)"
    return q0, initial_velocity(dataset.q, dataset.Tp), "(-3 q(0) + 4 q(1) - q(2)) / (2 Tp)"


def _deviation(result: Run, q_recorded: np.ndarray, keep_series: bool) -> dict[str, Any]:
    """Largest and mean |q_run − q_recorded| per joint (deg) over the samples before any
    divergence, and the divergence time."""
    error = _deg(np.abs(result.q - q_recorded))
    finite = np.all(np.isfinite(error), axis=1)
    shown = error[finite] if finite.any() else np.full((1, error.shape[1]), np.nan)
    out: dict[str, Any] = {"max_deviation_deg": shown.max(axis=0).tolist(),
                           "mean_deviation_deg": shown.mean(axis=0).tolist(),
                           "diverged_at_s": result.diverged_at_s}
    if result.message:
        out["message"] = result.message
    if keep_series:
        out["series"] = {"t": result.t, "q": result.q, "error_deg": error}
    return out


def free_run(model: Any, dataset: Dataset, *, threshold_deg: float = 1.0, qd0: Any = None,
             substeps: int | None = None, keep_series: bool = False) -> dict[str, Any]:
    """The model integrated open loop with the recorded torques (finding 5).

    τ(k) is replayed and held over each sample, RK4 as in :func:`robodyn.simulate`
    (``substeps`` per sample, default the data's own or 10), from q(0) and q̇(0); q̇(0) is
    ``qd0`` if given, else the second-order one-sided difference
    ``(−3q(0) + 4q(1) − q(2))/(2Tp)`` (:func:`~robodyn.protocols.plant.initial_velocity`).

    Returns
    -------
    dict
        ``time_to_threshold_s`` [n]: per joint the time (s) of the first sample whose error
        |q_run − q| exceeds ``threshold_deg`` (or the state diverged); the record's duration
        (t[N−1] − t[0], s) if never, with ``held`` [n] True there. ``Qav_deg`` [n]: the mean
        error (deg) over the samples before that time. ``max_error_deg`` [n]: the largest
        error before any divergence (deg). ``diverged_at_s``: s or None. ``threshold_deg``,
        ``qd0`` (rad/s) and ``qd0_estimate``; ``series`` (t s, q rad, error_deg) with
        ``keep_series``.
    """
    check_fitted(model)
    check_real(threshold_deg, f"threshold_deg must be a positive number of degrees, got {threshold_deg!r}",
               low=0, low_open=True)
    check_compatible(model, dataset)
    plant = ModelPlant(model)
    q0, qd0, how = _initial_state(dataset, qd0)
    steps = substeps_from_meta(dataset.meta) if substeps is None else int(substeps)
    result = run(plant, None, ReplayTorque(dataset.tau, dataset.Tp), Tp=dataset.Tp, n_samples=dataset.N,
                 q0=q0, qd0=qd0, substeps=steps)
    out = _deviation(result, dataset.q, keep_series)
    error = _deg(np.abs(result.q - dataset.q))
    exceeded = ~(error <= threshold_deg)  # NaN (diverged) counts as exceeded
    duration = round(float(dataset.t[-1] - dataset.t[0]), 9)
    times, qav, held = [], [], []
    for j in range(dataset.n):
        hits = np.flatnonzero(exceeded[:, j])
        k = int(hits[0]) if hits.size else dataset.N
        held.append(not hits.size)
        times.append(duration if not hits.size else round(float(dataset.t[k] - dataset.t[0]), 9))
        qav.append(float(error[:k, j].mean()) if k > 0 else float("nan"))
    out.pop("mean_deviation_deg")
    out["max_error_deg"] = out.pop("max_deviation_deg")
    out.update(time_to_threshold_s=times, Qav_deg=qav, held=held, threshold_deg=float(threshold_deg),
               duration_s=duration, qd0=qd0.tolist(), qd0_estimate=how)
    return out


def closed_loop(model: Any, dataset: Dataset, reference: Any, controller: Any, *, robot: Any = None,
                qd0: Any = None, substeps: int | None = None, keep_series: bool = False) -> dict[str, Any]:
    """The model as the plant under the controller that recorded the data, along its reference.

    Parameters
    ----------
    model : identified model
        Simulated as the plant through :class:`ModelPlant`.
    dataset : Dataset
        The record; the run covers its N samples at its Tp.
    reference : Trajectory
        The data's reference (see :func:`~robodyn.protocols.from_meta.reference_from_meta`),
        read at the record's own times: the run starts at ``dataset.t[0]`` on it (a slice of
        a record follows the part of the reference it recorded).
    controller : Controller
        The controller that recorded the data (built with the true robot as its model,
        :func:`~robodyn.protocols.from_meta.controller_from_meta`).
    robot : Robot, optional
        The true robot: the same run with it as the plant is the floor (the integration
        error only; ~0 for robodyn's own simulated data).
    qd0 : array_like, optional
        q̇(0), rad/s. Default: the reference's velocity at ``t[0]`` where q(0) equals the
        reference's (within 1e-9 rad: robodyn's simulate starts there), else the
        second-order one-sided difference of q.
    substeps : int, optional
        RK4 steps per sample; default the data's (meta ``substeps``) or 10.

    Returns
    -------
    dict
        ``max_deviation_deg`` [n] and ``mean_deviation_deg`` [n]: largest and mean
        |q_run − q| per joint (deg) before any divergence; ``diverged_at_s`` (s or None);
        ``qd0`` (rad/s) and ``qd0_estimate``; ``true_robot`` in the same shape when
        ``robot`` is given; ``series`` with ``keep_series``.
    """
    check_fitted(model)
    check_compatible(model, dataset)
    reference = _AtRecordTimes(reference, dataset.t[0])
    q0, qd0, how = _initial_state(dataset, qd0, reference)
    steps = substeps_from_meta(dataset.meta) if substeps is None else int(substeps)
    common = dict(Tp=dataset.Tp, n_samples=dataset.N, q0=q0, qd0=qd0, substeps=steps)
    out = _deviation(run(ModelPlant(model), reference, controller, **common), dataset.q, keep_series)
    out.update(qd0=qd0.tolist(), qd0_estimate=how)
    if robot is not None:
        out["true_robot"] = _deviation(run(robot, reference, controller, **common), dataset.q, keep_series)
    return out


def closed_loop_floor(robot: Any, dataset: Dataset, reference: Any, controller: Any, *, qd0: Any = None,
                      substeps: int | None = None) -> dict[str, Any]:
    """:func:`closed_loop`'s ``true_robot`` entry alone: the true robot as the plant (the
    floor, the same for every model on these data)."""
    reference = _AtRecordTimes(reference, dataset.t[0])
    q0, qd0, how = _initial_state(dataset, qd0, reference)
    steps = substeps_from_meta(dataset.meta) if substeps is None else int(substeps)
    result = run(robot, reference, controller, Tp=dataset.Tp, n_samples=dataset.N, q0=q0, qd0=qd0, substeps=steps)
    out = _deviation(result, dataset.q, False)
    out.update(qd0=qd0.tolist(), qd0_estimate=how)
    return out


class DecoupledPD:
    """PD control with constant decoupled inertia, no model of the bias (the 'no model' row):

    ``τ = D (q̈_d − Kd ė − Kp e)``, e = q − q_d, ``D = diag(M(q_d(0)))`` of the true robot
    at the reference's start (kg·m²), ``Kp = ω_n²`` (1/s²), ``Kd = 2ζω_n`` (1/s): the same
    gains per unit inertia as :class:`~robodyn.control.ComputedTorque`, without gravity,
    Coriolis or friction compensation.
    """

    def __init__(self, D: Any, *, omega_n: float = 20.0, zeta: float = 1.0):
        self.D = np.asarray(D, dtype=float)
        self.omega_n, self.zeta = float(omega_n), float(zeta)

    def torque(self, t, q, qd, q_d, qd_d, qdd_d):
        kp, kd = self.omega_n**2, 2.0 * self.zeta * self.omega_n
        return self.D * (qdd_d - kd * (qd - qd_d) - kp * (q - q_d))

    def describe(self) -> dict[str, Any]:
        return {"kind": "decoupled_pd", "D": self.D.tolist(), "omega_n": self.omega_n, "zeta": self.zeta}


def _tracking(result: Run, q_d: np.ndarray, keep_series: bool) -> dict[str, Any]:
    out = _deviation(result, q_d, keep_series)
    out["max_error_deg"] = out.pop("max_deviation_deg")
    out["mean_error_deg"] = out.pop("mean_deviation_deg")
    return out


def computed_torque_tracking(robot: Any, model: Any, reference: Any, *, duration: float, Tp: float,
                             omega_n: float = 20.0, zeta: float = 1.0, substeps: int = 10,
                             keep_series: bool = False, floors: bool = True) -> dict[str, Any]:
    """The true robot tracking ``reference`` under computed torque with the identified model.

    Three runs of ``duration`` s at ``Tp`` s, each starting on the reference: the plant is
    always ``robot``; the controller is ``ComputedTorque(model)`` (``model``),
    ``ComputedTorque(robot)`` (``true_model``: true M and H, the floor) and
    :class:`DecoupledPD` (``pd_only``: no model). ``Kp = ω_n²``, ``Kd = 2ζω_n``.

    Returns
    -------
    dict
        Per run ``max_error_deg`` [n] and ``mean_error_deg`` [n]: largest and mean
        |q − q_d| per joint (deg) before any divergence, ``diverged_at_s`` (s or None);
        ``improvement_over_pd`` [n]: pd_only / model max error; ``settings``. With
        ``floors=False`` only the ``model`` run (the other two do not depend on the model).
    """
    check_fitted(model)
    if not (np.isfinite(duration) and np.isfinite(Tp) and duration > 0 and Tp > 0):
        raise SettingsError(f"duration and Tp must be positive (s), got {duration!r}, {Tp!r}")
    n_samples = int(round(duration / Tp))
    t = np.arange(n_samples) * Tp
    q_d, _, _ = reference.evaluate(t)
    D = np.diag(robot.inertia(np.asarray(q_d[0], dtype=float))).copy()
    controllers = {"model": ComputedTorque(model, omega_n=omega_n, zeta=zeta)}
    if floors:  # the same for every model on this reference: callers comparing many can run them once
        controllers.update(true_model=ComputedTorque(robot, omega_n=omega_n, zeta=zeta),
                           pd_only=DecoupledPD(D, omega_n=omega_n, zeta=zeta))
    out: dict[str, Any] = {}
    for name, controller in controllers.items():
        result = run(robot, reference, controller, Tp=Tp, n_samples=n_samples, substeps=substeps)
        out[name] = _tracking(result, q_d, keep_series)
    if floors:
        with np.errstate(divide="ignore", invalid="ignore"):
            out["improvement_over_pd"] = (np.asarray(out["pd_only"]["max_error_deg"])
                                          / np.asarray(out["model"]["max_error_deg"])).tolist()
    out["settings"] = {"duration_s": float(duration), "Tp_s": float(Tp), "omega_n_rad_s": float(omega_n),
                       "zeta": float(zeta), "substeps": int(substeps),
                       "pd_only": "tau = D (qdd_d - Kd e_dot - Kp e), D = diag M_true(q_d(0)), no bias"}
    return out
