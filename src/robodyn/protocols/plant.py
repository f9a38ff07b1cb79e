"""An identified model as a plant, and the guarded runs of ``simulate`` the protocols share.

Units: time in s, q in rad, q̇ in rad/s, q̈ in rad/s², τ in N·m, M in kg·m².

:class:`ModelPlant` makes anything with the controller interface of an identified model
(``inertia(q)``, ``bias(q, qd)``, ``n_``; ``inertia_and_bias(q, qd)`` where a model computes
both at once) a plant for :func:`robodyn.simulate`:
``q̈ = M(q)⁻¹ (τ − bias(q, q̇))``. A model's M may be singular or indefinite; where it
cannot be solved the acceleration is NaN, ``simulate`` then raises
:class:`~robodyn.errors.SimulationError`, and :func:`run` reports that as divergence with
its time instead of raising.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg.lapack import dgesv

from ..checks import is_int
from ..errors import SettingsError, SimulationError, check_fitted
from ..simulation import simulate

__all__ = ["ModelPlant", "ReplayTorque", "Run", "check_compatible", "initial_velocity", "run", "substeps_from_meta"]

#: RK4 steps per sample when the data's meta does not say (simulate's default).
DEFAULT_SUBSTEPS = 10
#: The most RK4 steps per sample accepted from a dataset's meta.
MAX_SUBSTEPS = 1000


class ModelPlant:
    """An identified model as a plant: ``forward_dynamics = solve(M(q), τ − bias(q, q̇))``.

    Parameters
    ----------
    model : identified model
        ``inertia(q)`` (n, n) or (N, n, n) kg·m², ``bias(q, qd)`` (n,) or (N, n) N·m
        (everything but M q̈, friction included: :mod:`robodyn.dynamics`), ``n_`` (or ``n``)
        joints, ``kind``.

    Notes
    -----
    ``simulate`` calls :meth:`forward_dynamics` four times per RK4 step, 40 times per sample
    at 10 substeps, with one state (n,) of float64: that case skips all conversion. Where
    M cannot be solved (exactly singular, or a model that fails on a state it cannot
    handle) the result is NaN, never an exception: the simulation then stops as diverged.
    An indefinite M is solved as it is (the motion it gives is unphysical, and usually
    diverges).
    """

    def __init__(self, model: Any):
        check_fitted(model)
        n = getattr(model, "n_", None)
        n = getattr(model, "n", None) if n is None else n
        if not (is_int(n) and n >= 1) or not callable(getattr(model, "inertia", None)) \
                or not callable(getattr(model, "bias", None)):
            raise SettingsError(f"ModelPlant needs a fitted model with inertia(q), bias(q, qd) and n_, "
                                f"got {type(model).__name__}; fix: fit the model or load it with rd.load_model")
        self.model = model
        self.n = int(n)
        both = getattr(model, "inertia_and_bias", None)  # models have it; a robot gives the two apart
        self._both = both if callable(both) else (lambda q, qd: (model.inertia(q), model.bias(q, qd)))

    def forward_dynamics(self, q: Any, qd: Any, tau: Any) -> np.ndarray:
        """q̈ (n,) or (N, n) rad/s² from q (rad), q̇ (rad/s), τ (N·m) of one shape; NaN where
        M(q) cannot be solved."""
        if type(q) is np.ndarray and q.ndim == 1 and q.dtype == np.float64:  # simulate's case
            try:  # LAPACK's dgesv directly: half the call overhead of np.linalg.solve
                M, bias = self._both(q, qd)
                _, _, qdd, info = dgesv(M, tau - bias)
            except (np.linalg.LinAlgError, FloatingPointError):
                info = 1
            return qdd if info == 0 else np.full(self.n, np.nan)
        q, qd, tau = (np.asarray(a, dtype=float) for a in (q, qd, tau))
        if q.ndim == 1:
            return self.forward_dynamics(np.ascontiguousarray(q), qd, tau)
        try:
            M, bias = self._both(q, qd)
            rhs = tau - bias
        except (np.linalg.LinAlgError, FloatingPointError):
            return np.full(q.shape, np.nan)
        try:
            return np.linalg.solve(M, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:  # some samples are singular: solve the others one by one
            out = np.full(q.shape, np.nan)
            for k in range(len(q)):
                try:
                    out[k] = np.linalg.solve(M[k], rhs[k])
                except np.linalg.LinAlgError:
                    pass
            return out

    def describe(self) -> dict[str, Any]:
        return {"name": "identified", "kind": str(getattr(self.model, "kind", type(self.model).__name__))}


class ReplayTorque:
    """A 'controller' that replays recorded torques: τ(k) at t = k·Tp, whatever the state.

    Parameters
    ----------
    tau : ndarray, shape (N, n)
        Recorded torques, N·m; sample k is held over [k·Tp, (k+1)·Tp).
    Tp : float
        Sampling time, s.
    """

    def __init__(self, tau: np.ndarray, Tp: float):
        self.tau = np.asarray(tau, dtype=float)
        self.Tp = float(Tp)

    def torque(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        k = min(max(int(round(t / self.Tp)), 0), len(self.tau) - 1)
        return self.tau[k]

    def describe(self) -> dict[str, Any]:
        return {"kind": "replay", "N": len(self.tau)}


class _Rest:
    """A reference that stays at zero: what simulate needs when the controller ignores it."""

    def __init__(self, n: int):
        self.n = n

    def evaluate(self, t):
        z = np.zeros(np.shape(t) + (self.n,))
        return z, z, z

    def describe(self) -> dict[str, Any]:
        return {"kind": "none"}


class _Recorder:
    """Wraps a controller and keeps the state it is shown: the motion up to a divergence."""

    def __init__(self, controller: Any, n_samples: int, n: int):
        self.controller = controller
        self.q = np.full((n_samples, n), np.nan)
        self.count = 0
        self.last_t = float("nan")

    def torque(self, t, q, qd, q_d, qd_d, qdd_d):
        self.last_t = float(t)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return np.full(len(q), np.nan)  # simulate stops here; the controller is spared NaN
        self.q[self.count] = q
        self.count += 1
        return self.controller.torque(t, q, qd, q_d, qd_d, qdd_d)

    def describe(self) -> dict[str, Any]:
        return self.controller.describe()


@dataclass(frozen=True)
class Run:
    """One guarded simulation: sampled q (N, n) rad, NaN from the divergence on; the time
    ``diverged_at_s`` (s) of the sample where ``simulate`` stopped, or None."""

    t: np.ndarray
    q: np.ndarray
    diverged_at_s: float | None
    message: str


def run(plant: Any, reference: Any, controller: Any, *, Tp: float, n_samples: int,
        q0: np.ndarray | None = None, qd0: np.ndarray | None = None,
        substeps: int = DEFAULT_SUBSTEPS) -> Run:
    """:func:`robodyn.simulate` for ``n_samples`` samples, with divergence reported, not raised.

    ``reference`` None means the controller ignores it (a reference at rest is passed).
    Divergence is a :class:`SimulationError` or a matrix a model cannot factorise at a
    diverged state; ``diverged_at_s`` is then the sampling instant where ``simulate``
    stopped (the state there, or the step from it, was not finite).
    """
    reference = _Rest(plant.n) if reference is None else reference
    recorder = _Recorder(controller, n_samples, plant.n)
    t = np.arange(n_samples) * Tp
    with np.errstate(all="ignore"):
        try:
            data = simulate(plant, reference, recorder, Tp=Tp, T=n_samples * Tp, substeps=substeps,
                            q0=q0, qd0=qd0, progress=False)
        except (SimulationError, np.linalg.LinAlgError, FloatingPointError, OverflowError) as exc:
            q = recorder.q
            q[~np.all(np.isfinite(q), axis=1)] = np.nan
            return Run(t, q, round(recorder.last_t, 9), " ".join(str(exc).split())[:200])
    return Run(t, np.array(data.q), None, "")


def initial_velocity(q: np.ndarray, Tp: float) -> np.ndarray:
    """q̇(0) (n,) rad/s estimated from the first three samples of q (N, n) rad:
    the second-order one-sided difference ``(−3q(0) + 4q(1) − q(2)) / (2Tp)``.

    Its error is O(Tp²) for a smooth motion; under a torque held over each sample it is
    ``(q̈₀ − q̈₁)·Tp/4`` (q̈₀, q̈₁ the accelerations over the first two samples), against
    ``q̈₀·Tp/2`` for the forward difference ``(q(1) − q(0))/Tp``.
    """
    return (-3.0 * q[0] + 4.0 * q[1] - q[2]) / (2.0 * Tp)


def substeps_from_meta(meta: Any) -> int:
    """The RK4 substeps a dataset was simulated with (``meta["substeps"]``), else 10."""
    value = meta.get("substeps") if isinstance(meta, dict) else None
    if is_int(value) and 1 <= value <= MAX_SUBSTEPS:
        return int(value)
    return DEFAULT_SUBSTEPS


def check_compatible(model: Any, dataset: Any) -> None:
    """A robodyn model's own check that the data fit it (n, Tp); DataError if not. Objects
    without ``check_compatible`` (a robot wrapped as a model) are taken as they are."""
    check = getattr(model, "check_compatible", None)
    if callable(check):
        check(dataset)
