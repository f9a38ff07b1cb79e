"""Levenberg–Marquardt settings (MATLAB trainlm's names and defaults) and stop reasons."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ..errors import SettingsError

__all__ = ["LMSettings", "MU_FLOOR", "StopReason"]

#: MATLAB's trainlm never lets mu fall below this after an accepted step.
MU_FLOOR = 1e-20


class StopReason(str, Enum):
    """Why a problem stopped; a ``str`` too, so ``reason == "epochs"`` holds."""

    GOAL = "goal"
    MU_MAX = "mu_max"
    MIN_GRAD = "min_grad"
    EPOCHS = "epochs"
    MAX_FAIL = "max_fail"

    def __str__(self) -> str:
        return self.value


def _validate_settings(s: LMSettings) -> None:
    """The one place where LMSettings are checked; raises ValueError saying the fix."""

    def real(name: str) -> float:
        value = getattr(s, name)
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise SettingsError(f"LMSettings.{name} must be a real number, got {value!r}")
        if not math.isfinite(value):
            raise SettingsError(f"LMSettings.{name} must be finite, got {value!r}")
        return float(value)

    def integer(name: str, minimum: int) -> int:
        value = getattr(s, name)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise SettingsError(
                f"LMSettings.{name} must be an int, got {value!r}; pass e.g. {name}={minimum}"
            )
        if value < minimum:
            raise SettingsError(f"LMSettings.{name} must be >= {minimum}, got {value}")
        return int(value)

    integer("epochs", 0)
    integer("max_fail", 1)
    mu, mu_dec, mu_inc, mu_max = real("mu"), real("mu_dec"), real("mu_inc"), real("mu_max")
    min_grad, goal = real("min_grad"), real("goal")
    if mu <= 0:
        raise SettingsError(f"LMSettings.mu must be > 0 (MATLAB's default is 1e-3), got {mu!r}")
    if not 0 < mu_dec < 1:
        raise SettingsError(
            f"LMSettings.mu_dec must satisfy 0 < mu_dec < 1 (default 0.1), got {mu_dec!r}"
        )
    if not mu_inc > 1:
        raise SettingsError(f"LMSettings.mu_inc must be > 1 (default 10), got {mu_inc!r}")
    if mu_max < mu:
        raise SettingsError(
            f"LMSettings.mu_max ({mu_max!r}) must be >= the initial mu ({mu!r}); "
            "raise mu_max (default 1e10) or lower mu"
        )
    if min_grad < 0:
        raise SettingsError(f"LMSettings.min_grad must be >= 0 (0 disables it), got {min_grad!r}")
    if goal < 0:
        raise SettingsError(
            f"LMSettings.goal must be >= 0 (the loss is a mean square), got {goal!r}"
        )


@dataclass(frozen=True)
class LMSettings:
    """Settings of :func:`levenberg_marquardt`; names and defaults follow MATLAB's trainlm.

    Parameters
    ----------
    epochs : int
        Maximum number of epochs (accepted or exhausted damping searches), >= 0.
    mu : float
        Initial damping, > 0.
    mu_dec : float
        Factor applied to ``mu`` after an accepted step, in (0, 1). ``mu`` never falls
        below 1e-20.
    mu_inc : float
        Factor applied to ``mu`` after a rejected trial, > 1.
    mu_max : float
        A problem stops ('mu_max') once its ``mu`` exceeds this, >= ``mu``.
    min_grad : float
        A problem stops ('min_grad') once ``||J^T e||_2`` falls below this, >= 0.
    goal : float
        A problem stops ('goal') once its loss (mean squared residual) is <= this, >= 0.
    max_fail : int
        With validation only: a problem stops ('max_fail') after this many consecutive
        epochs whose validation loss rose above the best so far; >= 1.
    """

    epochs: int = 1000
    mu: float = 1e-3
    mu_dec: float = 0.1
    mu_inc: float = 10.0
    mu_max: float = 1e10
    min_grad: float = 1e-7
    goal: float = 0.0
    max_fail: int = 6

    def __post_init__(self) -> None:
        _validate_settings(self)
