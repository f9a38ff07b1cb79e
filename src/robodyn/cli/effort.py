"""The command line's options for a log's efforts in a rigid-body fit: offsets, scales, gains, delays.

Units: efforts in the log's own units, torques N·m (N for a prismatic joint); a scale is N·m
per effort unit, a gain (:mod:`robodyn.models.rigid_body_gain`) effort units per N·m.
"""

from __future__ import annotations

import argparse
import math

from .values import add_switch

__all__ = ["add_effort_options", "delays", "scales"]


def scales(text: str) -> tuple[float, ...]:
    """``S1,S2,...``: finite nonzero numbers (effort scales, N·m per unit)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = (float("nan"),)
    if not values or not all(math.isfinite(v) and v != 0 for v in values):
        raise argparse.ArgumentTypeError(f"must be nonzero numbers separated by commas (e.g. 1,1,-1), "
                                         f"got {text[:40]!r}")
    return values


def delays(text: str) -> str | tuple[float, ...]:
    """``auto``, ``none`` or ``D1,D2,...``: finite delays in s, 0 to 1 (each joint's effort behind the motion)."""
    if text in ("auto", "none"):
        return text
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = (float("nan"),)
    if not values or not all(math.isfinite(v) and 0 <= v <= 1 for v in values):
        raise argparse.ArgumentTypeError(f"must be auto, none or delays in s from 0 to 1 separated by commas "
                                         f"(e.g. 0,0,0.032), got {text[:40]!r}")
    return values


def add_effort_options(train: argparse.ArgumentParser) -> None:
    """``--offset``, ``--effort-scale`` and ``--no-effort-gain`` of ``robodyn train``."""
    add_switch(train, "offset",
               "rigid-body: a constant torque offset per joint, at rest too (N.m: a sensor's bias, friction levels "
               "that differ with the direction beside the Coulomb column); the default for a measured log",
               "rigid-body: no torque offset (the default for robodyn's own datasets)")
    train.add_argument("--effort-scale", type=scales, default=None, metavar="S1,S2,...",
                       help="rigid-body: N.m per unit of each joint's recorded effort, negative where its sign is "
                            "flipped (one number, or one per joint): fixes the effort gain at 1/S; default: "
                            "identified with the consistent fit (else 1, efforts in N.m)")
    train.add_argument("--effort-delay", type=delays, default=None, metavar="auto|none|D1,D2,...",
                       help="rigid-body: how far each joint's recorded effort lags the motion, s (a sensor's "
                            "filter, a bus): auto identifies a whole-sample delay per joint up to 80 ms (kept where "
                            "it lowers the joint's residual by 5 %% or more; the default for a measured log), none "
                            "(the default for robodyn's own datasets), or given (one value, or one per joint)")
    train.add_argument("--no-effort-gain", dest="effort_gain", action="store_const", const=False, default=None,
                       help="rigid-body, consistent: fit the efforts as N.m instead of identifying a gain per joint "
                            "(the log's effort = gain x the model's N.m; the default)")
