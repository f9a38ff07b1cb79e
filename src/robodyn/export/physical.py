"""Physically consistent standard parameters that reproduce a rigid-body model's base ones.

Units: SI and radians. Per body m (kg), h = m c (kg·m, c in the body's joint frame), the
inertia about the joint frame's origin (kg·m²); per joint armature (kg·m²), viscous
(N·m·s/rad), Coulomb and Coulomb offset (N·m).

A :class:`~robodyn.models.rigid_body.RigidBody` identifies only the base parameters
``π_b = K π`` (K = [1 β] in the base's column order), and many standard sets π share them.
:func:`physical_parameters` picks the consistent set nearest a prior π₀:

    minimise ‖D (π − π₀)‖²  subject to  W (K π − π_b) = 0,
    every body's pseudo-inertia J_i ⪰ ε m_s,i T²,  armature, viscous, Coulomb ≥ 0,

with D dividing each parameter by its scale (:mod:`.priors`: m_s, m_s l, m_s l² per body,
l the mean link length), T = diag(l, l, l, 1) and ε =
:data:`~robodyn.identification.consistent.MARGIN` (a margin
that keeps every J definite after rounding and decimal output). W is the R factor of the
base regressor at seeded random states of the structural base's box, normalised so that
``‖W e‖`` is the relative RMS torque of a base error e, ``‖Y_b e‖ / ‖Y_b π_b‖``
(:attr:`PhysicalParameters.base_residual`). Base parameters the data did not excite
(infinite ``base_std_``) are left out of W: the prior sets them.

The problem is convex (J is linear in π): the identification's own solver solves it
(:func:`robodyn.identification.consistent.nearest_consistent`, an SDP by cvxpy and
Clarabel, the equality exact through its null space); when the equality cannot be met, the
identified base set is not itself consistent (``identified_consistent`` False) and the
answer is the consistent set of least torque mismatch, the prior only breaking ties.

A model identified consistently (``RigidBody(consistent=True)``, the default for a URDF
robot) already holds a consistent standard set with its base parameters: without an
explicit prior, that set is the answer (prior ``"fit"``).

Priors (:mod:`.priors`): ``"robot"``, the robot's own parameters (a URDF's inertials, motor
inertia and friction as loaded), the default for a URDF robot; ``"neutral"``, the default
for a built-in robot, whose inertial data the estimator must not use (uniform rods of one
mass set by the identified inertia); or any (p,) vector in the model's column order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import SettingsError
from ..identification.consistent import is_consistent, nearest_consistent
from ..models.rigid_body_consistent import DRIVE_KINDS, FREE_KINDS
from . import priors
from ..identification.pseudo_inertia import pseudo_inertia
from ..identification.regressor import pinocchio_model
from ..models.rigid_body import RigidBody
from ..models.rigid_body_dynamics import STRUCTURAL_BOX

__all__ = ["PhysicalParameters", "physical_parameters"]

#: Seed and count of the states of W (the box is the structural base's).
STATES_SEED, MIN_STATES = 0xE4907, 200
_FIX = "fix: export a RigidBody model (robodyn train --model rigid-body)"


@dataclass(frozen=True, eq=False)
class PhysicalParameters:
    """A physically consistent standard parameter set of a rigid-body model.

    Attributes
    ----------
    names : tuple of str, length p
        The model's regressor columns (``"link2.m"``, ``"joint1.armature"``, ...).
    body_names, joint_names : tuple of str
        The n_b bodies and n joints, in the model's order.
    standard : ndarray (n_b, 10)
        m (kg), h = m c (kg·m), inertia about the joint frame's origin I_xx, I_xy, I_yy,
        I_xz, I_yz, I_zz (kg·m²), in the joint frame (Pinocchio's order).
    drive : dict of str to ndarray (n,)
        ``"armature"`` (kg·m²), ``"viscous"`` (N·m·s/rad), ``"coulomb"``,
        ``"coulomb_offset"`` (N·m): those the model identifies.
    base_residual : float
        ‖Y_b (K π − π_b)‖ / ‖Y_b π_b‖ over the seeded states: relative RMS torque mismatch.
    base_error : ndarray (r,)
        K π − π_b in the base parameters' units (0 where a parameter was not excited).
    identified_consistent : bool
        Whether the identified π_b itself is the image of a consistent set.
    prior : str
        ``"robot"``, ``"neutral"``, ``"given"`` or ``"fit"`` (the model's own consistent set).
    prior_distance : float
        RMS of D (π − π₀): deviation from the prior in units of the parameters' scales.
    method : str
        How the set was found: ``"fit"``, ``"closed form"`` (the projection of the prior was
        consistent) or the conic solver's status.
    """

    names: tuple[str, ...]
    body_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    standard: NDArray[np.float64]
    drive: dict[str, NDArray[np.float64]]
    base_residual: float
    base_error: NDArray[np.float64]
    identified_consistent: bool
    prior: str
    prior_distance: float
    method: str

    @property
    def vector(self) -> NDArray[np.float64]:
        """π (p,) in the order of :attr:`names`."""
        return np.concatenate([self.standard.ravel(), *self.drive.values()])

    @property
    def mass(self) -> NDArray[np.float64]:
        """Body masses (n_b,), kg."""
        return self.standard[:, 0].copy()

    @property
    def com(self) -> NDArray[np.float64]:
        """Centres of mass (n_b, 3) in the joint frames, m."""
        return self.standard[:, 1:4] / self.standard[:, :1]

    @property
    def inertia_com(self) -> NDArray[np.float64]:
        """Inertia about each centre of mass, joint-frame axes, (n_b, 3, 3) kg·m²."""
        J = self.pseudo_inertia
        m = J[:, 3, 3, None, None]
        S = J[:, :3, :3] - J[:, :3, 3, None] * J[:, None, 3, :3] / m  # second moments about the COM
        return np.trace(S, axis1=1, axis2=2)[:, None, None] * np.eye(3) - S

    @property
    def pseudo_inertia(self) -> NDArray[np.float64]:
        """Pseudo-inertias (n_b, 4, 4), kg·m² (the last diagonal entry in kg)."""
        return pseudo_inertia(self.standard)

    def min_eigenvalues(self) -> NDArray[np.float64]:
        """Smallest eigenvalue of each body's pseudo-inertia (n_b,); all > 0 when consistent."""
        return np.linalg.eigvalsh(self.pseudo_inertia)[:, 0]


# ------------------------------------------------------------------------------ the problem
def _rigid_body(model: Any):
    if not isinstance(model, RigidBody):
        kind = getattr(model, "kind", type(model).__name__)
        raise SettingsError(f"a {kind} model has no standard rigid-body parameters to export; only "
                            f"RigidBody models can be exported; {_FIX}")
    model._check_fitted()
    return model


def _columns(model, robot) -> tuple[list[str], list[str]]:
    """The model's p column names and its switched-on drive kinds."""
    return model._columns(robot), [k for k in DRIVE_KINDS if getattr(model, k, False)]


def _states(n: int, p: int) -> tuple[NDArray[np.float64], ...]:
    """Seeded (q, q̇, q̈) states (N, n) each, in the box of the structural base."""
    rng = np.random.default_rng(STATES_SEED)
    count = max(MIN_STATES, 10 * p // n)
    return tuple(rng.uniform(-b, b, (count, n)) for b in STRUCTURAL_BOX)


def _regressor(model, pin_model, states) -> NDArray[np.float64]:
    """The model's full regressor (N, n, p) at (q, q̇, q̈) states (N, n) each."""
    q, qd, qdd = states
    return model._regress(pin_model, pin_model.createData(), q, qd, qdd)


def physical_parameters(model: Any, *, prior: Any = None) -> PhysicalParameters:
    """The physically consistent standard parameters nearest a prior with the model's base ones.

    Parameters
    ----------
    model : RigidBody
        A fitted rigid-body model (any other kind has no standard parameters).
    prior : None, "robot", "neutral", PhysicalParameters or array_like (p,)
        The parameters to stay near where the data leave a choice (see the module
        docstring); default ``"robot"`` for a URDF robot, ``"neutral"`` for a built-in one.

    Returns
    -------
    PhysicalParameters
        Every body consistent (pseudo-inertia positive definite), the armature, viscous and
        Coulomb coefficients ≥ 0 (the Coulomb offset of either sign), with the base
        residual and the verdict on the identified base set.

    Raises
    ------
    SettingsError
        Not a RigidBody model, or an unusable prior.
    NotFittedError
        The model is not fitted.
    """
    model = _rigid_body(model)
    robot = model.robot_
    pin_model = pinocchio_model(robot)
    nb, n = pin_model.njoints - 1, pin_model.nv
    names, kinds = _columns(model, robot)
    p, base = len(names), model.base_
    K = np.zeros((base.rank, p))
    K[:, list(base.independent)], K[:, list(base.dependent)] = np.eye(base.rank), base.beta
    excited = np.isfinite(model.base_std_)
    states = _states(n, p)
    Yb = _regressor(model, pin_model, states)[..., list(base.independent)].reshape(-1, base.rank)[:, excited]
    R = np.linalg.qr(Yb, mode="r") / np.sqrt(len(Yb))
    target = model.base_parameters_[excited]
    size = float(np.linalg.norm(R @ target))
    W = R / (size if size > 0 else 1.0)  # ‖W e‖: relative RMS torque of a base error e
    pi0, prior_kind = priors.resolve_prior(prior, model, robot, pin_model, states[0][:50], p)
    _, length = priors.link_geometry(pin_model)
    massless = pi0[: 10 * nb: 10].max() <= 0  # then the neutral prior's mass sets the scales
    fallback = float(priors.neutral_prior(model, pin_model, states[0][:50], 0)[0]) if massless else 1.0
    scale = priors.scales(pi0, nb, n, kinds, length, fallback)
    bounded = np.concatenate([np.zeros(10 * nb, bool)] + [np.full(n, k not in FREE_KINDS) for k in kinds])
    z0 = pi0 / scale
    own = (getattr(model, "consistent_", None) is not None and prior is None  # (a file's claim is checked)
           and is_consistent(model.full_parameters_ / scale, nb, bounded, 0.0)
           and np.allclose(K @ model.full_parameters_, model.base_parameters_, rtol=1e-9,
                           atol=1e-12 * float(np.abs(model.base_parameters_).max())))
    if own:  # identified consistently: its own set has its base parameters
        pi, met, method, prior_kind = model.full_parameters_.copy(), True, "fit", "fit"
    else:
        z, met, method = nearest_consistent(W @ K[excited] * scale, W @ target, z0, nb, bounded)
        pi = z * scale
    error = np.zeros(base.rank)
    error[excited] = K[excited] @ pi - target
    mismatch = float(np.linalg.norm(W @ (K[excited] @ pi - target)))
    start = np.cumsum([10 * nb] + [n] * len(kinds))
    return PhysicalParameters(
        names=tuple(names), body_names=tuple(names[10 * i].rsplit(".", 1)[0] for i in range(nb)),
        joint_names=tuple(list(pin_model.names)[1:]), standard=pi[: 10 * nb].reshape(nb, 10),
        drive={k: pi[start[i]:start[i] + n].copy() for i, k in enumerate(kinds)},
        base_residual=mismatch, base_error=error, identified_consistent=met,
        prior=prior_kind, prior_distance=float(np.sqrt(np.mean((pi / scale - z0) ** 2))), method=method)
