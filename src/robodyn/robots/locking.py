"""Keep some joints of a Pinocchio model and lock the others at fixed positions.

Units: locked positions in rad for revolute joints, m for prismatic joints.

A locked joint becomes rigid: its child bodies are merged into its parent at the locked
position (Pinocchio's ``buildReducedModel``), so the locked position changes the
kinematics and the inertia the kept joints see. The kept joints keep their order in the
model (Pinocchio's depth-first order of the URDF), their limits, damping and friction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from .base import RobotError

__all__ = ["default_lock_position", "reduce_model"]


def _limits(model: pin.Model, index: int) -> tuple[float, float]:
    idx = model.joints[index].idx_q
    return float(model.lowerPositionLimit[idx]), float(model.upperPositionLimit[idx])


def default_lock_position(model: pin.Model, name: str) -> float:
    """The neutral position (0) of joint ``name`` clipped into its limits, rad or m."""
    lo, hi = _limits(model, model.getJointId(name))
    return float(min(max(0.0, lo), hi))


def _names(source: str, what: str, names: Sequence[str], known: list[str]) -> list[str]:
    if isinstance(names, str):
        names = [names]
    out = [str(n) for n in names]
    unknown = [n for n in out if n not in known]
    if unknown:
        raise RobotError(f"{source}: has no {what} {', '.join(map(repr, unknown))}; fix: use the names of its "
                         f"joints: {', '.join(known)}")
    twice = sorted({n for n in out if out.count(n) > 1})
    if twice:
        raise RobotError(f"{source}: {what} {', '.join(map(repr, twice))} named twice; fix: name each "
                         "joint once")
    return out


def _unique_frame_names(model: pin.Model) -> pin.Model:
    """A copy whose link frames do not share a name with a joint (URDFs may name a link and
    a joint alike; ``buildReducedModel`` finds a locked joint's frame by name)."""
    joint_names = set(list(model.names)[1:])
    if not any(f.name in joint_names and f.type != pin.FrameType.JOINT for f in model.frames):
        return model
    model = pin.Model(model)
    for i, frame in enumerate(model.frames):
        if frame.name in joint_names and frame.type != pin.FrameType.JOINT:
            frame.name = f"{frame.name}#{str(frame.type).rsplit('.', 1)[-1].lower()}"
            model.frames[i] = frame
    return model


def reduce_model(model: pin.Model, *, joints: Sequence[str] | None = None, locked: Mapping[str, float] | None = None,
                 source: str = "<robot>") -> tuple[pin.Model, dict[str, float]]:
    """The model with only ``joints`` moving and every other joint locked.

    Parameters
    ----------
    model : pinocchio.Model
        A fixed-base model with one-coordinate joints.
    joints : sequence of str, optional
        The joints to keep, by name (any order: the kept joints stay in the model's
        order). Default: every joint not in ``locked``.
    locked : mapping of str to float, optional
        Positions of locked joints, rad (m for prismatic ones), within each joint's limits.
        A joint neither kept nor listed here is locked at
        :func:`default_lock_position` (0 clipped into its limits).
    source : str
        Names the robot (its file) in error messages.

    Returns
    -------
    reduced : pinocchio.Model
        The original model itself when nothing is locked.
    positions : dict of str to float
        Every locked joint and its position, in the model's joint order.

    Raises
    ------
    RobotError
        A name the model does not have (the message lists the joints it has), a joint
        named twice or both kept and locked, a locked position outside the joint's limits
        or not finite, or no joint left to move.
    """
    known = list(model.names)[1:]
    kept = None if joints is None else _names(source, "joint", joints, known)
    given = _given_positions(locked, known, source)
    if kept is not None:
        both = [n for n in kept if n in given]
        if both:
            raise RobotError(f"{source}: joint(s) {', '.join(map(repr, both))} both kept and locked; "
                             "fix: either keep a joint or lock it")
    else:
        kept = [n for n in known if n not in given]
    if not kept:
        raise RobotError(f"{source}: every joint would be locked; fix: keep at least one of {', '.join(known)}")
    positions: dict[str, float] = {}
    for name in known:
        if name in kept:
            continue
        value = given[name] if name in given else default_lock_position(model, name)
        lo, hi = _limits(model, model.getJointId(name))
        if not math.isfinite(value) or not lo <= value <= hi:
            raise RobotError(f"{source}: locked joint {name!r} at {value!r} is outside its limits "
                             f"[{lo:.6g}, {hi:.6g}]; fix: give a position within them (rad, m if prismatic)")
        positions[name] = value
    if not positions:
        return model, {}
    model = _unique_frame_names(model)
    reference = pin.neutral(model)
    ids = []
    for name, value in positions.items():
        index = model.getJointId(name)
        reference[model.joints[index].idx_q] = value
        ids.append(index)
    reduced = pin.buildReducedModel(model, ids, np.asarray(reference, dtype=float))
    reduced.name = model.name
    return reduced, positions


def _given_positions(locked: Mapping[str, float] | None, known: list[str], source: str) -> dict[str, float]:
    """The positions ``locked`` gives, as floats, refused for a joint the model does not have."""
    given: dict[str, float] = {}
    if locked:
        if not isinstance(locked, Mapping):
            raise RobotError(f"{source}: locked must map joint names to positions, got "
                             f"{type(locked).__name__}; fix: pass e.g. {{{known[-1]!r}: 0.0}}")
        _names(source, "joint", list(locked), known)
        for name, value in locked.items():
            try:
                given[str(name)] = float(value)
            except (TypeError, ValueError):
                raise RobotError(f"{source}: the position {value!r} of locked joint {name!r} is not a number; "
                                 "fix: give it in rad (m for a prismatic joint)") from None
    return given
