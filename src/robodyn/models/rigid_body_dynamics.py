"""The rigid-body model's regressor and its identified dynamics: M(q), the bias, the friction.

Units: q in rad, q̇ in rad/s, q̈ in rad/s², τ in N·m, M in kg·m².

:class:`RigidBodyDynamics` is the part of :class:`~robodyn.models.rigid_body.RigidBody` that
needs no data: the regressor's columns (Pinocchio's joint torque regressor, plus the offset
columns), the structural base from seeded random states, and, once π_b is identified, the
continuous interface, exact for a model linear in its parameters: column j of M(q) is
``Y(q, 0, e_j) π − Y(q, 0, 0) π``, and ``bias(q, q̇) = Y(q, q̇, 0) π`` includes friction
(``τ = M q̈ + bias``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pinocchio import computeJointTorqueRegressor as regress

from ..errors import SettingsError
from ..robots.base import Robot
from ..signals.friction import coulomb_law
from .rigid_body_consistent import DRIVE_KINDS

__all__ = ["RigidBodyDynamics", "STRUCTURAL_BOX", "STRUCTURAL_SEED"]

#: Seed of the random states that find the structural base (it must not depend on the data).
STRUCTURAL_SEED = 0xB45E
#: Their box: |q| ≤ π rad, |q̇| ≤ 2 rad/s, |q̈| ≤ 10 rad/s².
STRUCTURAL_BOX = (np.pi, 2.0, 10.0)


class RigidBodyDynamics:
    """The regressor and the identified dynamics of a rigid-body model (a mixin of
    :class:`~robodyn.models.rigid_body.RigidBody`, whose settings and fitted attributes it reads)."""

    # -- the regressor ----------------------------------------------------------------------------
    def _columns(self, robot: Robot) -> list[str]:
        """Names of the regressor's p columns (see :func:`~robodyn.identification.parameter_names`)."""
        from ..identification.regressor import parameter_names, pinocchio_model  # deferred: scipy.optimize (through robodyn.identification.regressor)

        names = parameter_names(robot, armature=bool(self.armature), viscous=bool(self.viscous),
                                coulomb=bool(self.coulomb))
        joints = list(pinocchio_model(robot).names)[1:]
        return (names + [f"{j}.coulomb_offset" for j in (joints if self.coulomb_offset else [])]
                + [f"{j}.offset" for j in (joints if self.offset else [])])

    def _regress(self, model, data, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 coulomb: np.ndarray | None = None, offset: np.ndarray | None = None) -> np.ndarray:
        """The regressor (N, n, p) at (N, n) states: Pinocchio's, plus the offset columns;
        ``coulomb``, ``offset`` (N, n) replace sign(q̇), |sign(q̇)| where given."""
        from ..identification.regressor import regressor_batch  # deferred: scipy.optimize (through robodyn.identification.regressor)

        flags = (bool(self.armature), bool(self.viscous), bool(self.coulomb))
        Y = regressor_batch(model, data, q, qd, qdd, flags, coulomb=coulomb)
        diag, parts = np.arange(q.shape[1]), [Y]
        for on, values in ((self.coulomb_offset, np.abs(np.sign(qd)) if offset is None else offset),
                           (self.offset, np.ones_like(qd))):
            if on:
                extra = np.zeros(Y.shape[:2] + (q.shape[1],))
                extra[:, diag, diag] = values
                parts.append(extra)
        return np.concatenate(parts, axis=2) if len(parts) > 1 else Y

    def _structural_base(self, model):
        """The base columns from seeded random states (see the module docstring)."""
        from ..identification.regressor import base_parameters  # deferred: scipy.optimize (through robodyn.identification.regressor)

        n = model.nv
        p = 10 * (model.njoints - 1) + n * (self.armature + self.viscous + self.coulomb + self.coulomb_offset
                                                 + self.offset)
        rng = np.random.default_rng(STRUCTURAL_SEED)
        q, qd, qdd = (rng.uniform(-b, b, (max(200, 10 * p // n), n)) for b in STRUCTURAL_BOX)
        return base_parameters(self._regress(model, model.createData(), q, qd, qdd))

    # -- the identified model ----------------------------------------------------------------------
    def _set_weights(self) -> None:
        """The identified π_b laid out for evaluation: rigid-body weights (10 per body) and
        per-joint drive coefficients (armature, viscous, Coulomb, offset; those switched on)."""
        from ..identification.regressor import pinocchio_model  # deferred: scipy.optimize (through robodyn.identification.regressor)

        self._model = pinocchio_model(self.robot_)
        self._data = self._model.createData()
        w = np.zeros(self.base_.p)  # π_b scattered over the p columns
        w[list(self.base_columns_)] = self.base_parameters_
        rigid, n = 10 * (self._model.njoints - 1), self.n_
        names = [k for k in DRIVE_KINDS if getattr(self, k)]
        self._w_rigid = w[:rigid]
        self._w_drive = {k: w[rigid + i * n: rigid + (i + 1) * n] for i, k in enumerate(names)}

    def _torque(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, coulomb: np.ndarray | None = None,
                offset: np.ndarray | None = None) -> np.ndarray:
        """``Y(q, q̇, q̈) π`` for (N, n) states, without building Y: (N, n) N·m; ``coulomb``,
        ``offset`` replace the Coulomb law's signals at q̇ (:func:`~robodyn.signals.friction.coulomb_law`) where given."""
        model, data, w = self._model, self._data, self._w_rigid
        out = np.empty(q.shape)
        for k in range(len(q)):
            out[k] = regress(model, data, q[k], qd[k], qdd[k]) @ w
        law, law_offset = coulomb_law(qd, self.coulomb_column)
        signals = {"armature": qdd, "viscous": qd, "coulomb": law if coulomb is None else coulomb,
                   "coulomb_offset": law_offset if offset is None else offset, "offset": 1.0}
        for name, coefficient in self._w_drive.items():
            out += coefficient * signals[name]
        return out

    def inertia(self, q: Any) -> np.ndarray:
        """Identified M(q), (N, n, n) for q (N, n) or (n, n) for q (n,), kg·m² (armature included)."""
        states, single = self._as_states(q)
        N, n = states.shape
        model, data, w, zero, unit = self._model, self._data, self._w_rigid, np.zeros(n), np.eye(n)
        M = np.empty((N, n, n))
        for k in range(N):
            g = regress(model, data, states[k], zero, zero) @ w
            for j in range(n):  # column j: Y(q, 0, e_j) π − Y(q, 0, 0) π
                M[k, :, j] = regress(model, data, states[k], zero, unit[j]) @ w - g
        if "armature" in self._w_drive:
            M[:, np.arange(n), np.arange(n)] += self._w_drive["armature"]
        M = 0.5 * (M + M.transpose(0, 2, 1))
        return M[0] if single else M

    def bias(self, q: Any, qd: Any) -> np.ndarray:
        """``Y(q, q̇, 0) π``: Coriolis, centrifugal, gravity and friction torque, N·m, for q, q̇
        (n,) or (N, n) in rad, rad/s; ``τ = M(q) q̈ + bias(q, q̇)``."""
        states, single = self._as_states(q)
        velocities, _ = self._as_states(qd, "qd")
        if velocities.shape != states.shape:
            raise SettingsError(f"<array>: q and qd must have one shape, got {np.shape(q)} and {np.shape(qd)}")
        H = self._torque(states, velocities, np.zeros_like(states))
        return H[0] if single else H

    def bias_without_coulomb(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """:meth:`bias` without the Coulomb (and Coulomb offset) torque, (N, n) N·m for q, q̇
        (N, n): what :mod:`.stick_slip` adds its implicit Coulomb torque to."""
        self._check_fitted()
        zeros = np.zeros_like(q)
        return self._torque(q, qd, zeros, coulomb=zeros, offset=zeros)

    def coulomb_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The identified Coulomb torque against positive and against negative motion, (n,)
        each, N·m: ``coulomb + offset`` and ``coulomb − offset`` (the offset column's
        coefficient, 0 without it), at least 0; zeros without a Coulomb column."""
        self._check_fitted()
        n = self.n_
        coulomb = self._w_drive.get("coulomb", np.zeros(n))
        offset = self._w_drive.get("coulomb_offset", np.zeros(n))
        return np.maximum(coulomb + offset, 0.0), np.maximum(coulomb - offset, 0.0)

    def friction(self, qd: Any) -> np.ndarray:
        """The identified friction, the part of :meth:`bias` it adds, N·m, with a robot's sign
        (:mod:`robodyn.dynamics`; it opposes the motion): viscous·q̇ + coulomb·c(q̇)
        [+ offset·|c(q̇)|], c = sign, or tanh(q̇/v_s) for ``coulomb_column="smooth"``; zero
        without friction columns. Controllers feed it forward at the reference velocity."""
        velocities, single = self._as_states(qd, "qd")
        law, law_offset = coulomb_law(velocities, self.coulomb_column)
        signals = {"viscous": velocities, "coulomb": law, "coulomb_offset": law_offset}
        out = np.zeros_like(velocities)
        for name, coefficient in self._w_drive.items():
            if name in signals:
                out += coefficient * signals[name]
        return out[0] if single else out

    def condition_number(self, q: Any) -> np.ndarray:
        """2-norm condition number of the identified M at each q, (N,)."""
        states, _ = self._as_states(q)
        return np.linalg.cond(self.inertia(states))

