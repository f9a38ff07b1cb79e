"""A robot backed by a Pinocchio model: the shared machinery of the PUMA 560 and URDF robots.

Units: SI and radians (rad, rad/s, rad/s², N·m, kg, kg·m², m/s²).

Pinocchio evaluates one state per call, so a batch is a Python loop over samples with one
``Model``/``Data`` pair owned by the robot (not thread-safe: use one robot per thread).
Motor (rotor) inertia reflected through the gearbox is Pinocchio's ``model.armature``;
in Pinocchio 4.1 ``crba``, ``aba`` and ``rnea`` all include it
(``tests/test_robots_puma.py::test_armature_consistent_in_crba_aba_rnea`` checks that they
agree), so M, forward and inverse dynamics are consistent. Armature is constant, so it
changes neither C(q, qd) nor G(q).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..checks import check_array
from .base import Robot, RobotError, coulomb_viscous_friction

__all__ = ["PinocchioRobot"]


class PinocchioRobot(Robot):
    """Robot whose rigid-body dynamics come from a Pinocchio model with ``nq == nv``.

    Parameters
    ----------
    model : pinocchio.Model
        Fixed-base kinematic tree with one-degree-of-freedom joints (``nq == nv == n``).
        It is copied; its gravity is replaced by ``[0, 0, -gravity]``.
    name : str
        Short name for messages and :meth:`describe`.
    armature : array_like, shape (n,), optional
        Motor inertia reflected to each joint, kg·m² (added to the diagonal of M).
    viscous : array_like, shape (n,), optional
        Viscous friction coefficient at each joint, N·m·s/rad. Default 0.
    coulomb_pos, coulomb_neg : array_like, shape (n,), optional
        Coulomb friction torque at each joint for positive (≥ 0) and negative (≤ 0)
        velocity, N·m. Default 0.
    gravity : float
        Magnitude of gravity along -z of the base, m/s².
    settings : dict, optional
        Extra entries for :meth:`describe` (the factory's keyword arguments).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        armature: ArrayLike | None = None,
        viscous: ArrayLike | None = None,
        coulomb_pos: ArrayLike | None = None,
        coulomb_neg: ArrayLike | None = None,
        gravity: float = 9.81,
        settings: dict[str, Any] | None = None,
    ) -> None:
        if model.nq != model.nv:
            raise RobotError(
                f"{name}: the Pinocchio model has nq = {model.nq} != nv = {model.nv}; only "
                "one-degree-of-freedom revolute or prismatic joints are supported"
            )
        gravity = float(gravity)
        if not np.isfinite(gravity):
            raise RobotError(f"{name}: gravity must be a finite number of m/s², got {gravity}")
        self.n = int(model.nv)
        self.name = name
        self.model = pin.Model(model)
        self.model.gravity = pin.Motion(np.array([0.0, 0.0, -gravity]), np.zeros(3))
        self.model.armature = self._vector(armature, "armature")
        self._viscous = self._vector(viscous, "viscous")
        self._coulomb_pos = self._vector(coulomb_pos, "coulomb_pos")
        self._coulomb_neg = self._vector(coulomb_neg, "coulomb_neg")
        self._has_friction = bool(
            np.any(self._viscous) or np.any(self._coulomb_pos) or np.any(self._coulomb_neg)
        )
        self._gravity_vector = np.array([0.0, 0.0, -gravity])
        self._settings = dict(settings or {})
        self.data = self.model.createData()
        # The C++ crba fills the upper triangle only; the Python binding of Pinocchio 3-4
        # mirrors it. Check once, so a binding that does not is still handled.
        M = pin.crba(self.model, self.data, pin.neutral(self.model) + 0.3)
        self._crba_symmetric = bool(np.array_equal(M, M.T))

    def _vector(self, value: ArrayLike | None, what: str) -> NDArray[np.float64]:
        if value is None:
            return np.zeros(self.n)
        v = np.broadcast_to(np.asarray(value, dtype=np.float64), (self.n,)).copy()
        return check_array(v, f"{self.name}: {what} must be finite, got {v}", error=RobotError)

    @property
    def gravity_vector(self) -> NDArray[np.float64]:
        return self._gravity_vector.copy()

    @property
    def armature(self) -> NDArray[np.float64]:
        """Motor inertia reflected to each joint, shape (n,), kg·m²."""
        return np.array(self.model.armature)

    @property
    def joint_names(self) -> list[str]:
        """Names of the n joints, in the order of q."""
        return list(self.model.names)[1:]

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, **self._settings}

    # ------------------------------------------------------------------ kernels
    def _inertia(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        model, data = self.model, self.data
        M = np.empty((q.shape[0], self.n, self.n))
        for k in range(q.shape[0]):
            M[k] = pin.crba(model, data, q[k])
        if self._crba_symmetric:
            return M
        return np.triu(M) + np.swapaxes(np.triu(M, 1), 1, 2)

    def _gravity(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        model, data = self.model, self.data
        G = np.empty_like(q)
        for k in range(q.shape[0]):
            G[k] = pin.computeGeneralizedGravity(model, data, q[k])
        return G

    def _coriolis(self, q: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
        model, data = self.model, self.data
        C = np.empty((q.shape[0], self.n, self.n))
        for k in range(q.shape[0]):
            C[k] = pin.computeCoriolisMatrix(model, data, q[k], qd[k])
        return C

    def _nonlinear_effects(self, q: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
        model, data = self.model, self.data
        h = np.empty_like(q)
        for k in range(q.shape[0]):
            h[k] = pin.nonLinearEffects(model, data, q[k], qd[k])
        return h

    def _friction(self, qd: NDArray[np.float64]) -> NDArray[np.float64]:
        if not self._has_friction:
            return np.zeros_like(qd)
        return coulomb_viscous_friction(qd, self._viscous, self._coulomb_pos, self._coulomb_neg)

    def _forward_dynamics(
        self, q: NDArray[np.float64], qd: NDArray[np.float64], tau: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        model, data = self.model, self.data
        if self._has_friction:
            tau = tau - self._friction(qd)
        qdd = np.empty_like(q)
        for k in range(q.shape[0]):
            qdd[k] = pin.aba(model, data, q[k], qd[k], tau[k])
        return qdd

    def _inverse_dynamics(
        self, q: NDArray[np.float64], qd: NDArray[np.float64], qdd: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        model, data = self.model, self.data
        tau = np.empty_like(q)
        for k in range(q.shape[0]):
            tau[k] = pin.rnea(model, data, q[k], qd[k], qdd[k])
        if self._has_friction:
            tau += self._friction(qd)
        return tau

    def _potential_energy(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        model, data = self.model, self.data
        U = np.empty(q.shape[0])
        for k in range(q.shape[0]):
            U[k] = pin.computePotentialEnergy(model, data, q[k])
        return U

    # ------------------------------------------------------------------ fast path
    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        # The simulator calls this thousands of times with one state: skip the batch
        # machinery when all three are already float64 vectors of length n.
        n = self.n
        if (
            type(q) is np.ndarray
            and type(qd) is np.ndarray
            and type(tau) is np.ndarray
            and q.shape == qd.shape == tau.shape == (n,)
            and q.dtype == qd.dtype == tau.dtype == np.float64
        ):
            if self._has_friction:
                tau = tau - coulomb_viscous_friction(
                    qd, self._viscous, self._coulomb_pos, self._coulomb_neg
                )
            return pin.aba(self.model, self.data, q, qd, tau).copy()
        return super().forward_dynamics(q, qd, tau)

    forward_dynamics.__doc__ = Robot.forward_dynamics.__doc__
