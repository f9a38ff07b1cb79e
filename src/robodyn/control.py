"""Joint-space tracking controllers: sliding mode (Slotine–Li) and computed torque.

Units: q in rad, q̇ in rad/s, q̈ in rad/s², τ in N·m, gains in SI (Λ in 1/s, K in N·m,
boundary layer φ in rad/s, Kp in 1/s², Kd in 1/s).

A controller is called once per sampling instant with the measured state and the
reference; the simulator holds its torque over the sampling period.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from .dynamics import bias_with_friction_at, friction_of
from .checks import check_array
from .errors import SettingsError, check_fitted

__all__ = ["CONTROLLERS", "ComputedTorque", "Controller", "SlidingMode", "controller_from_name",
           "sliding_mode_gains"]

# Defaults sized for the PUMA 560 along the paper's Table 1 trajectories; per-joint values
# follow the diagonal of its inertia (≈ 2.5–4.5 kg·m² for joints 1–3 with motor inertia,
# ≈ 0.2 kg·m² for the wrist). The paper reproduction depends on them: kept as they are.
_PUMA_LAMBDA = (10.0, 10.0, 10.0, 10.0, 10.0, 10.0)
_PUMA_K = (4.0, 4.0, 2.0, 0.2, 0.2, 0.2)
_PUMA_BOUNDARY = (0.05, 0.05, 0.05, 0.05, 0.05, 0.05)

# The rule for every other robot (see sliding_mode_gains).
#: Λ, 1/s: Λ·Tp = 0.6 at SAMPLING_PERIOD.
GENERIC_LAMBDA = 60.0
#: The sampling period the default gains are sized for, s (robodyn.paper.TP, simulate's default).
SAMPLING_PERIOD = 0.01
#: The sign law's position ripple the switching gain is sized for, rad (0.1°).
CHATTER_BUDGET = math.radians(0.1)
#: K/φ over the mean M_jj, 1/s: the rate of the switching term inside the boundary layer.
LAYER_RATE = 4.0
#: Configurations (drawn once, seed 0, inside the joint limits) the inertia is averaged over.
GAIN_CONFIGURATIONS = 64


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
    return check_array(
        arr, lambda a: f"{label} must be finite and non-negative, got {a.tolist()}", shape=(n,), nonnegative=True,
        shape_message=f"{label} must be a scalar or have {n} entries (one per joint), got shape {arr.shape}")


def _joint_box(model) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's position limits, rad (m if prismatic); ±π where the model has none."""
    n = model.n
    lo, hi = np.full(n, -np.pi), np.full(n, np.pi)
    pin_model = getattr(model, "model", None)
    lower = getattr(pin_model, "lowerPositionLimit", None)
    upper = getattr(pin_model, "upperPositionLimit", None)
    if lower is not None and upper is not None and len(lower) == n == len(upper):
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        bounded = np.isfinite(lower) & np.isfinite(upper) & (np.abs(lower) < 1e300) & (np.abs(upper) < 1e300)
        bounded &= upper > lower
        lo, hi = np.where(bounded, lower, lo), np.where(bounded, upper, hi)
    return lo, hi


def sliding_mode_gains(model, *, inertia: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The default sliding-mode gains (Λ, K, φ) for ``model``, each of shape (n,).

    The built-in PUMA 560 (``model.name == "puma560"``) keeps the gains the paper
    reproduction was tuned with: Λ = 10 1/s, K = (4, 4, 2, 0.2, 0.2, 0.2) N·m,
    φ = 0.05 rad/s (K is 0.9–2.1 rad/s² times its mean M_jj). Every other robot gets
    gains from its own inertia over its joint limits. With ``M̄_j`` the mean of M_jj
    (armature included) over 64 configurations drawn uniformly (seed 0) inside the joint
    limits (±π for a joint without limits), and ``ε`` the median over them of the largest
    eigenvalue of ``M(q)⁻¹ diag(M̄)`` (1 for decoupled joints; how much the coupling speeds
    up the fastest direction of the switching term):

    - ``Λ = 60 1/s``: ``Λ·Tp = 0.6`` at the 10 ms sampling of the paper and of
      :func:`robodyn.simulation.simulate` (for a slower sampling pass ``lam ≈ 0.6/Tp``).
      The equivalent control weights Λ by M̂, so it acts alike on every joint, and a large
      Λ is what rejects the torque the sample-and-hold misses between samples, which
      limits tracking when the controller's model is exact.
    - ``K_j = a M̄_j`` N·m with ``a = r Λ / (ε Tp)``, ``r = 0.1° = 1.75 mrad``,
      ``Tp = 10 ms``: every joint gets the same acceleration ``a`` from the switching
      term, so light joints neither chatter nor lag behind heavy ones, and the sign law's
      position ripple, about ``a ε Tp / Λ``, stays at r. ``a`` is 4.5 rad/s² for the
      default planar2 arm (ε = 2.3), 2.4 for the KUKA KR16 (ε = 4.4), 0.71 for the Panda
      with its fingers locked (ε = 15).
    - ``φ = a / 4`` rad/s: inside the layer the switching term damps s at
      ``K/φ = 4 s⁻¹ × M̄_j``.

    Measured with ``benchmarks/bench_tracking.py`` (10 s Fourier excitations, |q̇| ≤ 2
    rad/s and |q̈| ≤ 10 rad/s², the plant as the controller's model, URDFs as shipped,
    without armature; table in ``benchmarks/README.md``): the KUKA KR16, UR5, UR10, Panda
    (fingers locked) and SO-100 (gripper locked) track to 0.03–0.25° under ``smc-sat``
    and 0.19–0.39° under ``smc-sign``, where the previous fixed gains gave 0.3–466° and
    0.6–459°. The Kinova stays at 0.56° and 0.82°: its M is nearly singular along the
    motion (light wrist links whose axes line up), which none of the diagonal gain rules
    tried while tuning this one overcame at 10 ms; with 0.05 kg·m² of motor inertia per
    joint (``--armature 0.05``) it tracks to 0.05° and 0.13°, and every other arm to
    within 0.23°.

    Parameters
    ----------
    model : Robot
        Anything with ``n``, ``name`` and ``inertia(q)`` (N, n, n); joint limits are read
        from ``model.model`` (a Pinocchio model) when there is one.
    inertia : bool
        Compute K and φ (False: they are NaN, for callers that set both themselves).

    Returns
    -------
    lam : ndarray, shape (n,)
        Λ, 1/s.
    K : ndarray, shape (n,)
        Switching gain, N·m.
    boundary : ndarray, shape (n,)
        φ, rad/s.
    """
    n = int(model.n)
    if getattr(model, "name", None) == "puma560" and n == len(_PUMA_K):
        return np.array(_PUMA_LAMBDA), np.array(_PUMA_K), np.array(_PUMA_BOUNDARY)
    lam = np.full(n, GENERIC_LAMBDA)
    if not inertia:
        return lam, np.full(n, np.nan), np.full(n, np.nan)
    lo, hi = _joint_box(model)
    q = lo + (hi - lo) * np.random.default_rng(0).uniform(size=(GAIN_CONFIGURATIONS, n))
    with np.errstate(all="ignore"):
        M = np.asarray(model.inertia(q), dtype=float)
        mean = np.einsum("kii->ki", M).mean(axis=0)
        ok = bool(np.all(np.isfinite(M)) and np.all(mean > 0))
        if ok:
            # eig(M⁻¹ D) = 1 / eig(D^-½ M D^-½), symmetric: no complex arithmetic
            scaled = M / np.sqrt(np.multiply.outer(mean, mean))
            smallest = np.linalg.eigvalsh(0.5 * (scaled + scaled.transpose(0, 2, 1)))[:, 0]
            ok = bool(np.all(smallest > 0))
    if not ok:
        raise SettingsError(f"<robot>: the inertia of {getattr(model, 'name', 'the model')} is not positive "
                            "definite inside its joint limits; fix: pass the gains lam=..., K=..., boundary=...")
    coupling = float(np.median(1.0 / smallest))
    acceleration = CHATTER_BUDGET * GENERIC_LAMBDA / (coupling * SAMPLING_PERIOD)
    return lam, acceleration * mean, np.full(n, acceleration / LAYER_RATE)


class SlidingMode:
    """Sliding mode controller in the Slotine–Li form.

    With ``e = q − q_d``, ``s = ė + Λ e``, ``q̇_r = q̇_d − Λ e`` and ``q̈_r = q̈_d − Λ ė``::

        τ = M̂(q) q̈_r + Ĉ(q, q̇) q̇_r + Ĝ(q) + F̂(q̇_r) − K sw(s)

    where the hatted terms come from ``model`` (the controller's model of the robot, which
    may differ from the plant; it needs ``coriolis`` and ``gravity`` beside the vocabulary
    of :mod:`robodyn.dynamics`, as a robot has) and ``sw`` is ``sign`` (classic, chattering
    SMC) or the boundary-layer saturation ``clip(s/φ, −1, 1)`` (smooth). ``F̂`` is the
    model's friction (``model.friction``, the torque friction adds; zero for a frictionless
    model), evaluated at ``q̇_r`` rather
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
        Λ, 1/s. Default (:func:`sliding_mode_gains`): 10 for the PUMA 560, else 60.
    K : float or array_like, shape (n,)
        Switching gain, N·m. Default (:func:`sliding_mode_gains`): for the PUMA 560
        (4, 4, 2, 0.2, 0.2, 0.2); else one acceleration times the mean diagonal of M.
    boundary : float or array_like, shape (n,)
        Boundary-layer width φ in rad/s (``"saturation"`` only). Default
        (:func:`sliding_mode_gains`): 0.05 for the PUMA 560, else that acceleration / 4 s⁻¹.
    """

    def __init__(self, model, *, switching: str = "sign", lam=None, K=None, boundary=None):
        if switching not in ("sign", "saturation"):
            raise SettingsError(f"switching must be 'sign' or 'saturation', got {switching!r}")
        n = model.n
        self.model = model
        self.switching = switching
        if K is None or boundary is None:
            lam_d, K_d, boundary_d = sliding_mode_gains(model)
        else:  # the rule's Λ needs no inertia
            lam_d, K_d, boundary_d = sliding_mode_gains(model, inertia=False)
        lam = lam_d if lam is None else lam
        K = K_d if K is None else K
        boundary = boundary_d if boundary is None else boundary
        self.lam = _per_joint(lam, n, "lam")
        if np.any(self.lam <= 0):
            # Λ = 0 leaves s = ė: on the sliding surface the position error would not decay.
            raise SettingsError(
                f"lam must be positive (the error decays as exp(-lam t) on s = 0), got {self.lam.tolist()}"
            )
        self.K = _per_joint(K, n, "K")
        self.boundary = _per_joint(boundary, n, "boundary")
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
        return equivalent + friction_of(model, qd_r) - self.K * self._switch(s)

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

    ``τ = M̂(q) (q̈_d − Kd ė − Kp e) + bias(q, q̇) − F̂(q̇) + F̂(q̇_d)`` in the words of
    :mod:`robodyn.dynamics`: ``M̂ = model.inertia``, ``bias`` everything else the model
    holds, ``F̂ = model.friction`` (zeros for a model that keeps no friction apart). The
    friction is fed forward at the reference velocity, not the measured one: Coulomb
    friction switched by the measured q̇ chatters at every reversal, while at q̇_d it
    switches once (an identified rigid-body model tracked 14x worse with it at q̇). With
    zero tracking error and q̈_d = 0 the torque is ``model.inverse_dynamics(q, q̇, 0)``.

    Parameters
    ----------
    model : robot or identified model
        Anything with ``inertia(q)`` (n, n), ``bias(q, qd)`` (n,) and, optionally,
        ``friction(qd)`` (n,).
    omega_n : float
        Closed-loop natural frequency, rad/s; ``Kp = ω_n²``, ``Kd = 2 ζ ω_n``. Default 20
        for every robot: the PD acts on accelerations through M̂, so it scales with the
        robot by construction (``ω_n·Tp = 0.2`` at 10 ms). The arms of
        :func:`sliding_mode_gains` track to 0.07–0.48° under it, the Kinova to 6.2°.
    zeta : float
        Damping ratio. Default 1 (critically damped).
    """

    def __init__(self, model, *, omega_n: float = 20.0, zeta: float = 1.0):
        check_fitted(model)
        if not (np.isfinite(omega_n) and np.isfinite(zeta) and omega_n > 0 and zeta > 0):
            raise SettingsError(f"omega_n and zeta must be finite and positive, got {omega_n}, {zeta}")
        self.model = model
        self.omega_n = float(omega_n)
        self.zeta = float(zeta)

    def torque(self, t, q, qd, q_d, qd_d, qdd_d):
        kp = self.omega_n**2
        kd = 2.0 * self.zeta * self.omega_n
        qdd_cmd = qdd_d - kd * (qd - qd_d) - kp * (q - q_d)
        return self.model.inertia(q) @ qdd_cmd + bias_with_friction_at(self.model, q, qd, qd_d)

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
