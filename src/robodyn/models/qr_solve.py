"""Least squares from per-joint R factors: the rigid-body fit's solver.

Units: those of the regressor's columns and of τ (N·m).

Each joint j's equations ``[Y_j  τ_j]`` are reduced to the (r+1)-square R factor of their
QR decomposition (chunk by chunk, merged by QR), so the solution, the residuals and the
covariance come from (n, r+1, r+1) arrays whatever the number of samples.
"""

from __future__ import annotations

import numpy as np

__all__ = ["joint_rss", "merge_factors", "solve_factors"]


def solve_factors(Rj: np.ndarray, weights: np.ndarray, rcond: float | None, rows: int):
    """Weighted LS from per-joint R factors (n, r+1, r+1): π (r,), (YᵀWY)⁺ (r, r), the rank,
    each parameter's share in the data's null space (r,), and R (r, r) of W^½ Y."""
    n, r1, _ = Rj.shape
    r = r1 - 1
    S = np.linalg.qr((Rj * np.sqrt(weights)[:, None, None]).reshape(n * r1, r1), mode="r")
    R, z = S[:r, :r], S[:r, r]
    scale = np.linalg.norm(R, axis=0)
    scale[scale == 0] = 1.0  # a column the data never excite: singular value 0
    U, s, Vt = np.linalg.svd(R / scale)
    tol = (max(rows, r) * np.finfo(float).eps if rcond is None else rcond) * s[0]
    k = int(np.sum(s > tol)) if s[0] > 0 else 0
    V = Vt[:k].T
    pi = (V @ ((U[:, :k].T @ z) / s[:k])) / scale
    cov = (V / s[:k] ** 2) @ V.T / np.outer(scale, scale)
    return pi, cov, k, 1.0 - np.sum(V**2, axis=1), R


def joint_rss(Rj: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """‖Y_j π − τ_j‖² per joint (n,), exactly, from the R factors of [Y_j τ_j]."""
    return np.sum((Rj @ np.append(pi, -1.0)) ** 2, axis=1)


def merge_factors(factors: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray] | None:
    """One (R factors (n, r+1, r+1), rows per joint (n,)) of chunks' ones, merged by QR in
    order (the same sums for any number of workers); None for no chunks."""
    if not factors:
        return None
    Rj, counts = factors[0]
    for Rc, used in factors[1:]:
        Rj, counts = np.linalg.qr(np.concatenate([Rj, Rc], axis=1), mode="r"), counts + used
    return Rj, counts
