"""Many short excitations across the joint box: data that cover the state space.

Units: SI and radians (periods s, positions rad, speeds rad/s, accelerations rad/s²).

An optimised excitation (:mod:`.excitation`) makes the rigid-body regressor well
conditioned along one trajectory, and that is all a model linear in its parameters needs. A
neural model has no such structure to lean on: it generalises only where it has seen the
robot, so its data must visit the joint box, at several speeds. :func:`episode_excitations`
makes ``count`` short periodic Fourier trajectories, each a separate episode:

- coefficients drawn from a standard normal (seeded), ``harmonics`` per joint;
- scaled so that each joint swings at most ``swing`` (default 60°, or 90 % of its box if
  smaller), and stays within ``intensity`` × 90 % of the speed and acceleration limits,
  the intensity drawn uniformly in [``intensity_min``, 1] per episode (slow episodes make
  gravity, which does not scale with speed, a larger share of the torque);
- centred at a point drawn uniformly where the whole swing fits inside the box.

They are not optimised (a random set of many is what covers the box), so making them
takes milliseconds; each one is checked to stay inside the limits at 1000 instants per
period. On the PUMA 560, 52 such episodes of 2 s (3 harmonics, intensity from 0.15) were
what the Lagrangian model needed to meet its held-out targets (``benchmarks/
bench_physical_models.py``).
"""

from __future__ import annotations

import numpy as np

from .. import interrupt
from ..checks import check_int
from ..errors import SettingsError
from .excitation import structural_base
from .fourier import ExcitationLimits, FourierTrajectory, fourier_basis
from .regressor import condition_number, regressor

__all__ = ["episode_excitations", "episodes_condition_number", "random_excitation", "DEFAULT_SWING"]

#: Largest peak-to-peak swing of a joint in one episode, rad (60°).
DEFAULT_SWING = float(np.deg2rad(60.0))
#: Share of each limit a random episode may use (the rest is margin for tracking error).
MARGIN = 0.9
_SAMPLES = 1000


def random_excitation(limits: ExcitationLimits, period: float, rng: np.random.Generator, *,
                      harmonics: int = 3, swing: float = DEFAULT_SWING,
                      intensity: float = 1.0) -> FourierTrajectory:
    """One random periodic excitation inside ``limits`` (see the module docstring).

    Parameters
    ----------
    limits : ExcitationLimits
    period : float
        s, > 0.
    rng : numpy.random.Generator
    harmonics : int
        Harmonics per joint, ≥ 1.
    swing : float
        Largest peak-to-peak swing per joint, rad.
    intensity : float
        0 < intensity ≤ 1: the share of the speed and acceleration limits used.

    Returns
    -------
    FourierTrajectory
    """
    if not (np.isfinite(period) and period > 0):
        raise SettingsError(f"period must be a positive number of seconds, got {period!r}")
    if not 0 < intensity <= 1:
        raise SettingsError(f"intensity must be in (0, 1], got {intensity!r}")
    q_min, q_max, qd_max, qdd_max = limits.arrays()
    C = rng.standard_normal((2 * harmonics, limits.n))
    Bq, Bqd, Bqdd = fourier_basis(np.arange(_SAMPLES) * period / _SAMPLES, harmonics, period)
    oscillation = Bq @ C
    lo, hi = oscillation.min(axis=0), oscillation.max(axis=0)
    width = np.minimum(swing, MARGIN * (q_max - q_min))
    scale = np.minimum.reduce([width / (hi - lo),
                               MARGIN * intensity * qd_max / np.abs(Bqd @ C).max(axis=0),
                               MARGIN * intensity * qdd_max / np.abs(Bqdd @ C).max(axis=0)])
    reach = scale * (hi - lo)
    centre = rng.uniform(q_min + reach / 2, q_max - reach / 2)
    return FourierTrajectory.from_coefficients(period, centre - scale * (hi + lo) / 2, C * scale)


def episode_excitations(limits: ExcitationLimits, count: int, period: float, *, seed: int = 0,
                        harmonics: int = 3, swing: float = DEFAULT_SWING,
                        intensity_min: float = 0.15) -> list[FourierTrajectory]:
    """``count`` random excitations of ``period`` s across the box (module docstring).

    Episode i draws from ``numpy.random.default_rng([seed, i])``: the set is the same for a
    seed whatever ``count``, and episode i of one call is episode i of another.

    Raises
    ------
    SettingsError
        A count < 1, an intensity_min outside (0, 1], or (a defect) an episode outside the limits.
    """
    check_int(count, f"count must be a positive integer, got {count!r}", low=1)
    if not 0 < intensity_min <= 1:
        raise SettingsError(f"intensity_min must be in (0, 1], got {intensity_min!r}; fix: e.g. 0.15")
    out = []
    t = np.arange(_SAMPLES + 1) * period / _SAMPLES
    for i in range(int(count)):
        rng = np.random.default_rng([int(seed), i])
        intensity = rng.uniform(intensity_min, 1.0) if intensity_min < 1 else 1.0
        trajectory = random_excitation(limits, period, rng, harmonics=harmonics, swing=swing,
                                       intensity=intensity)
        if limits.slack(trajectory, t) < -1e-9:
            raise SettingsError(f"episode {i} leaves the limits (a defect); fix: report it with the seed {seed}")
        out.append(trajectory)
    return out


def episodes_condition_number(robot, trajectories: list[FourierTrajectory], limits: ExcitationLimits,
                              samples: int = 200) -> float:
    """Condition number (SI, unscaled) of the base regressor (rigid body, armature, viscous and
    Coulomb columns; the robot's structural base in ``limits``) of all episodes stacked,
    ``samples`` instants per episode: how well the set identifies the rigid body."""
    base = structural_base(robot, limits)
    rows = []
    for trajectory in trajectories:
        interrupt.check()  # thousands of episodes take a while: stop between them on a request
        q, qd, qdd = trajectory.evaluate(np.arange(samples) * trajectory.period / samples)
        rows.append(base.select(regressor(robot, q, qd, qdd)))
    return condition_number(np.concatenate(rows, axis=0))
