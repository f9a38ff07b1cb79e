"""The dynamics vocabulary every robot and every identified model kind speaks.

Units: q in rad (m for a prismatic joint), q̇ in rad/s, q̈ in rad/s², τ in N·m (N),
M in kg·m².

This is the one place where the three words are defined; robots
(:class:`robodyn.robots.Robot`), identified models (:class:`robodyn.models.base.IdentifiedModel`),
controllers (:mod:`robodyn.control`) and the protocols (:mod:`robodyn.protocols`) use them
with these meanings and no other:

- ``inertia(q)``, (N, n, n) kg·m²: M(q).
- ``inverse_dynamics(q, qd, qdd)``, (N, n) N·m: the whole joint torque that produces q̈ at
  (q, q̇) — inertia, Coriolis and centrifugal, gravity, friction and offsets.
- ``bias(q, qd)``, (N, n) N·m: everything in it but ``M(q) q̈``, so that
  ``inverse_dynamics(q, qd, qdd) = M(q) qdd + bias(q, qd)`` and the forward dynamics is
  ``q̈ = M(q)⁻¹ (τ − bias(q, q̇))``. For a robot, ``bias = C(q, q̇) q̇ + G(q) + friction(q̇)``.
- ``friction(qd)``, (N, n) N·m: the part of ``bias`` that friction contributes, the torque
  the drives must add to overcome it. It opposes the motion, so ``friction(q̇)_i · q̇_i ≥ 0``
  (e.g. ``viscous · q̇ + coulomb · sign(q̇)``). A model that does not separate its friction
  from the rest of ``bias`` (the paper's NIIM and IIM, PDNIIM, PDIIM) answers zeros: its
  friction, if it learned any, stays inside ``bias``.

The paper's discrete-time networks (NIIM, IIM) answer in continuous form through the
backward difference they were trained on: ``bias(q, qd) = H_NN(q, q − Tp·q̇)`` (NIIM),
``−M̄_NN(q)⁻¹ P_NN(q, q − Tp·q̇)`` (IIM); their ``inverse_dynamics`` is ``M q̈`` plus that.

A controller that feeds friction forward at another velocity than the measured one (the
reference velocity, :class:`robodyn.control.ComputedTorque`) writes it with these words
only: ``bias(q, q̇) − friction(q̇) + friction(q̇_d)`` (:func:`bias_with_friction_at`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["bias_with_friction_at", "friction_of", "no_friction"]


def no_friction(qd: Any) -> np.ndarray:
    """Zeros shaped as ``qd``: the friction of a model that keeps none apart from its bias, N·m."""
    return np.zeros(np.shape(qd))


def friction_of(model: Any, qd: Any) -> np.ndarray:
    """``model.friction(qd)`` (N·m), zeros for an object without one (a plain M/bias model)."""
    friction = getattr(model, "friction", None)
    return no_friction(qd) if friction is None else np.asarray(friction(qd), dtype=float)


def bias_with_friction_at(model: Any, q: Any, qd: Any, qd_friction: Any) -> np.ndarray:
    """``bias(q, qd)`` with its friction taken at ``qd_friction`` instead of ``qd``, N·m.

    ``bias(q, q̇) − friction(q̇) + friction(q̇_f)``: the rigid-body part at the measured
    state, the friction at the velocity the caller chooses (a controller's reference).

    Parameters
    ----------
    model : robot or identified model
        Anything with ``bias(q, qd)`` and, optionally, ``friction(qd)``.
    q, qd, qd_friction : array_like, shape (n,) or (N, n)
        Positions, rad; velocities, rad/s.

    Returns
    -------
    h : ndarray, shape (n,) or (N, n)
        N·m.
    """
    h = np.asarray(model.bias(q, qd), dtype=float)
    if getattr(model, "friction", None) is None:
        return h
    return h - friction_of(model, qd) + friction_of(model, qd_friction)
