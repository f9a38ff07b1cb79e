"""Coulomb friction on sampled data: the columns of the regressor and the true friction torque.

Units: q̇ in rad/s, γ in rad/s², Tp in s, friction in N·m; the columns are dimensionless.

The central second difference γ(k) = (q(k+1) − 2q(k) + q(k−1))/Tp² is the triangle-weighted
mean of q̈ over [t(k−1), t(k+1)] (weight ``(1 − |t − t(k)|/Tp)/Tp``), and under a torque held
over each sampling period the "zoh" torque input (τ(k−1) + τ(k))/2 is the same mean of τ.
The friction torque that belongs to sample k is then the same mean of friction, not its
value at t(k): where the velocity reverses inside the window, ``sign(q̇(k))`` is ±1 but the
mean lies in between (on the PUMA 560 log of ``docs/noise.md`` the true model misses by
8 % of joint 1's torque with ``sign(q̇(k))``, ≈ 4 % with the mean).

Three Coulomb columns (``coulomb_column`` of :class:`~robodyn.models.rigid_body.RigidBody`):

- ``"sign"``: sign(q̇(k)) of the discretisation's velocity, and |sign(q̇(k))| for the
  offset column;
- ``"window"``: :func:`window_sign`, the triangle-weighted mean of sign(q̇(t)) with q̇(t) =
  v + γ(k) (t − t(k)), v the central difference (q(k+1) − q(k−1))/(2 Tp): the velocity of
  the quadratic through q(k−1), q(k), q(k+1), in closed form; the offset column is the mean
  of |sign(q̇(t))|, 1 unless the joint stands still;
- ``"smooth"``: tanh(v / v_s) of the velocity at t(k) (v as for ``"window"``, or the measured
  velocity), v_s = :data:`SMOOTH_VELOCITY`, and |tanh(v / v_s)| for the offset column. A
  joint that stands still (|v| ≪ v_s) gets no Coulomb torque: on a real log the velocity of a
  joint at rest is measurement noise, whose sign flips the ±fc of the other two columns from
  sample to sample (on the TIAGo log of ``docs/real_robots.md``, whose last 12 s stand
  still, those flips were most of the held-out error); where it moves (|v| ≫ v_s) it is sign.
  With the Coulomb offset column (``coulomb_offset=True``: |tanh(v / v_s)|) the law is
  asymmetric: fc⁺ for q̇ > 0, fc⁻ below.

All three stay linear in the parameters (the column is data, the coefficient is fitted). With a
filter (:mod:`robodyn.signals.filtering`), which runs over q and τ before the differences, both
columns also pass through the same filter, so that the filtered τ, a linear filter of the
friction torque too, is matched by the same filter of the friction's columns (the
rigid-body and viscous columns, smooth functions of the filtered signals, need no second
pass). :func:`friction_torque` gives a robot's own friction law through the same pipeline,
for the true model's floor (:func:`robodyn.protocols.torque_error`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..checks import check_choice
from .filtering import FilterSettings, smooth

__all__ = ["COULOMB_COLUMNS", "centre_velocity", "check_coulomb_column", "coulomb_columns", "coulomb_law",
           "friction_torque", "window_mean", "window_sign"]

#: The Coulomb columns (see the module).
COULOMB_COLUMNS = ("sign", "window", "smooth")
#: The velocity scale of the ``"smooth"`` column, rad/s (m/s for a prismatic joint): the
#: Coulomb torque reaches 76 % of fc at v_s, 96 % at 2 v_s. Measured velocity noise at rest is
#: ~1e-4 rad/s on the logs of docs/real_robots.md; friction transitions there are ~0.01 rad/s.
SMOOTH_VELOCITY = 0.01


def check_coulomb_column(value: object) -> str:
    """``value`` if it names a Coulomb column; else a one-line SettingsError."""
    return check_choice(value, COULOMB_COLUMNS, "coulomb_column",
                        "'sign' (sign of q̇(k)), 'window' (its mean over the γ window) or 'smooth' (tanh(q̇/v_s))")


def coulomb_law(qd: ArrayLike, column: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The Coulomb and offset signals at a velocity ``qd`` (any shape, rad/s) of a model
    identified with ``column``: what its friction is at that velocity, held constant.

    ``"sign"`` and ``"window"`` (whose window mean is sign(q̇) for a velocity held over the
    window): sign(q̇) and |sign(q̇)|; ``"smooth"``: tanh(q̇/v_s) and its magnitude. The
    model's ``friction``, ``bias`` and ``inverse_dynamics`` use this law, so that a
    controller or simulator sees the friction the fit identified.
    """
    v = np.asarray(qd, dtype=float)
    c = np.tanh(v / SMOOTH_VELOCITY) if column == "smooth" else np.sign(v)
    return c, np.abs(c)


def _window_cdf(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """The triangle weight's mass on [−1, s], s in [−1, 1] (in units of Tp)."""
    return np.where(s <= 0.0, 0.5 * (1.0 + s) ** 2, 1.0 - 0.5 * (1.0 - s) ** 2)


def _reversal(v: NDArray[np.float64], a: NDArray[np.float64], Tp: float) -> NDArray[np.float64]:
    """Where v + a·Tp·s crosses zero, s clipped to [−1, 1] (±1 where it does not cross)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -v / (a * Tp)
    return np.clip(np.where(np.isfinite(s), s, 1.0), -1.0, 1.0)


def window_sign(v: ArrayLike, a: ArrayLike, Tp: float) -> NDArray[np.float64]:
    """Triangle-weighted mean of sign(q̇(t)) over [t(k) − Tp, t(k) + Tp], q̇(t) = v + a (t − t(k)).

    With s the time in units of Tp and s* = −v/(a Tp) the reversal, the mean is
    ``sign(a)·(1 − 2 W(s*))``, W(s) = (1 + s)²/2 for s ≤ 0 and 1 − (1 − s)²/2 for s ≥ 0 the
    weight's mass before s (s* clipped to [−1, 1]: no reversal inside the window gives ±1);
    ``sign(v)`` where a = 0.

    Parameters
    ----------
    v : array_like
        q̇ at t(k), rad/s (the central difference (q(k+1) − q(k−1))/(2 Tp)).
    a : array_like, same shape
        q̈ over the window, rad/s² (γ(k)).
    Tp : float
        Sampling period, s.

    Returns
    -------
    ndarray, the shape of `v`
        In [−1, 1], dimensionless.
    """
    v, a = np.asarray(v, dtype=float), np.asarray(a, dtype=float)
    moving = np.sign(a) * (1.0 - 2.0 * _window_cdf(_reversal(v, a, Tp)))
    return np.where(a != 0.0, moving, np.sign(v))


#: Gauss–Legendre nodes and weights on [−1, 1] for each smooth piece of :func:`window_mean`.
_GAUSS = np.polynomial.legendre.leggauss(4)


def window_mean(f, v: ArrayLike, a: ArrayLike, Tp: float) -> NDArray[np.float64]:
    """Triangle-weighted mean of ``f(q̇(t))`` over [t(k) − Tp, t(k) + Tp], q̇(t) = v + a (t − t(k)).

    ``f`` maps velocities (M, n) rad/s to (M, n) values joint by joint (column j depends
    on column j only: the friction laws of :mod:`robodyn.robots`) and is smooth on each
    side of q̇ = 0. The window is cut at its centre (the kink of the weight) and at the
    reversal s* (:func:`window_sign`); each of the three pieces gets a 4-point
    Gauss–Legendre rule, exact for a law that is a polynomial of degree ≤ 6 on each side
    (viscous plus Coulomb: exactly).

    Parameters
    ----------
    f : callable
        E.g. ``robot.friction`` (N·m).
    v, a : array_like, shape (N, n)
        q̇ at t(k), rad/s, and q̈, rad/s², as for :func:`window_sign`.
    Tp : float
        Sampling period, s.

    Returns
    -------
    ndarray, shape (N, n)
        The mean, in the units of ``f``.
    """
    v, a = np.atleast_2d(np.asarray(v, dtype=float)), np.atleast_2d(np.asarray(a, dtype=float))
    s_star = _reversal(v, a, Tp)
    cuts = np.stack([np.full_like(v, -1.0), np.minimum(s_star, 0.0), np.maximum(s_star, 0.0),
                     np.full_like(v, 1.0)])  # three pieces, each smooth (one may be empty)
    x, w = _GAUSS
    total = np.zeros_like(v)
    for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
        half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
        s = mid[None] + half[None] * x[:, None, None]  # (4, N, n) nodes inside the piece
        values = np.asarray(f((v[None] + a[None] * Tp * s).reshape(-1, v.shape[1])), dtype=float)
        total += np.einsum("i,iNn->Nn", w, values.reshape(s.shape) * (1.0 - np.abs(s))) * half
    return total


def centre_velocity(qd: NDArray[np.float64], gamma: NDArray[np.float64], Tp: float,
                    discretisation: str) -> NDArray[np.float64]:
    """q̇ at t(k) from a discretisation's velocity (K, n): "zoh"'s central difference itself,
    "paper"'s backward difference + (Tp/2) γ(k), rad/s."""
    return qd if discretisation == "zoh" else qd + 0.5 * Tp * gamma


def _filtered(x: NDArray[np.float64], Tp: float, settings: FilterSettings | None) -> NDArray[np.float64]:
    return x if settings is None or settings.kind == "none" else smooth(x, Tp, settings)


def coulomb_columns(qd: NDArray[np.float64], gamma: NDArray[np.float64], Tp: float, discretisation: str,
                    column: str, settings: FilterSettings | None = None, *, measured: bool = False
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The Coulomb and offset columns of one episode's samples (see the module).

    Parameters
    ----------
    qd, gamma : ndarray, shape (K, n)
        The discretisation's velocity (rad/s) and γ(k) (rad/s²) of consecutive samples of
        one episode (a filter runs along them).
    Tp : float
        Sampling period, s.
    discretisation : {"paper", "zoh"}
    column : {"sign", "window", "smooth"}
    settings : FilterSettings, optional
        The filter of the signals; the columns pass through it too.
    measured : bool
        ``qd`` is a measured velocity, q̇ at t(k) itself for either discretisation (not
        "paper"'s backward difference, which :func:`centre_velocity` moves to t(k)).

    Returns
    -------
    coulomb, offset : ndarray, shape (K, n)
        Dimensionless.
    """
    v = qd if measured else centre_velocity(qd, gamma, Tp, discretisation)
    if column == "sign":
        c = np.sign(qd)
        off = np.abs(c)
    elif column == "smooth":
        c = np.tanh(v / SMOOTH_VELOCITY)
        off = np.abs(c)
    else:
        c = window_sign(v, gamma, Tp)
        off = ((v != 0.0) | (gamma != 0.0)).astype(float)
    return _filtered(c, Tp, settings), _filtered(off, Tp, settings)


def friction_torque(friction: Callable[[NDArray[np.float64]], NDArray[np.float64]], qd: NDArray[np.float64],
                    gamma: NDArray[np.float64], Tp: float, discretisation: str, column: str,
                    settings: FilterSettings | None = None) -> NDArray[np.float64]:
    """A friction law along one episode's samples as a model with ``column`` sees it, N·m.

    ``friction(q̇)`` (e.g. ``robot.friction``, elementwise per joint) at the
    discretisation's velocity for ``"sign"``, at the velocity at t(k) for ``"smooth"``, its
    :func:`window_mean` for ``"window"``;
    then through the filter, as :func:`coulomb_columns`. Arguments as there; (K, n).
    """
    if column == "sign":
        F = np.asarray(friction(qd), dtype=float)
    elif column == "smooth":  # the robot's own law, at the velocity the smooth column sees
        F = np.asarray(friction(centre_velocity(qd, gamma, Tp, discretisation)), dtype=float)
    else:
        F = window_mean(friction, centre_velocity(qd, gamma, Tp, discretisation), gamma, Tp)
    return _filtered(F, Tp, settings)
