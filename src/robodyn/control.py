"""Joint-space tracking controllers: sliding mode (Slotine–Li) and computed torque.

Units: q in rad, q̇ in rad/s, q̈ in rad/s², τ in N·m, gains in SI (Λ in 1/s, K in N·m,
boundary layer φ in rad/s, Kp in 1/s², Kd in 1/s).

A controller is called once per sampling instant with the measured state and the
reference; the simulator holds its torque over the sampling period.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .errors import SettingsError
__all__ = ["Controller", "SlidingMode", "ComputedTorque", "controller_from_name", "CONTROLLERS"]

# Defaults sized for the PUMA 560 along the paper's Table 1 trajectories; per-joint values
# follow the diagonal of its inertia (≈ 2.5–4.5 kg·m² for joints 1–3 with motor inertia,
# ≈ 0.2 kg·m² for the wrist).
_PUMA_LAMBDA = (10.0, 10.0, 10.0, 10.0, 10.0, 10.0)
_PUMA_K = (4.0, 4.0, 2.0, 0.2, 0.2, 0.2)
_PUMA_BOUNDARY = (0.05, 0.05, 0.05, 0.05, 0.05, 0.05)


class Controller(Protocol):
    """What the simulator needs of a controller."""

    def torque(
        self,
        t: float,
        q: np.ndarray,
        qd: np.ndarray,
        q_d: np.ndarray,
        qd_d: np.ndarray,
        qdd_d: np.ndarray,
    ) -> np.ndarray:
        """Torque τ (n,) N·m from the measured state (q, q̇) and the reference at time t."""
        ...

    def describe(self) -> dict:
        """A JSON-serialisable description of the controller and its gains."""
        ...


def _per_joint(value, n: int, label: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise SettingsError(f"{label} must be a scalar or have {n} entries (one per joint), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise SettingsError(f"{label} must be finite and non-negative, got {arr.tolist()}")
    return arr


def _default_gain(robot, puma_value, generic: float) -> tuple:
    return puma_value if robot.n == 6 else (generic,) * robot.n


class SlidingMode:
    """Sliding mode controller in the Slotine–Li form.

    With ``e = q − q_d``, ``s = ė + Λ e``, ``q̇_r = q̇_d − Λ e`` and ``q̈_r = q̈_d − Λ ė``::

        τ = M̂(q) q̈_r + Ĉ(q, q̇) q̇_r + Ĝ(q) − F̂(q̇_r) − K sw(s)

    where the hatted terms come from ``model`` (the controller's model of the robot, which
    may differ from the plant) and ``sw`` is ``sign`` (classic, chattering SMC) or the
    boundary-layer saturation ``clip(s/φ, −1, 1)`` (smooth). ``F̂`` is the model's friction
    torque (``model.friction``; zero for a frictionless model), evaluated at ``q̇_r`` rather
    than the measured ``q̇``: Coulomb friction switches with the velocity's sign, and the
    measured sign at a sampling instant is wrong for the held torque near every reversal.

    Parameters
    ----------
    model : Robot
        The robot model used for the equivalent control.
    switching : {"sign", "saturation"}
        The switching function. ``"sign"`` is the default, as the paper says "sliding mode
        control" without a boundary layer.
    lam : float or array_like, shape (n,)
        Λ, 1/s. Default 10 for each joint.
    K : float or array_like, shape (n,)
        Switching gain, N·m. Default for the PUMA 560: (4, 4, 2, 0.2, 0.2, 0.2); else 1.
    boundary : float or array_like, shape (n,)
        Boundary-layer width φ in rad/s (``"saturation"`` only). Default 0.05.
    """

    def __init__(self, model, *, switching: str = "sign", lam=None, K=None, boundary=None):
        if switching not in ("sign", "saturation"):
            raise SettingsError(f"switching must be 'sign' or 'saturation', got {switching!r}")
        n = model.n
        self.model = model
        self.switching = switching
        self.lam = _per_joint(_default_gain(model, _PUMA_LAMBDA, 10.0) if lam is None else lam, n, "lam")
        if np.any(self.lam <= 0):
            # Λ = 0 leaves s = ė: on the sliding surface the position error would not decay.
            raise SettingsError(
                f"lam must be positive (the error decays as exp(-lam t) on s = 0), got {self.lam.tolist()}"
            )
        self.K = _per_joint(_default_gain(model, _PUMA_K, 1.0) if K is None else K, n, "K")
        self.boundary = _per_joint(
            _default_gain(model, _PUMA_BOUNDARY, 0.05) if boundary is None else boundary, n, "boundary"
        )
        if switching == "saturation" and np.any(self.boundary <= 0):
            raise SettingsError("boundary must be positive for switching='saturation'")

    def _switch(self, s: np.ndarray) -> np.ndarray:
        if self.switching == "sign":
            return np.sign(s)
        return np.clip(s / self.boundary, -1.0, 1.0)

    def torque(self, t, q, qd, q_d, qd_d, qdd_d):
        e = q - q_d
        e_dot = qd - qd_d
        s = e_dot + self.lam * e
        qd_r = qd_d - self.lam * e
        qdd_r = qdd_d - self.lam * e_dot
        model = self.model
        equivalent = model.inertia(q) @ qdd_r + model.coriolis(q, qd) @ qd_r + model.gravity(q)
        friction = getattr(model, "friction", None)
        if friction is not None:
            equivalent = equivalent - friction(qd_r)
        return equivalent - self.K * self._switch(s)

    def describe(self) -> dict:
        return {
            "kind": "sliding_mode",
            "switching": self.switching,
            "lam": self.lam.tolist(),
            "K": self.K.tolist(),
            "boundary": self.boundary.tolist(),
            "model": self.model.describe(),
        }


class ComputedTorque:
    """Computed-torque control: model feed-forward plus PD on the tracking error.

    ``τ = M̂(q) (q̈_d − Kd ė − Kp e) + Ĥ(q, q̇) − F̂(q̇_d)`` with ``Ĥ = Ĉ q̇ + Ĝ`` from
    ``model`` and ``F̂`` its friction (``model.friction`` if it has one, fed forward at the
    reference velocity; zero for a frictionless model).

    Parameters
    ----------
    model : Robot-like
        Anything with ``inertia(q)`` (n, n) and ``bias(q, qd)`` (n,): a robot, or later an
        identified model.
    omega_n : float
        Closed-loop natural frequency, rad/s; ``Kp = ω_n²``, ``Kd = 2 ζ ω_n``. Default 20.
    zeta : float
        Damping ratio. Default 1 (critically damped).
    """

    def __init__(self, model, *, omega_n: float = 20.0, zeta: float = 1.0):
        if not (np.isfinite(omega_n) and np.isfinite(zeta) and omega_n > 0 and zeta > 0):
            raise SettingsError(f"omega_n and zeta must be finite and positive, got {omega_n}, {zeta}")
        self.model = model
        self.omega_n = float(omega_n)
        self.zeta = float(zeta)

    def torque(self, t, q, qd, q_d, qd_d, qdd_d):
        kp = self.omega_n**2
        kd = 2.0 * self.zeta * self.omega_n
        qdd_cmd = qdd_d - kd * (qd - qd_d) - kp * (q - q_d)
        tau = self.model.inertia(q) @ qdd_cmd + self.model.bias(q, qd)
        friction = getattr(self.model, "friction", None)
        return tau - friction(qd_d) if friction is not None else tau

    def describe(self) -> dict:
        describe = getattr(self.model, "describe", None)
        return {
            "kind": "computed_torque",
            "omega_n": self.omega_n,
            "zeta": self.zeta,
            "model": describe() if callable(describe) else type(self.model).__name__,
        }


#: CLI names of the controllers, each built from the controller's model of the robot.
CONTROLLERS = {
    "smc-sign": lambda model: SlidingMode(model, switching="sign"),
    "smc-sat": lambda model: SlidingMode(model, switching="saturation"),
    "computed-torque": lambda model: ComputedTorque(model),
}


def controller_from_name(name: str, model):
    """Build a controller by its CLI name; unknown names raise ValueError listing the known."""
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise SettingsError(
            f"unknown controller {name!r}; choose one of: {', '.join(CONTROLLERS)}"
        ) from None
    return factory(model)
