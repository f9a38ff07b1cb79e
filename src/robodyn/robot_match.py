"""Is this the robot that recorded the data? What the files record, compared.

A dataset that ``robodyn simulate`` wrote records its robot: ``meta["robot"]`` (the robot's
description, :meth:`Robot.describe`: a built-in name and its settings, or a URDF's path and
SHA-256 with the drive options) and ``meta["robot_identity"]`` (the robot's own name, n and
joint names; files written before it lack it). A model records the robot it was given
(rigid-body, hybrid: ``model.robot_``) or the meta of its training data. A log records no
robot: nothing is compared.

Two records are compared on what both hold:

- n, or the joint names: a different robot. Refused (:class:`~robodyn.errors.SettingsError`,
  exit 2, one line naming both robots and the fix).
- the robot's name, or the URDF's SHA-256 (n and joint names agreeing or unknown): maybe
  the same robot (an edited or renamed URDF), maybe not: a warning.
- the drive options (armature kg·m², viscous N·m·s/rad, Coulomb N·m, locked positions rad),
  for ``--robot`` against the data only (the oracle floor): a warning that names the
  options and the values the data record.

Every record read from a file is untrusted: a malformed one counts as no record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import PurePath
from typing import Any

from .checks import is_int, is_real
from .errors import SettingsError

__all__ = ["RobotRecord", "check_model_data", "check_robot_data", "identity", "record_of_meta",
           "record_of_model", "record_of_robot"]

#: The built-in robots (their n and joint names do not depend on their settings).
_BUILT_IN = ("puma560", "planar2")
#: describe() key -> the command-line option that sets it, and its unit.
_DRIVE = {"motor_inertia": ("--armature", "kg m^2"), "viscous": ("--viscous", "N m s/rad"),
          "coulomb": ("--coulomb", "N m")}
#: describe() keys compared elsewhere (the kind, the file: by its hash, the kept joints: by name)
_SKIP = ("name", "path", "sha256", "joints")


@dataclass(frozen=True)
class RobotRecord:
    """What a file records of a robot; ``None`` where it records nothing.

    Attributes
    ----------
    name : str
        The robot's own name: ``"puma560"``, ``"planar2"``, a URDF's robot name (or its
        file's stem, for files without ``robot_identity``).
    label : str
        How a message names it (``"puma560"``, ``"URDF 'arm' (arm.urdf)"``).
    n : int or None
    joint_names : tuple of str, or None
    sha256 : str or None
        The URDF file's SHA-256 (URDF robots only).
    description : dict
        The robot's description (``describe()``), for the drive options.
    """

    name: str
    label: str
    n: int | None
    joint_names: tuple[str, ...] | None
    sha256: str | None
    description: dict


def identity(robot) -> dict[str, Any]:
    """The JSON record of a robot's identity: ``{"name", "n", "joint_names"}`` (names may be absent)."""
    out: dict[str, Any] = {"name": str(getattr(robot, "name", type(robot).__name__)), "n": int(robot.n)}
    names = getattr(robot, "joint_names", None)
    if names:
        out["joint_names"] = [str(x) for x in names]
    return out


def _label(name: str, description: dict) -> str:
    path = description.get("path")
    if description.get("name") == "urdf":
        file = PurePath(path).name[:60] if isinstance(path, str) else "?"
        return f"URDF {name[:40]!r} ({file})"
    return name[:40]


def record_of_robot(robot) -> RobotRecord:
    """The record of a live robot (``--robot``, a rigid-body model's ``robot_``)."""
    description = robot.describe()
    names = getattr(robot, "joint_names", None)
    sha = description.get("sha256") if description.get("name") == "urdf" else None
    return RobotRecord(name=str(robot.name), label=_label(str(robot.name), description), n=int(robot.n),
                       joint_names=tuple(names) if names else None, sha256=sha, description=description)


def _built_in(name: str) -> tuple[int | None, tuple[str, ...] | None]:
    from . import robots  # deferred: pinocchio (through robodyn.robots)

    robot = robots.get(name)
    names = getattr(robot, "joint_names", None)
    return robot.n, (tuple(names) if names else None)


def record_of_meta(meta: Any) -> RobotRecord | None:
    """The record of a dataset's (or a model's training data's) meta, or None (untrusted)."""
    if not isinstance(meta, dict):
        return None
    description = meta.get("robot")
    if isinstance(description, str):
        description = {"name": description}
    if not isinstance(description, dict) or not isinstance(description.get("name"), str):
        return None
    kind = description["name"]
    n, names, sha = None, None, None
    if kind in _BUILT_IN:
        name = kind
        n, names = _built_in(kind)
    elif kind == "urdf":
        path = description.get("path")
        name = PurePath(path).stem if isinstance(path, str) else "urdf"
        sha = description.get("sha256") if isinstance(description.get("sha256"), str) else None
        kept = description.get("joints")
        if isinstance(kept, list) and kept and all(isinstance(x, str) for x in kept):
            names, n = tuple(kept), len(kept)
    else:
        name = kind
    ident = meta.get("robot_identity")
    if isinstance(ident, dict):
        if isinstance(ident.get("name"), str):
            name = ident["name"]
        if is_int(ident.get("n"), numpy=False) and ident["n"] > 0:
            n = ident["n"]
        joints = ident.get("joint_names")
        if isinstance(joints, list) and joints and all(isinstance(x, str) for x in joints):
            names = tuple(joints)
    return RobotRecord(name=name, label=_label(name, description), n=n, joint_names=names, sha256=sha,
                       description=description)


def record_of_model(model) -> RobotRecord | None:
    """The robot a model records: the one it was given (rigid-body, hybrid), else its training data's."""
    robot = getattr(model, "robot_", None)
    if robot is None and hasattr(model, "rigid_body_"):
        robot = getattr(model.rigid_body_, "robot_", None)
    if robot is not None:
        return record_of_robot(robot)
    return record_of_meta(getattr(model, "training_data_meta_", None))


def _differences(a: RobotRecord, b: RobotRecord) -> tuple[str | None, str | None]:
    """(why they are different robots, why they may be) — each None when it does not apply."""
    if a.n is not None and b.n is not None and a.n != b.n:
        return f"{a.n} joints against {b.n}", None
    if a.joint_names is not None and b.joint_names is not None and a.joint_names != b.joint_names:
        return f"joints {_names(a.joint_names)} against {_names(b.joint_names)}", None
    if a.sha256 is not None and b.sha256 is not None:
        if a.sha256 != b.sha256:
            return None, "the same joints but URDF files of other contents (SHA-256 differs): an edited URDF?"
        return None, None
    if a.name != b.name:
        return None, f"robots of other names ({a.label} and {b.label})"
    return None, None


def _names(names: tuple[str, ...]) -> str:
    text = ",".join(names)
    return text if len(text) <= 60 else text[:57] + "..."


def check_model_data(model, meta: Any, *, model_path: str, data_path: str) -> list[str]:
    """Refuse a model evaluated on another robot's data; the warnings where it may be meant.

    Raises
    ------
    SettingsError
        Both files record their robot and they differ in n or in joint names.
    """
    ours, theirs = record_of_model(model), record_of_meta(meta)
    if ours is None or theirs is None:
        return []
    refuse, doubt = _differences(ours, theirs)
    model_name, data_name = PurePath(model_path).name[:60], PurePath(data_path).name[:60]
    if refuse:
        raise SettingsError(f"{model_name} is a model of {ours.label} but {data_name} was recorded by "
                            f"{theirs.label}: {refuse}; fix: evaluate the model on its own robot's data, or "
                            f"train a model on {data_name}'s robot")
    return [f"{model_name} (robot {ours.label}) and {data_name} (robot {theirs.label}): {doubt}"] if doubt else []


def _values(description: dict, key: str, n: int) -> list[float] | None:
    value = description.get(key)
    if value is None or value is False:
        return [0.0] * n
    if isinstance(value, bool):
        return None  # puma560's motor_inertia=True: not a list of numbers
    if isinstance(value, (int, float)):
        value = [value] * n
    if isinstance(value, list) and len(value) == n and all(is_real(v) for v in value):
        return [float(v) for v in value]
    return None


def _drive_differences(given: RobotRecord, recorded: RobotRecord, n: int) -> tuple[list[str], list[str]]:
    """(options to add with the recorded values, settings --robot cannot give) that differ."""
    add, other = [], []
    a, b = given.description, recorded.description
    settable = a.get("name") in ("urdf", "planar2")  # the built-in PUMA takes no drive options
    for key, (flag, unit) in _DRIVE.items():
        mine, theirs = _values(a, key, n), _values(b, key, n)
        if mine is None or theirs is None:
            if a.get(key) != b.get(key) and (key in a or key in b):
                other.append(f"{key} {_short(b.get(key))} (--robot: {_short(a.get(key))})")
            continue
        if not all(math.isclose(x, y, rel_tol=1e-9, abs_tol=0.0) for x, y in zip(mine, theirs)):
            if settable and (key != "motor_inertia" or a.get("name") == "urdf"):
                add.append(f"{flag} {','.join(f'{v:.6g}' for v in theirs)}")
            else:
                other.append(f"{key} {_short(b.get(key))} (--robot: {_short(a.get(key))})")
    # the other settings: all of them for one kind of robot, the generic ones across kinds
    same_kind = a.get("name") == b.get("name")
    keys = sorted(set(a) | set(b)) if same_kind else ["friction", "gravity", "locked"]
    for key in keys:
        if key in _SKIP or key in _DRIVE or key not in b or a.get(key) == b.get(key):
            continue
        other.append(f"{key} {_short(b.get(key))} (--robot: {_short(a.get(key))})")
    return add, other


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def check_robot_data(robot, meta: Any, *, spec: str, data_path: str, drive: bool = True) -> list[str]:
    """Refuse ``--robot`` that is not the robot the data record; the warnings where it may be.

    Parameters
    ----------
    robot : Robot
        The robot of ``--robot``.
    meta : dict
        The data's meta (untrusted).
    spec : str
        ``--robot``'s text, for the messages.
    drive : bool
        Also compare the drive options (evaluate's oracle floor; not for training, which
        identifies them).

    Raises
    ------
    SettingsError
        The data record a robot of another n or other joint names.
    """
    theirs = record_of_meta(meta)
    if theirs is None:
        return []
    ours = record_of_robot(robot)
    refuse, doubt = _differences(ours, theirs)
    data_name = PurePath(data_path).name[:60]
    if refuse:
        raise SettingsError(f"--robot {spec[:60]} is {ours.label} but {data_name} was recorded by {theirs.label}: "
                            f"{refuse}; fix: pass the robot that recorded the data as --robot, or drop --robot "
                            "(the oracle is then rebuilt from the data's record where it can be)")
    lines = [f"--robot {spec[:60]} and {data_name}: {doubt}"] if doubt else []
    if drive and doubt is None and ours.n is not None:
        add, other = _drive_differences(ours, theirs, ours.n)
        if add:
            lines.append(f"{data_name} was recorded with other drive options than --robot {spec[:60]} has, so the "
                         f"oracle floor is not the true model's; fix: add {' '.join(add)} (the recorded values)")
        if other:
            lines.append(f"{data_name} was recorded with {'; '.join(other)}, which --robot {spec[:60]} does not "
                         "have; fix: drop --robot if the data's robot can be rebuilt from its record")
    return lines
