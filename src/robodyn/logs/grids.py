"""The grid ``resample="auto"`` chooses: one 'nice' step for every log of one robot.

Units: steps in s.

A logger at 1 kHz with jittery stamps has a median step of 0.99 ms in one stretch and
1.00 ms in another; resampling each onto its own median makes two grids, and a model
trained on one refuses the other. :func:`nice_step` rounds the median step to the nearest
value of the 1–2–2.5–4–5–8 series (× 10^k: 1 ms, 2 ms, 4 ms, 5 ms, 8 ms, 10 ms, 20 ms, …,
the steps loggers run at) when that value lies within the jitter (the standard deviation
of the steps, at least 10⁻⁶ of the step) and not above the mean step by more than the
1 % the resampler allows; otherwise the median to :data:`AUTO_DIGITS` significant digits.
The choice is recorded (``meta["resampling"]["auto"]``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["AUTO_DIGITS", "MANTISSAS", "nice_step"]

#: Significant digits of the median step where no nice step fits.
AUTO_DIGITS = 4
#: The mantissas of the nice steps.
MANTISSAS = (1.0, 2.0, 2.5, 4.0, 5.0, 8.0, 10.0)
#: A grid this much (relative) above the mean step is refused by the resampler.
_COARSE = 0.01


def nice_step(dt: np.ndarray) -> tuple[float, dict[str, Any]]:
    """The grid step for raw steps `dt` (s, > 0) and how it was chosen.

    Returns
    -------
    step : float
        s.
    info : dict
        ``median_step``, ``jitter_std`` (s), ``rule`` ("nice" or "median").
    """
    dt = np.asarray(dt, dtype=float)
    dt = dt[dt > 0]
    median = float(np.median(dt))
    mean, std = float(np.mean(dt)), float(np.std(dt))
    decade = 10.0 ** math.floor(math.log10(median))
    candidates = [m * decade for m in MANTISSAS]
    best = min(candidates, key=lambda c: abs(c - median))
    best = float(f"{best:.12g}")
    within = abs(best - median) <= max(std, 1e-6 * median) and best <= mean * (1 + _COARSE)
    step = best if within else float(f"{median:.{AUTO_DIGITS}g}")
    return step, {"median_step": median, "jitter_std": std, "rule": "nice" if within else "median"}
