"""Inertia matrices positive definite by construction, and the derivatives a fit needs.

Units: q in rad, q̇ in rad/s, accelerations in rad/s²; M in kg·m² once scaled by σ
(``sigma``, per joint, √(kg·m²)); the network entries ℓ are dimensionless.

A network gives, at each q, the n(n+1)/2 entries ℓ of a lower triangle (row-major order
of ``numpy.tril_indices``). :class:`CholeskyField` turns them into

    L = diag(σ) · tril(ℓ), with the diagonal through softplus (L_pp = σ_p softplus(ℓ_pp) > 0),
    M = L Lᵀ + D,  D = diag(σ² (floor + softplus(θ_D))) > 0,

so M is symmetric positive definite for every q and every weight (LLᵀ ⪰ 0 and D ≻ 0; L
is also non-singular). σ carries the units and the size of each joint's inertia, so that
the network works on numbers near 1. The same field with σ → 1/σ gives the inverse
inertia M̄ of the IIM form.

A residual's derivative with respect to M (through L) and to the q-derivatives of L
arrives as matrices ``GL = ∂s/∂L`` (N, R, n, n) and ``GdL = ∂s/∂(∂L/∂q_k)`` (N, R, K, n, n);
:meth:`CholeskyField.entry_cotangents` maps them onto the network's outputs ℓ and their
q-derivatives ℓ', where :meth:`MLP.pullback <robodyn.models.mlp.MLP.pullback>` takes them
to the weights.

For a Lagrangian model the Coriolis and centripetal torque follows from L and ∂L/∂q
(:func:`coriolis_torque`): with w = Lᵀq̇, L̇ = Σ_k q̇_k ∂L/∂q_k and u = L̇ᵀq̇,

    c = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q,   c_i = (L̇ w)_i + (L u)_i − q̇ᵀ (∂L/∂q_i) w,

which is C(q, q̇) q̇ with C from the Christoffel symbols of M (:func:`christoffel_matrix`),
so Ṁ − 2C is skew-symmetric. :func:`coriolis_cotangents` is its exact linearisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CholeskyField", "CholeskyFactor", "D_FLOOR", "christoffel_matrix", "coriolis_cotangents",
           "coriolis_torque", "inertia_derivative", "quadratic_cotangent", "softplus"]

#: The smallest diagonal D, relative to σ²: keeps M ≻ 0 even where softplus underflows.
D_FLOOR = 1e-6


def softplus(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """softplus(z) = log(1 + eᶻ) and its first two derivatives, without overflow."""
    a = np.logaddexp(0.0, z)
    d1 = 0.5 * (1.0 + np.tanh(0.5 * z))
    return a, d1, d1 * (1.0 - d1)


@dataclass
class CholeskyFactor:
    """L (N, n, n) and, with tangents, dL (N, K, n, n) = ∂L/∂q_k; with what the
    linearisation needs (softplus slopes of the diagonal entries, the entries' tangents)."""

    L: np.ndarray
    dL: np.ndarray | None
    slope: np.ndarray
    curvature: np.ndarray
    dell: np.ndarray | None


class CholeskyField:
    """Lower-triangular factors from network entries, for n joints (see the module)."""

    def __init__(self, n: int):
        self.n = int(n)
        self.rows, self.cols = np.tril_indices(self.n)
        self.n_entries = len(self.rows)
        self.diagonal = np.flatnonzero(self.rows == self.cols)  # entry index of L_pp, p = 0 … n−1

    def factor(self, ell: np.ndarray, sigma: np.ndarray, dell: np.ndarray | None = None) -> CholeskyFactor:
        """L from entries ``ell`` (N, n_entries); with ``dell`` (N, K, n_entries) = ∂ℓ/∂q_k
        also ∂L/∂q_k (N, K, n, n)."""
        N, n = len(ell), self.n
        phi, d1, d2 = softplus(ell[:, self.diagonal])
        values = ell.copy()
        values[:, self.diagonal] = phi
        L = np.zeros((N, n, n))
        L[:, self.rows, self.cols] = values * sigma[self.rows]
        dL = None
        if dell is not None:
            dvalues = dell.copy()
            dvalues[:, :, self.diagonal] *= d1[:, None, :]
            dL = np.zeros((N, dell.shape[1], n, n))
            dL[:, :, self.rows, self.cols] = dvalues * sigma[self.rows]
        return CholeskyFactor(L, dL, d1, d2, dell)

    @staticmethod
    def diagonal_part(theta: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """D (n,) = σ² (floor + softplus(θ)) and dD/dθ (n,)."""
        a, d1, _ = softplus(theta)
        return sigma**2 * (D_FLOOR + a), sigma**2 * d1

    @staticmethod
    def matrix(L: np.ndarray, D: np.ndarray) -> np.ndarray:
        """M = L Lᵀ + diag(D), (N, n, n), exactly symmetric."""
        M = np.matmul(L, L.transpose(0, 2, 1))
        idx = np.arange(L.shape[1])
        M[:, idx, idx] += D
        return M

    def entry_cotangents(self, fac: CholeskyFactor, sigma: np.ndarray, GL: np.ndarray,
                         GdL: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """∂s/∂ℓ (N, R, n_entries) and ∂s/∂ℓ' (N, R, K, n_entries) from ∂s/∂L (N, R, n, n) and
        ∂s/∂(∂L/∂q_k) (N, R, K, n, n).

        Off the diagonal L_pq = σ_p ℓ and L'_pq = σ_p ℓ'; on it L_pp = σ_p φ(ℓ) and
        L'_pp = σ_p φ'(ℓ) ℓ', so ∂s/∂ℓ_pp also collects σ_p φ''(ℓ) Σ_k ℓ'_k ∂s/∂L'_k,pp.
        """
        rows, cols, diag = self.rows, self.cols, self.diagonal
        u = GL[:, :, rows, cols] * sigma[rows]
        u[:, :, diag] *= fac.slope[:, None, :]
        if GdL is None:
            return u, None
        v = GdL[:, :, :, rows, cols] * sigma[rows]
        p = np.arange(self.n)
        # Σ_k ℓ'_k,pp ∂s/∂L'_k,pp, (N, R, n)
        mixed = np.einsum("nkp,nrkp->nrp", fac.dell[:, :, diag], GdL[:, :, :, p, p])
        u[:, :, diag] += sigma * fac.curvature[:, None, :] * mixed
        v[:, :, :, diag] *= fac.slope[:, None, None, :]
        return u, v


def quadratic_cotangent(L: np.ndarray, x: np.ndarray) -> np.ndarray:
    """∂(LLᵀx)_i/∂L_pq = δ_ip (Lᵀx)_q + x_p L_iq, (N, n, n, n) indexed [i, p, q]."""
    N, n, _ = L.shape
    Ltx = np.einsum("npq,np->nq", L, x)
    G = x[:, None, :, None] * L[:, :, None, :]
    idx = np.arange(n)
    G[:, idx, idx, :] += Ltx[:, None, :]
    return G


def inertia_derivative(L: np.ndarray, dL: np.ndarray) -> np.ndarray:
    """∂M/∂q_k = L'_k Lᵀ + L L'_kᵀ, (N, K, n, n)."""
    P = np.matmul(dL, L[:, None].transpose(0, 1, 3, 2))
    return P + P.transpose(0, 1, 3, 2)


def christoffel_matrix(dM: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, q̇) (N, n, n) from ∂M/∂q_k (N, K, n, n): C_ij = Σ_k Γ_ijk q̇_k with
    Γ_ijk = ½ (∂_k M_ij + ∂_j M_ik − ∂_i M_jk)."""
    Mdot = np.einsum("nkij,nk->nij", dM, qd)
    second = np.einsum("njik,nk->nij", dM, qd)  # Σ_k ∂_j M_ik q̇_k
    third = np.einsum("nijk,nk->nij", dM, qd)   # Σ_k ∂_i M_jk q̇_k
    return 0.5 * (Mdot + second - third)


def coriolis_torque(L: np.ndarray, dL: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """c = C(q, q̇) q̇ (N, n), from L, ∂L/∂q_k (N, K, n, n) and q̇ (N, n) (see the module)."""
    w = np.einsum("npq,np->nq", L, qd)
    Ldot = np.einsum("nkpq,nk->npq", dL, qd)
    u = np.einsum("npq,np->nq", Ldot, qd)
    e = np.einsum("np,nipq,nq->ni", qd, dL, w)
    return np.einsum("niq,nq->ni", Ldot, w) + np.einsum("niq,nq->ni", L, u) - e


def coriolis_cotangents(L: np.ndarray, dL: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The exact linearisation of :func:`coriolis_torque` in L and ∂L/∂q:

    ``∂c_i/∂L_pq = δ_ip u_q + q̇_p (L̇_iq − Σ_s q̇_s L'_i,sq)`` (N, n, n, n), and
    ``∂c_i/∂L'_k,pq = δ_ip q̇_k w_q + L_iq q̇_k q̇_p − δ_ik q̇_p w_q`` (N, n, K, n, n).
    """
    N, n, _ = L.shape
    idx = np.arange(n)
    w = np.einsum("npq,np->nq", L, qd)
    Ldot = np.einsum("nkpq,nk->npq", dL, qd)
    u = np.einsum("npq,np->nq", Ldot, qd)
    back = np.einsum("nisq,ns->niq", dL, qd)  # Σ_s q̇_s L'_i,sq
    GL = qd[:, None, :, None] * (Ldot - back)[:, :, None, :]
    GL[:, idx, idx, :] += u[:, None, :]
    qq = qd[:, :, None] * qd[:, None, :]  # q̇_k q̇_p
    GdL = L[:, :, None, None, :] * qq[:, None, :, :, None]
    qw = qd[:, :, None] * w[:, None, :]  # [a, b] = q̇_a w_b: q̇_k w_q and q̇_p w_q alike
    for i in range(n):
        GdL[:, i, :, i, :] += qw
        GdL[:, i, i, :, :] -= qw
    return GL, GdL
