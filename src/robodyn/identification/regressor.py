"""The joint-torque regressor ``tau = Y(q, qd, qdd) @ pi`` and the robot's base parameters.

Units: SI and radians. ``q`` rad, ``qd`` rad/s, ``qdd`` rad/s², ``tau`` N·m. The parameter
vector ``pi`` holds, per body, Pinocchio's 10 standard parameters in Pinocchio's order
``m`` (kg), ``m·c_x, m·c_y, m·c_z`` (kg·m, centre of mass in the joint frame) and the
inertia about the joint frame's origin ``I_xx, I_xy, I_yy, I_xz, I_yz, I_zz`` (kg·m²),
then, per joint and each switchable, the armature (kg·m², column ``qdd_j``), the viscous
coefficient (N·m·s/rad, column ``qd_j``) and the symmetric Coulomb torque (N·m, column
``sign(qd_j)``). With the friction convention of :mod:`robodyn.dynamics`,
``tau = M qdd + C qd + G + F(qd)`` and ``F = viscous qd + coulomb sign(qd)``, so the
friction columns enter with a plus sign.

Pinocchio evaluates one sample per call: the batch is a Python loop over samples that
writes into one preallocated ``(N, n, p)`` array (about 4 ms per 1000 samples of the
PUMA 560 on the machine this was written on; Pinocchio's own call is most of it).

Base parameters: only some linear combinations of ``pi`` act on the torques. QR with
column pivoting of a regressor stacked over a rich trajectory finds a set of independent
columns and the matrix ``beta`` with ``Y @ pi == Y[:, independent] @ (pi_ind + beta @ pi_dep)``
for every ``pi`` (see :func:`base_parameters`).
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np
import pinocchio as pin
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ..errors import RobotError, SettingsError
from ..robots.base import Robot
from ..robots.pinocchio_robot import PinocchioRobot

__all__ = [
    "BaseParameters",
    "STANDARD_NAMES",
    "base_parameters",
    "condition_number",
    "parameter_names",
    "parameter_vector",
    "pinocchio_model",
    "regressor",
    "regressor_batch",
]

#: Pinocchio's order of the 10 standard parameters of one body.
STANDARD_NAMES = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def pinocchio_model(robot: Robot) -> pin.Model:
    """The Pinocchio model behind `robot` (a :class:`PinocchioRobot` or ``pinocchio_model()``).

    Raises
    ------
    RobotError
        If the robot has neither (the regressor needs Pinocchio's kinematics).
    """
    if isinstance(robot, PinocchioRobot):
        return robot.model
    build = getattr(robot, "pinocchio_model", None)
    if callable(build):
        return build()
    raise RobotError(
        f"<robot>: {getattr(robot, 'name', type(robot).__name__)} has no Pinocchio model, so "
        "it has no torque regressor; fix: use a PinocchioRobot (puma560, a URDF) or give "
        "the robot a pinocchio_model() method"
    )


def _friction_of(robot: Robot, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Viscous and symmetric Coulomb coefficients (n,) of a robot, zeros where it has none."""
    if isinstance(robot, PinocchioRobot):
        viscous = getattr(robot, "_viscous", np.zeros(n))
        pos = getattr(robot, "_coulomb_pos", np.zeros(n))
        neg = getattr(robot, "_coulomb_neg", np.zeros(n))
        coulomb = 0.5 * (np.asarray(pos) - np.asarray(neg))  # neg is ≤ 0
    else:
        viscous = getattr(robot, "viscous", np.zeros(n))
        coulomb = getattr(robot, "coulomb", np.zeros(n))
    return np.array(viscous, dtype=float).reshape(n), np.array(coulomb, dtype=float).reshape(n)


def _body_names(model: pin.Model) -> list[str]:
    """Name of each joint's body: its first BODY frame (merged bodies come later), else the
    joint's own name."""
    first: dict[int, str] = {}
    for frame in model.frames:
        j = int(frame.parentJoint)
        if frame.type == pin.FrameType.BODY and j >= 1 and j not in first:
            first[j] = frame.name
    return [first.get(j, model.names[j]) for j in range(1, model.njoints)]


def parameter_names(
    robot: Robot, *, armature: bool = True, viscous: bool = True, coulomb: bool = True
) -> list[str]:
    """Names of the p columns of :func:`regressor`, e.g. ``"link3.m"``, ``"joint2.armature"``.

    Parameters
    ----------
    robot : Robot
        A robot with a Pinocchio model (see :func:`pinocchio_model`).
    armature, viscous, coulomb : bool
        The same switches as :func:`regressor`.

    Returns
    -------
    names : list of str, length p
        ``"<body>.<m|mx|my|mz|Ixx|Ixy|Iyy|Ixz|Iyz|Izz>"`` per body, then
        ``"<joint>.armature"``, ``"<joint>.viscous"``, ``"<joint>.coulomb"`` per joint.
    """
    model = pinocchio_model(robot)
    names = [f"{body}.{s}" for body in _body_names(model) for s in STANDARD_NAMES]
    joints = list(model.names)[1:]
    for on, what in ((armature, "armature"), (viscous, "viscous"), (coulomb, "coulomb")):
        if on:
            names += [f"{j}.{what}" for j in joints]
    return names


def parameter_vector(
    robot: Robot, *, armature: bool = True, viscous: bool = True, coulomb: bool = True
) -> NDArray[np.float64]:
    """The robot's true parameter vector ``pi`` (p,), in the order of :func:`parameter_names`.

    Rigid-body parameters come from ``model.inertias[i].toDynamicParameters()``, armature
    from ``model.armature`` (zero for a robot without one), viscous and Coulomb friction
    from the robot (zero if it has no friction). The regressor's Coulomb column is
    symmetric, ``sign(qd)``: where a robot's Coulomb torques for positive and negative
    velocity differ (the PUMA 560 with ``friction=True``), the entry is their mean
    magnitude ``(coulomb_pos - coulomb_neg) / 2`` and ``Y @ pi`` then misses the
    asymmetric part ``(coulomb_pos + coulomb_neg) / 2`` of the friction torque.

    Returns
    -------
    pi : ndarray, shape (p,)
        Units as in the module docstring.
    """
    model = pinocchio_model(robot)
    n = int(model.nv)
    parts = [np.asarray(model.inertias[i].toDynamicParameters()) for i in range(1, model.njoints)]
    visc, coul = _friction_of(robot, n)
    if armature:
        parts.append(np.array(model.armature, dtype=float))
    if viscous:
        parts.append(visc)
    if coulomb:
        parts.append(coul)
    return np.concatenate(parts)


def regressor(
    robot: Robot,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    *,
    armature: bool = True,
    viscous: bool = True,
    coulomb: bool = True,
) -> NDArray[np.float64]:
    """Joint-torque regressor Y with ``tau = Y @ pi`` (``pi`` from :func:`parameter_vector`).

    Parameters
    ----------
    robot : Robot
        A :class:`~robodyn.robots.PinocchioRobot` or a robot with ``pinocchio_model()``.
    q, qd, qdd : array_like, shape (n,) or (N, n)
        Joint positions (rad), velocities (rad/s), accelerations (rad/s²).
    armature, viscous, coulomb : bool
        Append one column per joint: ``qdd_j``, ``qd_j``, ``sign(qd_j)`` (each only in
        row j).

    Returns
    -------
    Y : ndarray, shape (n, p) or (N, n, p)
        ``p = 10 n_bodies + n (armature + viscous + coulomb)``; rows are joints, N·m per
        unit of each parameter.

    Raises
    ------
    RobotError
        If the robot has no Pinocchio model or the arrays have the wrong shape.
    """
    model = pinocchio_model(robot)
    (q, qd, qdd), single = robot._states(q=q, qd=qd, qdd=qdd)
    Y = regressor_batch(model, model.createData(), q, qd, qdd, (armature, viscous, coulomb))
    return Y[0] if single else Y


def regressor_batch(
    model: pin.Model,
    data: pin.Data,
    q: NDArray[np.float64],
    qd: NDArray[np.float64],
    qdd: NDArray[np.float64],
    flags: tuple[bool, bool, bool] = (True, True, True),
    coulomb: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The kernel of :func:`regressor`, without validation: (N, n) float64 in, (N, n, p) out.

    `flags` switches the armature, viscous and Coulomb columns; `coulomb` (N, n), if given,
    fills the Coulomb columns instead of ``sign(qd)`` (e.g.
    :func:`robodyn.signals.friction.window_sign`).
    """
    N, n = q.shape
    p_rigid = 10 * (model.njoints - 1)
    Y = np.zeros((N, n, p_rigid + n * sum(flags)))
    rigid = Y[:, :, :p_rigid]
    regress = pin.computeJointTorqueRegressor
    for k in range(N):
        rigid[k] = regress(model, data, q[k], qd[k], qdd[k])
    diag = np.arange(n)
    col = p_rigid
    for on, values in zip(flags, (qdd, qd, np.sign(qd) if coulomb is None else coulomb)):
        if on:
            Y[:, diag, col + diag] = values
            col += n
    return Y


def _stack(Y: ArrayLike, what: str) -> NDArray[np.float64]:
    W = np.asarray(Y, dtype=float)
    if W.ndim == 3:
        W = W.reshape(-1, W.shape[-1])
    if W.ndim != 2 or W.shape[0] == 0 or W.shape[1] == 0:
        raise SettingsError(
            f"<array>: {what} has shape {np.shape(Y)}; fix: pass the regressor (N, n, p) "
            "or stacked (N*n, p)"
        )
    if not np.all(np.isfinite(W)):
        raise SettingsError(f"<array>: {what} holds NaN or Inf; fix: pass finite q, qd, qdd")
    return W


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """A set of base parameters: independent regressor columns and how the others fold in.

    ``Y @ pi == Y[..., independent] @ (pi[independent] + beta @ pi[dependent])`` for every
    ``pi`` (to rounding), where the regressor's structure is that of the trajectory it was
    computed from (a rich random one finds the robot's structural base).

    Attributes
    ----------
    independent : tuple of int
        The r base columns of Y, ascending (``columns`` is the same).
    dependent : tuple of int
        The other p - r columns, ascending.
    beta : ndarray, shape (r, p - r)
        ``Y[:, dependent] == Y[:, independent] @ beta`` (to rounding); dimensionless ratios
        of parameter units (e.g. m² where a mass folds into an inertia).
    rank : int
        r.
    p : int
        Number of standard parameters (columns of Y).
    tol : float
        The threshold on ``|R_ii|`` that set the rank, in the units of Y.
    r_diag : ndarray, shape (min(N n, p),)
        ``|R_ii|`` of the pivoted QR, descending-ish, in pivot order.
    """

    independent: tuple[int, ...]
    dependent: tuple[int, ...]
    beta: NDArray[np.float64]
    rank: int
    p: int
    tol: float
    r_diag: NDArray[np.float64]

    @property
    def columns(self) -> tuple[int, ...]:
        """The base columns of Y (the same as :attr:`independent`)."""
        return self.independent

    def project(self, pi: ArrayLike) -> NDArray[np.float64]:
        """Base parameters ``pi_base = pi[independent] + beta @ pi[dependent]``, shape (r,)."""
        pi = np.asarray(pi, dtype=float)
        if pi.shape[-1:] != (self.p,):
            raise SettingsError(
                f"<array>: pi has shape {pi.shape}; fix: pass the {self.p} standard parameters"
            )
        return pi[..., list(self.independent)] + pi[..., list(self.dependent)] @ self.beta.T

    def select(self, Y: ArrayLike) -> NDArray[np.float64]:
        """The base regressor ``Y[..., independent]``: (..., r) from (..., p)."""
        return np.asarray(Y)[..., list(self.independent)]

    def names(self, names: list[str]) -> list[str]:
        """The names of the base columns, from :func:`parameter_names`."""
        return [names[i] for i in self.independent]

    def describe(self, names: list[str] | None = None, *, zero: float = 1e-10) -> list[str]:
        """Each base parameter as a readable sum, e.g. ``"link2.Izz + 0.186 link3.m"``.

        Coefficients with ``|beta| <= zero`` (rounding noise) are left out.
        """
        names = names or [f"pi{i}" for i in range(self.p)]
        out = []
        for row, i in enumerate(self.independent):
            terms = [names[i]]
            for col, j in enumerate(self.dependent):
                c = self.beta[row, col]
                if abs(c) > zero:
                    terms.append(f"{'+' if c > 0 else '-'} {abs(c):.6g} {names[j]}")
            out.append(" ".join(terms))
        return out


def base_parameters(Y_stacked: ArrayLike, *, tol: float | None = None) -> BaseParameters:
    """Base parameters of a regressor by QR with column pivoting.

    ``Y P = Q R`` (``scipy.linalg.qr(..., pivoting=True, mode='economic')``); the rank r is
    the number of ``|R_ii| > tol``; the first r pivots are the independent columns and
    ``beta = R11⁻¹ R12`` expresses the others in them. Pivoting takes the columns of
    largest remaining norm first, which favours a well-conditioned base.

    Parameters
    ----------
    Y_stacked : array_like, shape (N n, p) or (N, n, p)
        A regressor over a trajectory rich enough to excite every combination that can be
        excited (e.g. a few hundred random states).
    tol : float, optional
        Rank threshold on ``|R_ii|``. Default ``max(N n, p) · eps · |R_00|``, the
        threshold of ``numpy.linalg.matrix_rank`` for the same matrix.

    Returns
    -------
    BaseParameters

    Raises
    ------
    SettingsError
        If Y is not a finite 2-D or 3-D array, or is zero.
    """
    W = _stack(Y_stacked, "Y_stacked")
    _, R, perm = scipy.linalg.qr(W, pivoting=True, mode="economic")
    r_diag = np.abs(np.diag(R))
    if r_diag[0] == 0.0:
        raise SettingsError("<array>: the regressor is zero; fix: use a moving trajectory")
    if tol is None:
        tol = max(W.shape) * np.finfo(float).eps * float(r_diag[0])
    elif not (np.isfinite(tol) and tol >= 0):
        raise SettingsError(f"<argument>: tol = {tol} is not a number ≥ 0; fix: pass e.g. 1e-8")
    rank = int(np.sum(r_diag > tol))
    beta = scipy.linalg.solve_triangular(R[:rank, :rank], R[:rank, rank:])
    ind, dep = perm[:rank], perm[rank:]
    rows, cols = np.argsort(ind), np.argsort(dep)
    return BaseParameters(
        independent=tuple(int(i) for i in ind[rows]),
        dependent=tuple(int(i) for i in dep[cols]),
        beta=np.ascontiguousarray(beta[np.ix_(rows, cols)]),
        rank=rank,
        p=W.shape[1],
        tol=float(tol),
        r_diag=r_diag,
    )


def condition_number(Y_base_stacked: ArrayLike) -> float:
    """2-norm condition number ``σ_max / σ_min`` of a (base) regressor, SI units, unscaled.

    No column scaling: the number depends on the units (SI, rad) and on the choice of base
    columns, as the identification literature's "cond(Y)" does.

    Parameters
    ----------
    Y_base_stacked : array_like, shape (N n, r) or (N, n, r)

    Returns
    -------
    float
        ≥ 1; ``inf`` if the columns are dependent (σ_min = 0) or there are fewer rows than
        columns.
    """
    W = _stack(Y_base_stacked, "Y_base_stacked")
    if W.shape[0] < W.shape[1]:
        return float("inf")
    s = np.linalg.svd(W, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")

