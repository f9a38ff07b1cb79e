"""The identified inertia matrix against the true one: definiteness, distance, conditioning.

Units: q in rad; M in kg·m²; relative errors and condition numbers dimensionless.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checks import check_int
from ..data import Dataset
from ..errors import SettingsError, check_fitted

__all__ = ["inertia_errors", "SYMMETRY_RTOL", "MAX_DATA_SAMPLES"]

#: M̂ counts as symmetric where ‖M̂ − M̂ᵀ‖_F ≤ SYMMETRY_RTOL·‖M̂‖_F.
SYMMETRY_RTOL = 1e-8
#: Along the data at most this many samples are checked (evenly spaced).
MAX_DATA_SAMPLES = 5000
#: The most random configurations accepted.
MAX_RANDOM = 1_000_000
_CHUNK = 5000


def _stats(M_hat: np.ndarray, M: np.ndarray, sym_rtol: float) -> dict[str, Any]:
    """The figures of one set of configurations (K, n, n)."""
    with np.errstate(all="ignore"):
        finite = np.all(np.isfinite(M_hat), axis=(1, 2))
        norm_hat = np.linalg.norm(M_hat, axis=(1, 2))
        asym = np.linalg.norm(M_hat - M_hat.transpose(0, 2, 1), axis=(1, 2)) / norm_hat
        symmetric = finite & (asym <= sym_rtol)
        min_eig = np.full(len(M_hat), np.nan)
        cond = np.full(len(M_hat), np.inf)
        if finite.any():
            sym_part = 0.5 * (M_hat[finite] + M_hat[finite].transpose(0, 2, 1))
            min_eig[finite] = np.linalg.eigvalsh(sym_part)[:, 0]
            cond[finite] = np.linalg.cond(M_hat[finite])
        positive = finite & (min_eig > 0)
        rel = np.linalg.norm(M_hat - M, axis=(1, 2)) / np.linalg.norm(M, axis=(1, 2))
        rel[~finite] = np.inf
        cond[~np.isfinite(cond) | np.isnan(cond)] = np.inf
        row = np.linalg.norm(M_hat - M, axis=2) / np.linalg.norm(M, axis=2)
        row[~finite] = np.inf
    return {
        "N": int(len(M_hat)),
        "spd_fraction": float(np.mean(symmetric & positive)),
        "symmetric_fraction": float(np.mean(symmetric)),
        "positive_definite_fraction": float(np.mean(positive)),
        "asymmetry_median": float(np.median(asym)),
        "rel_frobenius_error": {"median": float(np.median(rel)), "max": float(np.max(rel))},
        "row_rel_error_median": np.median(row, axis=0).tolist(),
        "condition_number": {"median": float(np.median(cond)), "max": float(np.max(cond))},
        "min_eigenvalue_symmetric_part": {"median": float(np.nanmedian(min_eig)) if finite.any() else np.nan,
                                          "min": float(np.nanmin(min_eig)) if finite.any() else np.nan},
    }


def _evaluate(model: Any, robot: Any, q: np.ndarray, sym_rtol: float) -> dict[str, Any]:
    M_hat, M = [], []
    for start in range(0, len(q), _CHUNK):
        chunk = q[start:start + _CHUNK]
        with np.errstate(all="ignore"):
            M_hat.append(np.asarray(model.inertia(chunk), dtype=float))
        M.append(np.asarray(robot.inertia(chunk), dtype=float))
    return _stats(np.concatenate(M_hat), np.concatenate(M), sym_rtol)


def inertia_errors(model: Any, robot: Any, dataset: Dataset, *, n_random: int = 1000, seed: int = 0,
                   max_samples: int = MAX_DATA_SAMPLES, sym_rtol: float = SYMMETRY_RTOL) -> dict[str, Any]:
    """The model's M̂(q) against the robot's M(q), along the data and at random configurations.

    Parameters
    ----------
    model : identified model
        ``inertia(q)`` (N, n, n), kg·m².
    robot : Robot
        The true robot.
    dataset : Dataset
        Along its q: every sample, or ``max_samples`` evenly spaced ones for long data.
    n_random : int
        Random configurations, uniform within the data's joint box (per joint min … max
        of q), drawn with ``numpy.random.default_rng(seed)``; 0 skips them.
    sym_rtol : float
        M̂ is symmetric where ‖M̂ − M̂ᵀ‖_F ≤ sym_rtol·‖M̂‖_F.

    Returns
    -------
    dict
        ``data`` and ``random``, each: ``N``; ``spd_fraction`` (symmetric to ``sym_rtol``
        AND the symmetric part (M̂ + M̂ᵀ)/2 has only positive eigenvalues; M̂ is not
        symmetrised for the test), ``symmetric_fraction``, ``positive_definite_fraction``
        (the symmetric part alone), ``asymmetry_median``; ``rel_frobenius_error``
        ‖M̂ − M‖_F/‖M‖_F (median, max); ``row_rel_error_median`` [n], per joint (row i)
        ‖M̂_i· − M_i·‖/‖M_i·‖; ``condition_number`` of M̂ (2-norm; median, max; inf where
        singular or not finite); ``min_eigenvalue_symmetric_part`` (median, min), kg·m².
        Non-finite M̂ counts as not SPD, with inf errors.
    """
    check_fitted(model)
    n = getattr(model, "n_", getattr(model, "n", None))
    if n != robot.n or dataset.n != robot.n:
        raise SettingsError(f"model ({n}), robot ({robot.n}) and data ({dataset.n}) must have the same joints")
    check_int(n_random, f"n_random must be an integer 0 … {MAX_RANDOM}, got {n_random!r}", low=0, high=MAX_RANDOM)
    q = dataset.q
    if len(q) > max_samples:
        q = q[np.unique(np.linspace(0, len(q) - 1, int(max_samples)).round().astype(int))]
    out: dict[str, Any] = {"data": _evaluate(model, robot, q, sym_rtol)}
    lo, hi = dataset.q.min(axis=0), dataset.q.max(axis=0)
    if n_random:
        q_random = lo + (hi - lo) * np.random.default_rng(seed).random((int(n_random), robot.n))
        out["random"] = _evaluate(model, robot, q_random, sym_rtol)
    out["box"] = {"q_min": lo.tolist(), "q_max": hi.tolist(), "unit": "rad", "seed": int(seed)}
    out["symmetry_rtol"] = float(sym_rtol)
    return out
