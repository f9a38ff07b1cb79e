"""Periodic Fourier trajectories and the joint-space box an excitation must stay in.

Units: SI and radians. Time s, angles rad, speeds rad/s, accelerations rad/s²; Fourier
coefficients ``a``, ``b`` in rad/s (they are velocity amplitudes).

For joint i, with ``ω_f = 2π / period`` and harmonics ``l = 1 … L``,

    q_i(t)   = q0_i + Σ_l a_li/(ω_f l) sin(ω_f l t) − b_li/(ω_f l) cos(ω_f l t)
    qd_i(t)  = Σ_l a_li cos(ω_f l t) + b_li sin(ω_f l t)
    qdd_i(t) = Σ_l −a_li ω_f l sin(ω_f l t) + b_li ω_f l cos(ω_f l t)

(Swevers et al., IEEE Trans. Robot. Autom. 13(5), 1997). The motion is periodic, so one
period can be repeated and averaged, and q, qd, qdd are linear in ``(q0, a, b)``, so joint
limits checked at samples are linear constraints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._version import __version__
from ..paper import TABLE1
from ..checks import check_array
from ..errors import SettingsError
from ..robots.base import Robot
from ..trajectories import Trajectory
from .regressor import pinocchio_model

__all__ = [
    "ExcitationLimits",
    "FourierTrajectory",
    "fourier_basis",
    "limits_from_robot",
    "paper_box",
]


def fourier_basis(t: ArrayLike, harmonics: int, period: float) -> tuple[NDArray, NDArray, NDArray]:
    """Matrices ``Bq, Bqd, Bqdd`` (N, 2L) with ``q - q0 = Bq @ C``, ``qd = Bqd @ C``, ...

    ``C`` (2L, n) stacks ``a`` (rows 0…L-1) over ``b`` (rows L…2L-1).
    """
    w = 2.0 * math.pi / period * np.arange(1, harmonics + 1)
    angle = np.multiply.outer(np.asarray(t, dtype=float), w)
    s, c = np.sin(angle), np.cos(angle)
    return np.hstack([s / w, -c / w]), np.hstack([c, s]), np.hstack([-s * w, c * w])


def _vector(value: ArrayLike, what: str, owner: str, ndim: int = 1) -> NDArray[np.float64]:
    return check_array(
        value, f"<argument>: {owner}.{what} holds NaN or Inf; fix: pass finite values",
        type_message=f"<argument>: {owner}.{what} is not numeric; fix: pass floats",
        shape_message=lambda v: (f"<argument>: {owner}.{what} has shape {v.shape}; fix: pass a non-empty "
                                 f"{'vector (n,)' if ndim == 1 else 'array (L, n)'}"),
        ndim=ndim, nonempty=True, copy=True)


@dataclass(frozen=True)
class FourierTrajectory(Trajectory):
    """A periodic joint trajectory, a finite Fourier series per joint (module docstring).

    Parameters
    ----------
    period : float
        T in s (> 0); ``ω_f = 2π / T``.
    q0 : sequence of float, length n
        Offset (the mean position) per joint, rad.
    a, b : array_like, shape (L, n)
        Sine and cosine coefficients of the velocity, rad/s; row l-1 is harmonic l.

    Raises
    ------
    SettingsError
        Non-finite values, ``period <= 0``, or shapes that do not agree.
    """

    period: float
    q0: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[tuple[float, ...], ...]

    def __post_init__(self) -> None:
        try:
            period = float(self.period)
        except (TypeError, ValueError):
            period = float("nan")
        if not (math.isfinite(period) and period > 0):
            raise SettingsError(
                f"<argument>: FourierTrajectory.period = {self.period!r}; fix: pass a finite "
                "period > 0 in s"
            )
        q0 = _vector(self.q0, "q0", "FourierTrajectory")
        a = _vector(self.a, "a", "FourierTrajectory", ndim=2)
        b = _vector(self.b, "b", "FourierTrajectory", ndim=2)
        if a.shape != b.shape or a.shape[1] != q0.size:
            raise SettingsError(
                f"<argument>: FourierTrajectory has q0 {q0.shape}, a {a.shape}, b {b.shape}; "
                "fix: pass q0 (n,) and a, b of one shape (L, n)"
            )
        object.__setattr__(self, "period", period)
        object.__setattr__(self, "q0", tuple(float(v) for v in q0))
        object.__setattr__(self, "a", tuple(tuple(float(v) for v in row) for row in a))
        object.__setattr__(self, "b", tuple(tuple(float(v) for v in row) for row in b))

    @property
    def n(self) -> int:  # type: ignore[override]
        return len(self.q0)

    @property
    def harmonics(self) -> int:
        """L, the number of harmonics."""
        return len(self.a)

    @property
    def omega(self) -> float:
        """Fundamental angular frequency ``ω_f = 2π / period``, rad/s."""
        return 2.0 * math.pi / self.period

    def coefficients(self) -> NDArray[np.float64]:
        """``C`` (2L, n): ``a`` stacked over ``b``, rad/s."""
        return np.vstack([np.array(self.a), np.array(self.b)])

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (rad), velocity (rad/s), acceleration (rad/s²): (n,) or (N, n) each."""
        t_arr = np.asarray(t, dtype=float)
        Bq, Bqd, Bqdd = fourier_basis(t_arr.reshape(-1), self.harmonics, self.period)
        C = self.coefficients()
        q, qd, qdd = np.asarray(self.q0) + Bq @ C, Bqd @ C, Bqdd @ C
        if t_arr.ndim == 0:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "fourier",
            "period": self.period,
            "q0": list(self.q0),
            "a": [list(row) for row in self.a],
            "b": [list(row) for row in self.b],
        }

    def to_json_dict(self, *, condition_number: float | None = None, **extra: Any) -> dict:
        """:meth:`describe` plus ``condition_number`` (None if unknown or not finite), the
        robodyn version and any `extra` entries (robot, limits, seed, ...)."""
        reserved = {"kind", "period", "q0", "a", "b", "harmonics", "robodyn_version"} & set(extra)
        if reserved:
            raise SettingsError(
                f"<argument>: extra entries {sorted(reserved)} would overwrite the trajectory's "
                "own; fix: record them under other names"
            )
        c = condition_number
        c = None if c is None or not math.isfinite(c) else float(c)
        return {**self.describe(), "condition_number": c, "harmonics": self.harmonics,
                **extra, "robodyn_version": __version__}

    @classmethod
    def from_coefficients(cls, period: float, q0: ArrayLike, C: ArrayLike) -> "FourierTrajectory":
        """Build from ``C`` (2L, n), ``a`` stacked over ``b``."""
        C = np.asarray(C, dtype=float)
        L = C.shape[0] // 2
        return cls(period=period, q0=tuple(np.asarray(q0, dtype=float)), a=C[:L], b=C[L:])


@dataclass(frozen=True)
class ExcitationLimits:
    """The box an excitation must stay in: positions, speeds and accelerations per joint.

    Parameters
    ----------
    q_min, q_max : sequence of float, length n
        Position limits, rad (``q_max > q_min``).
    qd_max : sequence of float, length n
        Speed limit ``|qd| <= qd_max``, rad/s (> 0).
    qdd_max : sequence of float, length n
        Acceleration limit ``|qdd| <= qdd_max``, rad/s² (> 0).

    Raises
    ------
    SettingsError
        Naming the limit: non-finite, ``q_max <= q_min``, a speed or acceleration ≤ 0, or
        lengths that differ.
    """

    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    qd_max: tuple[float, ...]
    qdd_max: tuple[float, ...]

    def __post_init__(self) -> None:
        values = {}
        for key in ("q_min", "q_max", "qd_max", "qdd_max"):
            values[key] = _vector(getattr(self, key), key, "ExcitationLimits")
        sizes = {key: v.size for key, v in values.items()}
        if len(set(sizes.values())) != 1:
            raise SettingsError(
                f"<argument>: ExcitationLimits lengths differ {sizes}; fix: give every limit "
                "one value per joint"
            )
        bad = np.flatnonzero(values["q_max"] <= values["q_min"])
        if bad.size:
            j = int(bad[0])
            raise SettingsError(
                f"<argument>: ExcitationLimits q_max[{j}] = {values['q_max'][j]:g} rad is not "
                f"above q_min[{j}] = {values['q_min'][j]:g} rad; fix: give q_max > q_min"
            )
        for key, unit in (("qd_max", "rad/s"), ("qdd_max", "rad/s²")):
            bad = np.flatnonzero(values[key] <= 0)
            if bad.size:
                j = int(bad[0])
                raise SettingsError(
                    f"<argument>: ExcitationLimits {key}[{j}] = {values[key][j]:g} {unit}; "
                    f"fix: give a limit > 0"
                )
        for key, v in values.items():
            object.__setattr__(self, key, tuple(float(x) for x in v))

    @property
    def n(self) -> int:
        return len(self.q_min)

    def arrays(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """``(q_min, q_max, qd_max, qdd_max)`` as arrays (n,)."""
        return (np.array(self.q_min), np.array(self.q_max), np.array(self.qd_max),
                np.array(self.qdd_max))

    def describe(self) -> dict[str, list[float]]:
        return {k: list(getattr(self, k)) for k in ("q_min", "q_max", "qd_max", "qdd_max")}

    def slack(self, trajectory: Trajectory, t: ArrayLike) -> float:
        """Smallest relative margin to the limits at times `t`; ≥ 0 means inside.

        Position margin is ``1 - |q - centre| / half_width``; speed ``1 - |qd| / qd_max``;
        acceleration ``1 - |qdd| / qdd_max``.
        """
        if trajectory.n != self.n:
            raise SettingsError(
                f"<argument>: the trajectory has {trajectory.n} joints, the limits {self.n}; "
                "fix: check both against the same robot"
            )
        q_min, q_max, qd_max, qdd_max = self.arrays()
        q, qd, qdd = trajectory.evaluate(np.asarray(t, dtype=float).reshape(-1))
        centre, half = (q_max + q_min) / 2, (q_max - q_min) / 2
        ratios = np.concatenate(
            [np.abs(q - centre) / half, np.abs(qd) / qd_max, np.abs(qdd) / qdd_max], axis=1
        )
        return float(1.0 - ratios.max())


def limits_from_robot(robot: Robot, *, qd_max: ArrayLike, qdd_max: ArrayLike) -> ExcitationLimits:
    """The robot's joint position limits with the given speed and acceleration limits.

    Parameters
    ----------
    robot : Robot
        A Pinocchio robot (``model.lowerPositionLimit``/``upperPositionLimit``).
    qd_max, qdd_max : float or array_like, shape (n,)
        rad/s and rad/s².

    Raises
    ------
    SettingsError
        If a joint has no finite limits (Pinocchio's ±float max means "none").
    """
    model = pinocchio_model(robot)
    lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    unbounded = ~(np.isfinite(lo) & np.isfinite(hi) & (np.abs(lo) < 1e300) & (np.abs(hi) < 1e300))
    if np.any(unbounded):
        j = int(np.flatnonzero(unbounded)[0])
        raise SettingsError(
            f"<robot>: {robot.name} joint {j + 1} has no finite position limits; fix: pass a "
            "box, ExcitationLimits(q_min=..., q_max=..., qd_max=..., qdd_max=...)"
        )
    n = robot.n
    return ExcitationLimits(
        q_min=tuple(lo), q_max=tuple(hi),
        qd_max=tuple(np.broadcast_to(np.asarray(qd_max, dtype=float), (n,))),
        qdd_max=tuple(np.broadcast_to(np.asarray(qdd_max, dtype=float), (n,))),
    )


def paper_box(*, qd_max: float = 2.0, qdd_max: float = 10.0) -> ExcitationLimits:
    """The PUMA 560 target box: the union of Table 1's training and testing joint boxes.

    ``q_min`` of Table 1 and, per joint, the larger of ``q_max_train`` and ``q_max_test``
    (degrees in the table, radians here), with ``|qd| <= qd_max`` rad/s and
    ``|qdd| <= qdd_max`` rad/s².
    """
    t1 = TABLE1
    q_max = np.maximum(t1["q_max_train"], t1["q_max_test"])
    return ExcitationLimits(
        q_min=tuple(np.deg2rad(t1["q_min"])), q_max=tuple(np.deg2rad(q_max)),
        qd_max=(float(qd_max),) * 6, qdd_max=(float(qdd_max),) * 6,
    )
