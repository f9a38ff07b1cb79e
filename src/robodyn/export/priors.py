"""Priors and scales of the standard parameters of a rigid-body model.

Units: SI and radians: per body m (kg), h = m c (kg·m), inertia about the joint frame's
origin (kg·m²); per joint armature (kg·m²), viscous (N·m·s/rad), Coulomb (N·m).

- ``"robot"``: the robot's own parameters (a URDF's inertials, and motor inertia and
  friction as loaded), through :func:`robodyn.identification.parameter_vector`.
- ``"neutral"``: for a robot whose inertial data the estimator must not use (the
  built-in ones): every body a uniform solid rod from its joint to the mean of its child
  joints, radius a quarter of the robot's mean link length l (a solid sphere of diameter
  l where a body has no child joint), all of one mass ``m̄ = mean diag M̂(q) / (n_b l²)``
  over seeded states (M̂ the identified inertia); no armature and no friction.

Scales: body i's mass scale ``m_s = max(m₀ᵢ, m₀_max / 10)`` and the length l give
``(m_s, m_s l ×3, m_s l² ×6)``; armature ``m_s l²`` of the joint's body; friction and
offsets ``m_s g l`` (N·m, g = 9.81 m/s²: the body's gravity torque; N·m·s/rad per 1 rad/s
for viscous), so that a prior of no friction pulls a real drive's friction no harder than
its inertials.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..checks import check_array
from ..errors import SettingsError
from ..identification.pseudo_inertia import from_pseudo_inertia
from ..identification.regressor import parameter_vector
from ..robots.urdf import URDFRobot

#: m/s², the torque scale's gravity.
STANDARD_GRAVITY = 9.81

__all__ = ["link_geometry", "neutral_prior", "resolve_prior", "scales"]


def link_geometry(pin_model: Any) -> tuple[list[NDArray[np.float64]], float]:
    """Each body's mean offset to its child joints (3,) m (zero if none), and the mean
    nonzero link length l, m (0.1 m if every offset is zero)."""
    nb = pin_model.njoints - 1
    offsets = []
    for i in range(1, nb + 1):
        children = [np.array(pin_model.jointPlacements[j].translation) for j in range(1, nb + 1)
                    if pin_model.parents[j] == i]
        offsets.append(np.mean(children, axis=0) if children else np.zeros(3))
    lengths = [float(np.linalg.norm(v)) for v in offsets if np.linalg.norm(v) > 1e-9]
    return offsets, float(np.mean(lengths)) if lengths else 0.1


def neutral_prior(model: Any, pin_model: Any, states: NDArray[np.float64], n_drive: int) -> NDArray[np.float64]:
    """The neutral prior (10 n_b + n_drive,): uniform rods or spheres, no drive terms.

    ``states`` (N, n) rad are where the identified M̂ sets the common mass.
    """
    offsets, length = link_geometry(pin_model)
    mass = float(np.mean(np.diagonal(model.inertia(states), axis1=1, axis2=2))) / (len(offsets) * length**2)
    mass = mass if np.isfinite(mass) and mass > 0 else 1.0
    radius = length / 4
    bodies = []
    for v in offsets:
        L = float(np.linalg.norm(v))
        if L > 1e-9:
            u = np.outer(v, v) / L**2
            S = mass * (L**2 / 12 * u + radius**2 / 4 * (np.eye(3) - u))  # second moments about the COM
        else:
            S = mass * length**2 / 20 * np.eye(3)  # solid sphere of radius l/2: r²/5 per axis
        c = v / 2
        J = np.zeros((4, 4))
        J[:3, :3], J[:3, 3], J[3, :3], J[3, 3] = S + mass * np.outer(c, c), mass * c, mass * c, mass
        bodies.append(J)
    return np.concatenate([from_pseudo_inertia(np.array(bodies)).ravel(), np.zeros(n_drive)])


def resolve_prior(prior: Any, model: Any, robot: Any, pin_model: Any, states: NDArray[np.float64],
                  p: int) -> tuple[NDArray[np.float64], str]:
    """The prior vector (p,) in the model's column order, and its kind
    (``"robot"``, ``"neutral"``, ``"given"``). ``prior`` may have a ``vector`` attribute."""
    nb = pin_model.njoints - 1
    prior = getattr(prior, "vector", prior)
    if prior is None:
        prior = "robot" if isinstance(robot, URDFRobot) else "neutral"
    if isinstance(prior, str):
        if prior == "neutral":
            return neutral_prior(model, pin_model, states, p - 10 * nb), "neutral"
        if prior == "robot":
            pi = parameter_vector(robot, armature=bool(model.armature), viscous=bool(model.viscous),
                                  coulomb=bool(model.coulomb))
            return np.concatenate([pi, np.zeros(p - len(pi))]), "robot"  # no Coulomb offset
        raise SettingsError(f"<argument>: prior {prior[:40]!r} is unknown; fix: pass None, 'robot', "
                            f"'neutral' or {p} standard parameters")
    wrong = (f"<argument>: prior has shape {np.shape(prior)} or non-finite values; fix: pass "
             f"{p} finite standard parameters in the order of the model's columns")
    vector = check_array(prior, wrong, type_message=wrong, shape=(p,))
    return vector, "given"


def scales(prior: NDArray[np.float64], nb: int, n: int, kinds: list[str], length: float,
           fallback_mass: float) -> NDArray[np.float64]:
    """The scale of each parameter (p,) for a prior; ``fallback_mass`` (kg) if it has no mass."""
    masses = prior[: 10 * nb: 10]
    top = masses.max() if masses.max() > 0 else fallback_mass
    m_s = np.maximum(masses, 0.1 * top)
    body = np.outer(m_s, [1.0, length, length, length] + [length**2] * 6).ravel()
    drive = [m_s * length**2 if k == "armature" else m_s * STANDARD_GRAVITY * length for k in kinds]
    return np.concatenate([body, *drive])
