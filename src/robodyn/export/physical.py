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
l the mean link length), T = diag(l, l, l, 1) and ε = :data:`~.solver.MARGIN` (a margin
that keeps every J definite after rounding and decimal output). W is the R factor of the
base regressor at seeded random states of the structural base's box, normalised so that
``‖W e‖`` is the relative RMS torque of a base error e, ``‖Y_b e‖ / ‖Y_b π_b‖``
(:attr:`PhysicalParameters.base_residual`). Base parameters the data did not excite
(infinite ``base_std_``) are left out of W: the prior sets them.

The problem is convex (J is linear in π), and :mod:`.solver` solves it by a barrier method
with infeasible-start Newton steps for the equality; when the equality cannot be met, the
identified base set is not itself consistent (``identified_consistent`` False) and the
answer is the consistent set of least torque mismatch, the prior only breaking ties. (A
log-Cholesky chart of each J, Rucker and Wensing 2022, also keeps every body consistent,
but the nearest set often lies on the boundary of the cone, which such a chart reaches only
at infinity: in trials its least-squares solves stalled there.)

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
from . import priors, solver
from .pseudo_inertia import pseudo_inertia

__all__ = ["PhysicalParameters", "physical_parameters"]

#: Seed and count of the states of W (the box is the structural base's).
STATES_SEED, MIN_STATES = 0xE4907, 200
_DRIVE = ("armature", "viscous", "coulomb", "coulomb_offset")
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
        ``"robot"``, ``"neutral"`` or ``"given"``.
    prior_distance : float
        RMS of D (π − π₀): deviation from the prior in units of the parameters' scales.
    newton_steps : int
        Newton steps of the barrier method, in all.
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
    newton_steps: int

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
    from ..models.rigid_body import RigidBody

    if not isinstance(model, RigidBody):
        kind = getattr(model, "kind", type(model).__name__)
        raise SettingsError(f"a {kind} model has no standard rigid-body parameters to export; only "
                            f"RigidBody models can be exported; {_FIX}")
    model._check_fitted()
    return model


def _columns(model, robot) -> tuple[list[str], list[str]]:
    """The model's p column names and its switched-on drive kinds."""
    from ..identification.regressor import parameter_names, pinocchio_model

    names = parameter_names(robot, armature=bool(model.armature), viscous=bool(model.viscous),
                            coulomb=bool(model.coulomb))
    if model.coulomb_offset:
        names += [f"{j}.coulomb_offset" for j in list(pinocchio_model(robot).names)[1:]]
    return names, [k for k in _DRIVE if getattr(model, k)]


def _states(n: int, p: int) -> tuple[NDArray[np.float64], ...]:
    """Seeded (q, q̇, q̈) states (N, n) each, in the box of the structural base."""
    from ..models.rigid_body import STRUCTURAL_BOX

    rng = np.random.default_rng(STATES_SEED)
    count = max(MIN_STATES, 10 * p // n)
    return tuple(rng.uniform(-b, b, (count, n)) for b in STRUCTURAL_BOX)


def _regressor(model, pin_model, states) -> NDArray[np.float64]:
    """The model's full regressor (N, n, p) at (q, q̇, q̈) states (N, n) each."""
    from ..identification.regressor import regressor_batch

    q, qd, qdd = states
    Y = regressor_batch(pin_model, pin_model.createData(), q, qd, qdd,
                        (bool(model.armature), bool(model.viscous), bool(model.coulomb)))
    if model.coulomb_offset:
        extra = np.zeros(Y.shape[:2] + (pin_model.nv,))
        diag = np.arange(pin_model.nv)
        extra[:, diag, diag] = np.abs(np.sign(qd))
        Y = np.concatenate([Y, extra], axis=2)
    return Y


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
    from ..identification.regressor import pinocchio_model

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
    bounded = np.concatenate([np.zeros(10 * nb, bool)] + [np.full(n, k != "coulomb_offset") for k in kinds])
    z0 = pi0 / scale
    solution = solver.nearest(z0, priors.strictly_feasible(z0, nb, bounded), W @ K[excited] * scale,
                              W @ target, nb, bounded)
    pi = solution.z * scale
    error = np.zeros(base.rank)
    error[excited] = K[excited] @ pi - target
    start = np.cumsum([10 * nb] + [n] * len(kinds))
    return PhysicalParameters(
        names=tuple(names), body_names=tuple(names[10 * i].rsplit(".", 1)[0] for i in range(nb)),
        joint_names=tuple(list(pin_model.names)[1:]), standard=pi[: 10 * nb].reshape(nb, 10),
        drive={k: pi[start[i]:start[i] + n].copy() for i, k in enumerate(kinds)},
        base_residual=solution.mismatch, base_error=error, identified_consistent=solution.met,
        prior=prior_kind, prior_distance=float(np.sqrt(np.mean((solution.z - z0) ** 2))),
        newton_steps=solution.newton_steps)
