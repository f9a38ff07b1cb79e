"""Short random episodes of the planar arm, shared by the tests of the physically structured
kinds (a fixed box, so that their data do not depend on the library's episode generator)."""

from __future__ import annotations

import numpy as np

import robodyn as rd
from robodyn.identification import FourierTrajectory, fourier_basis

#: q_min, q_max (rad), |q̇| max (rad/s), |q̈| max (rad/s²) of the planar arm's episodes
BOX = (np.array([-1.2, -2.0]), np.array([1.2, 2.0]), 2.5, 12.0)


def excitation(rng, n=2, period=3.0, harmonics=3, box=BOX) -> FourierTrajectory:
    """A random Fourier excitation scaled into the box (positions, speeds, accelerations)."""
    q_lo, q_hi, qd_max, qdd_max = box
    C = rng.standard_normal((2 * harmonics, n))
    Bq, Bqd, Bqdd = fourier_basis(np.arange(256) * period / 256, harmonics, period)
    osc = Bq @ C
    lo, hi = osc.min(0), osc.max(0)
    s = 0.9 * np.minimum.reduce([(q_hi - q_lo) / (hi - lo), qd_max / np.abs(Bqd @ C).max(0),
                                 qdd_max / np.abs(Bqdd @ C).max(0)])
    return FourierTrajectory.from_coefficients(period, (q_hi + q_lo) / 2 - s * (hi + lo) / 2, C * s)


def episodes(robot, count, seed, T=3.0):
    """``count`` episodes of ``T`` s, each a different excitation under smooth SMC."""
    rng = np.random.default_rng(seed)
    control = rd.SlidingMode(robot, switching="saturation")
    return [rd.simulate(robot, excitation(rng, period=T), control, T=T, progress=False) for _ in range(count)]
