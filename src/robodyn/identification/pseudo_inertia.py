"""Physical consistency of rigid bodies: the pseudo-inertia.

Units: m in kg, h = m c in kg·m (c the centre of mass in the body's joint frame, m), the
inertia about the joint frame's origin in kg·m², the pseudo-inertia in kg·m² (its last
diagonal entry in kg).

The 10 standard parameters of a body, in Pinocchio's order
``π = (m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)``, are a linear image of the
4×4 *pseudo-inertia* (the second moments of the body's mass distribution, homogeneous
coordinates)::

    J = [[Σ, h], [hᵀ, m]],   Σ = ½ tr(I) 1 − I,   I = tr(Σ) 1 − Σ.

A mass distribution with these moments exists exactly when J is positive semidefinite;
J positive definite is the same as m > 0 and the inertia about the centre of mass being
positive definite with strict triangle inequalities (Wensing, Kim and Slotine, 2017).
Because J is linear in π, the consistent bodies form a convex cone: ``J(π) ⪰ ε 1`` is a
linear matrix inequality, the constraint of :mod:`.consistent`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["BASIS", "from_pseudo_inertia", "pseudo_inertia"]

#: Positions in π of I_xx, I_xy, I_yy, I_xz, I_yz, I_zz as (row, column) of the 3×3 inertia.
_INERTIA = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


def _inertia_matrix(pi: NDArray[np.float64]) -> NDArray[np.float64]:
    """The inertia about the origin (..., 3, 3) from π (..., 10)."""
    I = np.empty(pi.shape[:-1] + (3, 3))
    for k, (a, b) in enumerate(_INERTIA):
        I[..., a, b] = I[..., b, a] = pi[..., 4 + k]
    return I


def pseudo_inertia(pi: ArrayLike) -> NDArray[np.float64]:
    """The pseudo-inertia J (..., 4, 4), kg·m² (J₃₃ in kg), of standard parameters π (..., 10)."""
    pi = np.asarray(pi, dtype=float)
    I = _inertia_matrix(pi)
    trace = np.trace(I, axis1=-2, axis2=-1)[..., None, None]
    J = np.zeros(pi.shape[:-1] + (4, 4))
    J[..., :3, :3] = 0.5 * trace * np.eye(3) - I
    J[..., :3, 3] = J[..., 3, :3] = pi[..., 1:4]
    J[..., 3, 3] = pi[..., 0]
    return J


def from_pseudo_inertia(J: ArrayLike) -> NDArray[np.float64]:
    """Standard parameters π (..., 10) of a pseudo-inertia J (..., 4, 4); linear in J."""
    J = np.asarray(J, dtype=float)
    S = 0.5 * (J[..., :3, :3] + np.swapaxes(J[..., :3, :3], -1, -2))
    I = np.trace(S, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - S
    pi = np.empty(J.shape[:-2] + (10,))
    pi[..., 0] = J[..., 3, 3]
    pi[..., 1:4] = 0.5 * (J[..., :3, 3] + J[..., 3, :3])
    for k, (a, b) in enumerate(_INERTIA):
        pi[..., 4 + k] = I[..., a, b]
    return pi


#: B_k = J(e_k), (10, 4, 4): the pseudo-inertia of each unit parameter (J is linear: J(π) = Σ π_k B_k).
BASIS = pseudo_inertia(np.eye(10))
