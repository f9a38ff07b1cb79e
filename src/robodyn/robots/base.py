"""The plant interface every robot implements, and its one validation helper.

Units: SI and radians. Joint positions ``q`` in rad (m for prismatic joints), velocities
``qd`` in rad/s, accelerations ``qdd`` in rad/s², torques ``tau`` in N·m (N), inertia
``M`` in kg·m², energies in J, gravity in m/s².

Arrays are time-major. Every method accepts one state, ``q`` of shape ``(n,)``, or a batch,
``q`` of shape ``(N, n)``, and answers in kind: ``(n,)``/``(n, n)`` for one state,
``(N, n)``/``(N, n, n)`` for a batch. The equation of motion is

    tau = inverse_dynamics(q, qd, qdd) = M(q) qdd + bias(q, qd),
    bias(q, qd) = C(q, qd) qd + G(q) + F(qd),

with ``F(qd) = friction(qd)`` the torque friction adds to what the joints must apply
(``F_i · qd_i ≥ 0``: the drive pays it against the motion), and
``forward_dynamics = M⁻¹ (tau - bias)``. Every identified model kind speaks the same
vocabulary (:mod:`robodyn.dynamics`, where it is defined once).

Subclasses implement the batch kernels (``_inertia``, ``_gravity``, ``_nonlinear_effects``
= C qd + G, ``_friction``, ...) on C-contiguous float64 arrays of shape ``(N, n)``; the
public methods here validate and reshape once.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import RobotError

__all__ = ["Robot", "RobotError"]


class Robot(abc.ABC):
    """A rigid manipulator plant ``tau = M(q) qdd + C(q, qd) qd + G(q) + F(qd)``.

    Attributes
    ----------
    n : int
        Number of joints (degrees of freedom).
    name : str
        Short name of the robot, e.g. ``"puma560"``.
    gravity_vector : ndarray, shape (3,)
        Gravitational acceleration in the base frame, m/s² (e.g. ``[0, 0, -9.81]``).
    """

    n: int
    name: str

    @property
    @abc.abstractmethod
    def gravity_vector(self) -> NDArray[np.float64]:
        """Gravitational acceleration in the base frame, shape (3,), m/s²."""

    # ------------------------------------------------------------------ validation
    def _states(self, **arrays: ArrayLike) -> tuple[list[NDArray[np.float64]], bool]:
        """Validate joint-space arrays and return them as ``(N, n)`` plus a single flag.

        All arrays must have the same shape, ``(n,)`` or ``(N, n)``.
        """
        out: list[NDArray[np.float64]] = []
        shape = None
        first = ""
        for key, value in arrays.items():
            try:
                a = np.ascontiguousarray(value, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise RobotError(
                    f"<array>: {self.name}: {key} is not numeric ({exc}); fix: pass floats, "
                    f"shape ({self.n},) for one state or (N, {self.n}) for a batch"
                ) from None
            if a.ndim not in (1, 2) or a.shape[-1] != self.n:
                raise RobotError(
                    f"<array>: {self.name}: {key} has shape {a.shape}; fix: pass shape "
                    f"({self.n},) for one state or (N, {self.n}) for a batch of N states"
                )
            if shape is None:
                shape, first = a.shape, key
            elif a.shape != shape:
                raise RobotError(
                    f"<array>: {self.name}: {key} has shape {a.shape} but {first} has shape "
                    f"{shape}; fix: pass arrays of the same shape"
                )
            out.append(a)
        single = len(shape) == 1  # type: ignore[arg-type]
        if single:
            out = [a.reshape(1, self.n) for a in out]
        return out, single

    # ------------------------------------------------------------------ public API
    def inertia(self, q: ArrayLike) -> NDArray[np.float64]:
        """Joint-space inertia matrix M(q), including motor (armature) inertia.

        Parameters
        ----------
        q : array_like, shape (n,) or (N, n)
            Joint positions, rad.

        Returns
        -------
        M : ndarray, shape (n, n) or (N, n, n)
            Symmetric positive definite inertia matrix, kg·m².
        """
        (q,), single = self._states(q=q)
        M = self._inertia(q)
        return M[0] if single else M

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """Gravity torque G(q): the joint torque that holds the robot still against gravity.

        Parameters
        ----------
        q : array_like, shape (n,) or (N, n)
            Joint positions, rad.

        Returns
        -------
        G : ndarray, shape (n,) or (N, n)
            N·m. ``G = ∂U/∂q`` with ``U`` the potential energy.
        """
        (q,), single = self._states(q=q)
        G = self._gravity(q)
        return G[0] if single else G

    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """Coriolis matrix C(q, qd) with ``Ṁ - 2C`` skew-symmetric.

        Parameters
        ----------
        q, qd : array_like, shape (n,) or (N, n)
            Joint positions, rad, and velocities, rad/s.

        Returns
        -------
        C : ndarray, shape (n, n) or (N, n, n)
            ``C @ qd`` is the Coriolis and centrifugal torque, N·m.
        """
        (q, qd), single = self._states(q=q, qd=qd)
        C = self._coriolis(q, qd)
        return C[0] if single else C

    def bias(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """Bias torque ``C(q, qd) qd + G(q) + F(qd)``: everything but ``M(q) qdd``.

        Parameters
        ----------
        q, qd : array_like, shape (n,) or (N, n)
            Joint positions, rad, and velocities, rad/s.

        Returns
        -------
        h : ndarray, shape (n,) or (N, n)
            N·m.
        """
        (q, qd), single = self._states(q=q, qd=qd)
        h = self._bias(q, qd)
        return h[0] if single else h

    def nonlinear_effects(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """``C(q, qd) qd + G(q)``: the rigid-body part of :meth:`bias`, without friction.

        Parameters
        ----------
        q, qd : array_like, shape (n,) or (N, n)
            Joint positions, rad, and velocities, rad/s.

        Returns
        -------
        h : ndarray, shape (n,) or (N, n)
            N·m.
        """
        (q, qd), single = self._states(q=q, qd=qd)
        h = self._nonlinear_effects(q, qd)
        return h[0] if single else h

    def friction(self, qd: ArrayLike) -> NDArray[np.float64]:
        """The torque friction adds to the joint torque: ``F_i · qd_i ≥ 0`` (it opposes motion).

        Parameters
        ----------
        qd : array_like, shape (n,) or (N, n)
            Joint velocities, rad/s.

        Returns
        -------
        F : ndarray, shape (n,) or (N, n)
            N·m; zero when friction is switched off. Enters as
            ``tau = M qdd + C qd + G + F``.
        """
        (qd,), single = self._states(qd=qd)
        F = self._friction(qd)
        return F[0] if single else F

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        """Joint accelerations ``qdd = M⁻¹ (tau - bias(q, qd))``.

        Parameters
        ----------
        q, qd : array_like, shape (n,) or (N, n)
            Joint positions, rad, and velocities, rad/s.
        tau : array_like, shape (n,) or (N, n)
            Applied joint torques, N·m.

        Returns
        -------
        qdd : ndarray, shape (n,) or (N, n)
            rad/s².
        """
        (q, qd, tau), single = self._states(q=q, qd=qd, tau=tau)
        qdd = self._forward_dynamics(q, qd, tau)
        return qdd[0] if single else qdd

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> NDArray[np.float64]:
        """Joint torques ``tau = M qdd + bias(q, qd) = M qdd + C qd + G + F(qd)``.

        Parameters
        ----------
        q, qd, qdd : array_like, shape (n,) or (N, n)
            Joint positions, rad, velocities, rad/s, accelerations, rad/s².

        Returns
        -------
        tau : ndarray, shape (n,) or (N, n)
            N·m.
        """
        (q, qd, qdd), single = self._states(q=q, qd=qd, qdd=qdd)
        tau = self._inverse_dynamics(q, qd, qdd)
        return tau[0] if single else tau

    def potential_energy(self, q: ArrayLike) -> NDArray[np.float64] | float:
        """Gravitational potential energy U(q), zero with every centre of mass at base height.

        Parameters
        ----------
        q : array_like, shape (n,) or (N, n)
            Joint positions, rad.

        Returns
        -------
        U : float or ndarray, shape (N,)
            J.
        """
        (q,), single = self._states(q=q)
        U = self._potential_energy(q)
        return float(U[0]) if single else U

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64] | float:
        """Kinetic energy ``½ qdᵀ M(q) qd``, motor inertia included.

        Parameters
        ----------
        q, qd : array_like, shape (n,) or (N, n)
            Joint positions, rad, and velocities, rad/s.

        Returns
        -------
        K : float or ndarray, shape (N,)
            J.
        """
        (q, qd), single = self._states(q=q, qd=qd)
        M = self._inertia(q)
        K = 0.5 * np.einsum("ki,kij,kj->k", qd, M, qd)
        return float(K[0]) if single else K

    @abc.abstractmethod
    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description: ``{"name": ..., <settings>}``.

        ``robodyn.robots.get(**robot.describe())`` rebuilds the same robot.
        """

    def __repr__(self) -> str:
        described = self.describe()
        if described.get("viscous") is not None or described.get("coulomb") is not None:
            # the URDF flag ``friction`` reads the file's <dynamics>; given coefficients replace it,
            # and "friction=False" beside them read as if the robot had none
            described["urdf_dynamics_friction"] = described.pop("friction", None)
        settings = ", ".join(f"{k}={v!r}" for k, v in described.items() if k != "name")
        return f"<{type(self).__name__} {self.name!r} n={self.n} {settings}>"

    # ------------------------------------------------------------------ batch kernels
    # Inputs are C-contiguous float64 arrays of shape (N, n).
    @abc.abstractmethod
    def _inertia(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...

    @abc.abstractmethod
    def _gravity(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...

    @abc.abstractmethod
    def _coriolis(self, q: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]: ...

    @abc.abstractmethod
    def _friction(self, qd: NDArray[np.float64]) -> NDArray[np.float64]: ...

    @abc.abstractmethod
    def _potential_energy(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def _nonlinear_effects(self, q: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.einsum("kij,kj->ki", self._coriolis(q, qd), qd) + self._gravity(q)

    def _bias(self, q: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._nonlinear_effects(q, qd) + self._friction(qd)

    def _forward_dynamics(
        self, q: NDArray[np.float64], qd: NDArray[np.float64], tau: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        rhs = tau - self._bias(q, qd)
        return np.linalg.solve(self._inertia(q), rhs[..., None])[..., 0]

    def _inverse_dynamics(
        self, q: NDArray[np.float64], qd: NDArray[np.float64], qdd: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        Mqdd = np.einsum("kij,kj->ki", self._inertia(q), qdd)
        return Mqdd + self._bias(q, qd)


def coulomb_viscous_friction(
    qd: NDArray[np.float64],
    viscous: NDArray[np.float64],
    coulomb_pos: NDArray[np.float64],
    coulomb_neg: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Viscous plus (possibly asymmetric) Coulomb friction torque at the joints.

    ``F = viscous * qd + coulomb`` (the torque friction adds: ``F · qd ≥ 0``), with
    ``coulomb = coulomb_pos`` where ``qd > 0``,
    ``coulomb_neg`` where ``qd < 0`` and 0 where ``qd == 0`` (no stiction).

    Parameters
    ----------
    qd : ndarray, shape (N, n)
        Joint velocities, rad/s.
    viscous : ndarray, shape (n,)
        Viscous coefficients at the joint, N·m·s/rad (≥ 0).
    coulomb_pos, coulomb_neg : ndarray, shape (n,)
        Coulomb torque at the joint for positive velocity (≥ 0) and negative velocity
        (≤ 0), N·m.

    Returns
    -------
    F : ndarray, shape (N, n)
        N·m, of the sign of the motion it opposes.
    """
    # Boolean masks times the coefficients: exact, and cheaper than nested np.where.
    return viscous * qd + coulomb_pos * (qd > 0) + coulomb_neg * (qd < 0)
