"""Warnings about logs that read without error but are probably wrong (units, wrapping).

Units: q in rad (as robodyn will use it, after any ``degrees=True``), τ in N·m; the
thresholds below are in rad.

:func:`check_plausibility` returns warning strings (the command line prints them); it
refuses nothing, because each pattern has honest exceptions:

- **Degrees read as radians**: a revolute joint whose q spans more than
  :data:`MAX_SPAN` (4π rad: two turns; 90° of motion logged in degrees spans 90 "rad"), or
  that leaves the robot's joint limits by more than :data:`LIMIT_MARGIN` while q·π/180
  would fit them. A continuous joint that really turns many times is the exception.
- **Radians read as degrees** (``degrees=True`` on a log in radians): every joint's
  numbers span less than 2π (6.28), i.e. under 6.3° of motion as degrees but up to a turn
  as radians. A short, gentle experiment is the other explanation.
- **Joints that do not move**: a whole motion range below :data:`MIN_SPAN` (0.1°). A
  joint held still cannot be identified; a log in radians read as degrees is the other
  explanation.
- **Jumps**: a step between samples larger than π. A whole turn (within
  :data:`~robodyn.logs.repair.WRAP_TOLERANCE`) is an angle that wraps at ±π, which
  :func:`robodyn.logs.load_log` unwraps before this check; another jump is a glitch,
  another joint's column, or another unit.
- **Time in another unit than the one declared** (:func:`check_time_unit`): a median step
  of :data:`SLOW_STEP` or more (no robot's logger is that slow; a Unix time in ms or ns
  read as s is) names the units that would give a logger's step, 0.1–100 ms. A log that is
  really that slow is the exception, and no dynamics can be identified from it.
- **Dead torque**: a joint whose τ is zero throughout (an effort field the driver does not
  fill), or exactly zero in more than :data:`MOSTLY_ZERO` of the samples (a driver that
  reports its effort only now and then: one real arm's last three joints, 88–90 % zeros):
  one warning naming those joints and the fix, name the joints whose effort is recorded
  (``effort_joints=``, ``--effort-joints``). Joints already left out that way are not checked.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .repair import whole_turns

__all__ = ["check_plausibility", "check_time_unit", "MAX_SPAN", "MIN_SPAN", "LIMIT_MARGIN", "MOSTLY_ZERO",
           "SLOW_STEP"]

#: Largest plausible span of a revolute joint's q, rad (two turns).
MAX_SPAN = 4.0 * math.pi
#: Smallest plausible motion range of a joint, rad (0.1°).
MIN_SPAN = math.radians(0.1)
#: How far beyond a joint limit q may go before a warning, rad.
LIMIT_MARGIN = 0.1
#: Share of exact zeros above which a joint's τ column is taken for not recorded.
MOSTLY_ZERO = 0.5
#: The median time step, s, from which t is taken for another unit than the one declared.
SLOW_STEP = 0.5
#: A logger's plausible steps, s: what another unit of t must give to be named.
_LOGGER_STEPS = (1e-4, 0.1)
#: The units named, with their factor to s (robodyn.logs.mapping.UNITS["t"]).
_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def check_time_unit(t: np.ndarray, unit: str, column: str, source: str) -> list[str]:
    """A warning where the log's time steps are too slow for a robot's logger (see the module docstring).

    Parameters
    ----------
    t : ndarray, shape (N,)
        The stamps as robodyn reads them, s (the declared unit applied).
    unit : str
        The unit declared for the time column (``"s"`` by default).
    column : str
        The time column's name, for the fix.
    source : str
        The file, for messages.

    Returns
    -------
    list of str
        One line or none.
    """
    steps = np.diff(t)
    steps = steps[steps > 0]
    if not steps.size:
        return []
    step = float(np.median(steps))
    declared = _TIME_UNITS.get(unit)
    if declared is None or step < SLOW_STEP:
        return []
    low, high = _LOGGER_STEPS
    options = [(name, step / declared * factor) for name, factor in _TIME_UNITS.items()
               if low <= step / declared * factor <= high]
    if not options:
        return [f"{source}: the median time step is {step:.4g} s, slower than any robot's logger; fix: give the "
                f"time column's unit in the mapping (t={column}:ms, :us or :ns), or check the time column"]
    name, real = options[0]
    return [f"{source}: the median time step is {step:.4g} s with t read as {unit}, slower than any robot's logger; "
            f"if t is in {name} (a step of {1e3 * real:.3g} ms), fix: give its unit in the mapping, t={column}:{name}"]


def _joints(indices: list[int], names: list[str]) -> str:
    """``joint a`` or ``joints a, b, c``."""
    return ("joint " if len(indices) == 1 else "joints ") + ", ".join(names[j] for j in indices)


def check_plausibility(q: ArrayLike, tau: ArrayLike | None = None, *, degrees: bool = False,
                       names: Sequence[str] | None = None, revolute: Sequence[bool] | None = None,
                       lower: ArrayLike | None = None, upper: ArrayLike | None = None,
                       source: str = "<array>", effort: Sequence[int] | None = None) -> list[str]:
    """Warnings about q (and τ) that look like a unit mistake (see the module docstring).

    Parameters
    ----------
    q : array_like, shape (N, n)
        Joint positions as robodyn will use them, rad.
    tau : array_like, shape (N, n), optional
        Joint torques, N·m.
    degrees : bool
        Whether q was converted from degrees (changes the advice given).
    names : sequence of str, optional
        Joint names for the messages; default ``q1 … qn``.
    revolute : sequence of bool, optional
        Which joints are revolute (default all); the span test is for revolute joints only.
    lower, upper : array_like, shape (n,), optional
        Joint limits, rad (a URDF's); non-finite entries mean no limit.
    source : str
        The file, for messages.
    effort : sequence of int, optional
        The 0-based joints whose τ is recorded (default all); only those are checked.

    Returns
    -------
    list of str
        One line each, ``"<source>: joint <name>: <what>; <advice>"``; empty if nothing is odd.
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[1]
    names = list(names) if names is not None else [f"q{j + 1}" for j in range(n)]
    revolute = list(revolute) if revolute is not None else [True] * n
    out: list[str] = []
    if len(q) == 0:
        return out
    low, high = np.nanmin(q, axis=0), np.nanmax(q, axis=0)
    span = high - low
    if degrees and n and np.all(np.degrees(span) < 2 * math.pi) and np.any(span >= MIN_SPAN):
        out.append(f"{source}: every joint's numbers span less than 2π ({np.degrees(span).max():.3g} "
                   "at most): read as degrees the robot moved under 6.3°; drop degrees=True "
                   "(--degrees) if the log is in radians")
    unit_fix = ("drop degrees=True (--degrees): the log seems to be in radians" if degrees else
                "if the log is in degrees, pass degrees=True (--degrees) or map q=...:deg")
    # one line per finding, naming every joint it concerns (a log in degrees read as radians
    # used to say the same thing once per joint)
    turns = [j for j in range(n) if revolute[j] and span[j] > MAX_SPAN and not degrees]
    still = [j for j in range(n) if span[j] < MIN_SPAN and j not in turns]
    if turns:
        which = ", ".join(f"{names[j]} {span[j]:.4g} rad ({math.degrees(span[j]):.4g}°)" for j in turns)
        out.append(f"{source}: {_joints(turns, names)}: q spans more than two turns ({which}); {unit_fix}")
    if still:
        hint = unit_fix if degrees else "the joint did not move and cannot be identified"
        which = ", ".join(f"{names[j]} {math.degrees(span[j]):.3g}°" for j in still)
        out.append(f"{source}: {_joints(still, names)}: q moves over only {which}; {hint}")
    if lower is not None and upper is not None:
        lo = np.broadcast_to(np.asarray(lower, float), (n,))
        hi = np.broadcast_to(np.asarray(upper, float), (n,))
        for j in range(n):
            if not (np.isfinite(lo[j]) and np.isfinite(hi[j])):
                continue
            if low[j] < lo[j] - LIMIT_MARGIN or high[j] > hi[j] + LIMIT_MARGIN:
                scaled = (np.radians(low[j]), np.radians(high[j]))
                fits = lo[j] - LIMIT_MARGIN <= scaled[0] and scaled[1] <= hi[j] + LIMIT_MARGIN
                advice = (unit_fix if fits and not degrees else
                          "check the joint order and the robot model")
                out.append(f"{source}: joint {names[j]}: q reaches [{low[j]:.4g}, {high[j]:.4g}] rad, "
                           f"beyond its limits [{lo[j]:.4g}, {hi[j]:.4g}] rad; {advice}")
    out += _jumps(q, names, source)
    if tau is not None:
        out += _dead_torques(np.asarray(tau, dtype=float), names, source,
                             range(n) if effort is None else effort)
    return out


def _jumps(q: np.ndarray, names: Sequence[str], source: str) -> list[str]:
    """The jump warnings (see the module docstring): one per joint whose q steps by more than π."""
    if len(q) < 2:
        return []
    steps = np.diff(q, axis=0)
    jumps = np.abs(steps) > math.pi
    out = []
    for j in np.flatnonzero(jumps.any(axis=0)):
        k, count = int(np.argmax(jumps[:, j])) + 1, int(jumps[:, j].sum())
        wraps = whole_turns(steps[jumps[:, j], j]).all()
        what = ("it wraps at ±π: unwrap it (numpy.unwrap; load_log does)" if wraps else
                "not by a whole turn: check the joint's column and its unit")
        out.append(f"{source}: joint {names[j]}: q jumps by more than π between samples {k - 1} "
                   f"and {k} ({count} time{'' if count == 1 else 's'}); {what}")
    return out


def _dead_torques(tau: np.ndarray, names: Sequence[str], source: str, effort: Sequence[int]) -> list[str]:
    """The dead-torque warnings (see the module docstring)."""
    out, mostly = [], []
    zeros = np.mean(tau == 0.0, axis=0) if len(tau) else np.zeros(tau.shape[1])
    for j in effort:
        if zeros[j] == 1.0:
            out.append(f"{source}: joint {names[j]}: τ is zero throughout; check that the log's "
                       "effort column is filled, or leave the joint out of --effort-joints")
        elif zeros[j] > MOSTLY_ZERO:
            mostly.append(j)
    if mostly:
        shown = ", ".join(f"{names[j]} ({100 * zeros[j]:.0f} %)" for j in mostly)
        kept = [names[j] for j in effort if j not in mostly]
        out.append(f"{source}: τ is exactly zero in most samples of joint(s) {shown}: their effort "
                   "seems not recorded, and fitting those zeros would bias the model; name the joints "
                   f"whose effort is recorded, --effort-joints {','.join(kept) or 'NAMES'} "
                   "(effort_joints=)")
    return out
