"""A two-link planar arm in a vertical plane, in closed form (the tests' oracle).

Units: SI and radians. Masses kg, lengths m, inertias kg·m², gravity m/s², viscous friction
N·m·s/rad, Coulomb friction N·m.

Model (Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*, 2006, §7.4.2):
``q1`` is link 1's angle from the horizontal, ``q2`` link 2's angle relative to link 1,
both positive upwards (counter-clockwise seen with gravity pointing down). Link i has mass
``mi``, length ``li``, centre of mass at ``lci`` from its joint on the link's axis, and
inertia ``Ii`` about its centre of mass, perpendicular to the plane. With
``c2 = cos q2``, ``s2 = sin q2``, ``c1 = cos q1``, ``c12 = cos(q1 + q2)``:

    M11 = m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 c2) + I1 + I2
    M12 = M21 = m2 (lc2² + l1 lc2 c2) + I2
    M22 = m2 lc2² + I2
    h   = -m2 l1 lc2 s2
    C   = [[h qd2, h (qd1 + qd2)], [-h qd1, 0]]
    G1  = (m1 lc1 + m2 l1) g c1 + m2 lc2 g c12
    G2  = m2 lc2 g c12
    U   = g (m1 lc1 + m2 l1) sin q1 + g m2 lc2 sin(q1 + q2)

In 3-D the arm moves in the base's x–z plane with both joint axes along -y and gravity
``[0, 0, -g]``, which is how the equivalent URDF in the tests is written.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..checks import check_array
from .base import Robot, RobotError, coulomb_viscous_friction

__all__ = ["Planar2", "planar2"]


class Planar2(Robot):
    """Two-link planar arm with closed-form, sample-vectorised dynamics; see :func:`planar2`."""

    def __init__(
        self,
        *,
        m1: float,
        m2: float,
        l1: float,
        l2: float,
        lc1: float,
        lc2: float,
        I1: float,
        I2: float,
        gravity: float,
        viscous: ArrayLike,
        coulomb: ArrayLike,
    ) -> None:
        self.n = 2
        self.name = "planar2"
        params = dict(m1=m1, m2=m2, l1=l1, l2=l2, lc1=lc1, lc2=lc2, I1=I1, I2=I2, gravity=gravity)
        for key, value in params.items():
            value = float(value)
            if not np.isfinite(value) or (key != "gravity" and value < 0):
                need = "a finite number" if key == "gravity" else "a finite number ≥ 0"
                raise RobotError(f"planar2: {key} must be {need}, got {value}")
            params[key] = value
        self.m1, self.m2 = params["m1"], params["m2"]
        self.l1, self.l2 = params["l1"], params["l2"]
        self.lc1, self.lc2 = params["lc1"], params["lc2"]
        self.I1, self.I2 = params["I1"], params["I2"]
        self.g = params["gravity"]
        self.viscous = self._pair(viscous, "viscous")
        self.coulomb = self._pair(coulomb, "coulomb")
        self._has_friction = bool(np.any(self.viscous) or np.any(self.coulomb))
        # M(q) = M0 + Mc cos q2 elementwise: the constants of the closed form.
        m1, m2, l1, lc1, lc2, I1, I2 = self.m1, self.m2, self.l1, self.lc1, self.lc2, self.I1, self.I2
        self._M0 = np.array(
            [
                [m1 * lc1**2 + m2 * (l1**2 + lc2**2) + I1 + I2, m2 * lc2**2 + I2],
                [m2 * lc2**2 + I2, m2 * lc2**2 + I2],
            ]
        )
        self._Mc = np.array([[2.0, 1.0], [1.0, 0.0]]) * (m2 * l1 * lc2)
        self._m11, self._m12, self._mc = float(self._M0[0, 0]), float(self._M0[0, 1]), m2 * l1 * lc2
        self._g1 = (m1 * lc1 + m2 * l1) * self.g
        self._g2 = m2 * lc2 * self.g
        # M is affine in cos q2, so it is positive definite for every q iff it is at cos q2 = ±1.
        extremes = np.linalg.eigvalsh(np.stack([self._M0 + self._Mc, self._M0 - self._Mc]))
        if extremes.min() <= 0:
            raise RobotError(
                "planar2: M(q) is singular for these parameters; give each link some mass "
                "off its joint axis or some inertia (m1 lc1² + I1 > 0 and m2 lc2² + I2 > 0)"
            )

    @staticmethod
    def _pair(value: ArrayLike, what: str) -> NDArray[np.float64]:
        v = np.broadcast_to(np.asarray(value, dtype=np.float64), (2,)).copy()
        return check_array(v, f"planar2: {what} friction must be finite and ≥ 0, got {v}", nonnegative=True,
                           error=RobotError)

    @property
    def gravity_vector(self) -> NDArray[np.float64]:
        return np.array([0.0, 0.0, -self.g])

    def describe(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "name": self.name,
            "m1": self.m1, "m2": self.m2, "l1": self.l1, "l2": self.l2,
            "lc1": self.lc1, "lc2": self.lc2, "I1": self.I1, "I2": self.I2,
            "gravity": self.g,
        }  # fmt: skip
        d["viscous"] = self.viscous.tolist()
        d["coulomb"] = self.coulomb.tolist()
        return d

    def pinocchio_model(self) -> Any:
        """The equivalent Pinocchio model, for the tools that need one (e.g. the regressor).

        The arm moves in the base x–z plane: both joints rotate about -y (so that positive
        angles lift the links, as in the closed form), joint 2 sits at ``(l1, 0, 0)`` in
        link 1's frame, link i's centre of mass at ``(lci, 0, 0)``, and gravity is
        ``[0, 0, -g]``. Each link is a thin rod along its x axis: inertia about the centre
        of mass ``diag(0, Ii, Ii)`` kg·m² (only ``Iyy = Ii`` enters planar motion; the rod
        keeps the tensor physically consistent). No armature, no friction (those stay on
        the robot), no joint limits (Pinocchio's "unbounded", ±float max).

        Returns
        -------
        model : pinocchio.Model
            Two revolute joints ``"joint1"``, ``"joint2"`` and body frames ``"link1"``,
            ``"link2"``; ``pin.rnea`` on it equals ``M qdd + C qd + G`` of this arm.
        """
        model = pin.Model()
        model.name = self.name
        model.gravity = pin.Motion(np.array([0.0, 0.0, -self.g]), np.zeros(3))
        axis = np.array([0.0, -1.0, 0.0])
        parent, frame = 0, 0
        placements = (pin.SE3.Identity(), pin.SE3(np.eye(3), np.array([self.l1, 0.0, 0.0])))
        for i, (m, lc, inertia) in enumerate(
            ((self.m1, self.lc1, self.I1), (self.m2, self.lc2, self.I2)), start=1
        ):
            joint = pin.JointModelRevoluteUnaligned(axis)
            jid = model.addJoint(parent, joint, placements[i - 1], f"joint{i}")
            body = pin.Inertia(m, np.array([lc, 0.0, 0.0]), np.diag([0.0, inertia, inertia]))
            model.appendBodyToJoint(jid, body, pin.SE3.Identity())
            frame = model.addJointFrame(jid, frame)
            frame = model.addBodyFrame(f"link{i}", jid, pin.SE3.Identity(), frame)
            parent = jid
        return model

    # ------------------------------------------------------------------ kernels
    def _inertia(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        c2 = np.cos(q[:, 1])
        return self._M0 + self._Mc * c2[:, None, None]

    # Kernels fill preallocated outputs column by column: np.stack costs more than the
    # arithmetic for the single states a simulator passes.
    def _gravity(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        G = np.empty_like(q)
        np.multiply(self._g2, np.cos(q[:, 0] + q[:, 1]), out=G[:, 1])
        np.add(self._g1 * np.cos(q[:, 0]), G[:, 1], out=G[:, 0])
        return G

    def _coriolis(self, q: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
        h = -self.m2 * self.l1 * self.lc2 * np.sin(q[:, 1])
        C = np.zeros((q.shape[0], 2, 2))
        C[:, 0, 0] = h * qd[:, 1]
        C[:, 0, 1] = h * (qd[:, 0] + qd[:, 1])
        C[:, 1, 0] = -h * qd[:, 0]
        return C

    def _nonlinear_effects(self, q: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
        h = -self.m2 * self.l1 * self.lc2 * np.sin(q[:, 1])
        b = self._gravity(q)
        b[:, 0] += h * (2.0 * qd[:, 0] + qd[:, 1]) * qd[:, 1]
        b[:, 1] -= h * qd[:, 0] ** 2
        return b

    def _friction(self, qd: NDArray[np.float64]) -> NDArray[np.float64]:
        if not self._has_friction:
            return np.zeros_like(qd)
        return coulomb_viscous_friction(qd, self.viscous, self.coulomb, -self.coulomb)

    def _forward_dynamics(
        self, q: NDArray[np.float64], qd: NDArray[np.float64], tau: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        # 2x2 solve by Cramer's rule, vectorised (no LAPACK call per sample).
        c2 = np.cos(q[:, 1])
        M11 = self._M0[0, 0] + self._Mc[0, 0] * c2
        M12 = self._M0[0, 1] + self._Mc[0, 1] * c2
        M22 = self._M0[1, 1]
        r = tau - self._nonlinear_effects(q, qd)
        if self._has_friction:
            r -= self._friction(qd)
        det = M11 * M22 - M12 * M12
        qdd = np.empty_like(q)
        qdd[:, 0] = (M22 * r[:, 0] - M12 * r[:, 1]) / det
        qdd[:, 1] = (M11 * r[:, 1] - M12 * r[:, 0]) / det
        return qdd

    def _potential_energy(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._g1 * np.sin(q[:, 0]) + self._g2 * np.sin(q[:, 0] + q[:, 1])

    # ------------------------------------------------------------------ fast path
    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        # A simulator calls this once per state: for three float64 vectors of length 2 the
        # same closed form in scalar arithmetic is ~10x cheaper than NumPy on 1-element
        # columns (tests check that it equals the batch path).
        if not (
            type(q) is np.ndarray
            and type(qd) is np.ndarray
            and type(tau) is np.ndarray
            and q.shape == qd.shape == tau.shape == (2,)
            and q.dtype == qd.dtype == tau.dtype == np.float64
        ):
            return super().forward_dynamics(q, qd, tau)
        q1, q2 = float(q[0]), float(q[1])
        v1, v2 = float(qd[0]), float(qd[1])
        c2 = math.cos(q2)
        M11 = self._m11 + self._mc * 2.0 * c2
        M12 = self._m12 + self._mc * c2
        M22 = self._m12
        h = -self._mc * math.sin(q2)
        g12 = self._g2 * math.cos(q1 + q2)
        r1 = float(tau[0]) - (h * (2.0 * v1 + v2) * v2 + self._g1 * math.cos(q1) + g12)
        r2 = float(tau[1]) - (-h * v1 * v1 + g12)
        if self._has_friction:
            F = coulomb_viscous_friction(np.array([v1, v2]), self.viscous, self.coulomb, -self.coulomb)
            r1 -= float(F[0])
            r2 -= float(F[1])
        det = M11 * M22 - M12 * M12
        return np.array([(M22 * r1 - M12 * r2) / det, (M11 * r2 - M12 * r1) / det])

    forward_dynamics.__doc__ = Robot.forward_dynamics.__doc__


def planar2(
    *,
    m1: float = 1.0,
    m2: float = 1.0,
    l1: float = 1.0,
    l2: float = 1.0,
    lc1: float = 0.5,
    lc2: float = 0.5,
    I1: float = 1.0 / 12.0,
    I2: float = 1.0 / 12.0,
    gravity: float = 9.81,
    viscous: ArrayLike = 0.0,
    coulomb: ArrayLike = 0.0,
) -> Planar2:
    """Two-link planar arm in a vertical plane; defaults are two uniform 1 kg, 1 m rods.

    Parameters
    ----------
    m1, m2 : float
        Link masses, kg.
    l1, l2 : float
        Link lengths, m (``l2`` only places the tip; it does not enter the dynamics).
    lc1, lc2 : float
        Distance from each joint to its link's centre of mass, m.
    I1, I2 : float
        Link inertia about the centre of mass, perpendicular to the plane, kg·m²
        (``m l² / 12`` for a uniform rod).
    gravity : float
        Gravity magnitude, m/s², acting along -z (down in the plane of motion).
    viscous : float or array_like, shape (2,)
        Viscous friction per joint, N·m·s/rad (default 0: no friction).
    coulomb : float or array_like, shape (2,)
        Symmetric Coulomb friction per joint, N·m (default 0).

    Returns
    -------
    robot : Planar2
    """
    return Planar2(
        m1=m1, m2=m2, l1=l1, l2=l2, lc1=lc1, lc2=lc2, I1=I1, I2=I2,
        gravity=gravity, viscous=viscous, coulomb=coulomb,
    )  # fmt: skip
