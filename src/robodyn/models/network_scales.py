"""What the physically structured networks (PDNIIM, PDIIM, Lagrangian) share before a fit:
the scales of the training signals and the initial values their weights start from.

Units: τ in N·m, γ in rad/s², q in rad, q̇ in rad/s; σ in kg·m²^½.
"""

from __future__ import annotations

import numpy as np

from .episodes import EpisodeSignals

__all__ = ["INITIAL_D", "INITIAL_OUTPUT_SCALE", "fit_common_scales"]

#: Initial D̃ = softplus(θ_D) (relative to σ²) and the initial output weights' scale.
INITIAL_D = 0.1
INITIAL_OUTPUT_SCALE = 0.1


def _rms(a: np.ndarray) -> np.ndarray:
    r = np.sqrt(np.mean(a * a, axis=0))
    return np.where(np.isfinite(r) & (r > 0), r, 1.0)


def fit_common_scales(s: EpisodeSignals) -> dict[str, np.ndarray]:
    """Scales of the training signals, per joint: the RMS of τ and γ, an inertia scale
    σ = √(RMS(τ − mean τ) / RMS γ) kg·m²^½, the largest |q̇| and the q range."""
    tau, gamma = _rms(s.tau), _rms(s.gamma)
    sigma = np.sqrt(_rms(s.tau - s.tau.mean(axis=0)) / gamma)
    qd = np.abs(s.qd).max(axis=0)
    both = np.vstack([s.q, s.q_prev])
    lo, hi = both.min(axis=0), both.max(axis=0)
    half = (hi - lo) / 2
    return {"tau": tau, "gamma": gamma, "sigma": sigma, "qd": np.where(qd > 0, qd, 1.0),
            "q_offset": (hi + lo) / 2, "q_scale": np.where(half > 0, half, 1.0)}
