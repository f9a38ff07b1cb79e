"""The robot options of the command line and the robot they build.

Every verb with ``--robot`` (simulate, excite, train, evaluate) also takes ``--joints``,
``--lock``, ``--armature``, ``--viscous`` and ``--coulomb`` (:func:`add_robot_options`);
:func:`robot_from_args` builds the robot from all of them.

Units: locked positions in rad (m for prismatic joints), armature kg·m², viscous friction
N·m·s/rad, Coulomb friction N·m, tracking errors in degrees.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

from ..errors import SettingsError

__all__ = ["PLANT_OPTIONS", "add_robot_options", "check_joint_order", "check_robot_spec", "is_urdf_spec", "robot_from_args", "warn_tracking"]

#: The options of :func:`add_robot_options`, as argparse ``dest`` names.
PLANT_OPTIONS = ("joints", "lock", "armature", "viscous", "coulomb")


def _names(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",")]
    if not names or any(not name for name in names):
        raise argparse.ArgumentTypeError(f"must be joint names separated by commas, got {text[:60]!r}")
    return names


def _lock(text: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for part in text.split(","):
        name, sep, value = part.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not sep or not name.strip() or not math.isfinite(number):
            raise argparse.ArgumentTypeError(f"must be name=value pairs separated by commas (value in rad, m if "
                                             f"prismatic), got {part.strip()[:60]!r}")
        out[name.strip()] = number
    return out


def _values(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = [math.nan]
    if not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"must be one number >= 0 or one per joint separated by commas, "
                                         f"got {text[:60]!r}")
    return values



def add_robot_options(parser: argparse.ArgumentParser) -> None:
    """Add the options that shape the robot of ``--robot`` to a verb's parser."""
    parser.add_argument("--joints", type=_names, default=None, metavar="NAMES",
                        help="URDF: keep only these joints (names separated by commas, e.g. "
                             "panda_joint1,...,panda_joint7) and lock the others")
    parser.add_argument("--lock", type=_lock, default=None, metavar="NAME=VALUE,...",
                        help="URDF: positions of locked joints, name=value,... in rad (m if prismatic); "
                             "default 0 clipped into each joint's limits")
    parser.add_argument("--armature", type=_values, default=None, metavar="KG_M2",
                        help="URDF: motor inertia at each joint, kg m^2 (one value, or one per joint)")
    parser.add_argument("--viscous", type=_values, default=None, metavar="N_M_S",
                        help="URDF, planar2: viscous friction, N m s/rad (one value, or one per joint)")
    parser.add_argument("--coulomb", type=_values, default=None, metavar="N_M",
                        help="URDF, planar2: Coulomb friction, N m (one value, or one per joint)")


def is_urdf_spec(spec: str) -> bool:
    """Whether a ``--robot`` value names a URDF file (a .urdf name, or a path) rather than a built-in robot."""
    return spec.lower().endswith(".urdf") or os.sep in spec


#: The built-in robots' names, for --robot's suggestions.
_BUILT_IN = ("puma560", "planar2")
#: The most entries of a folder looked at for a suggestion.
_MOST_ENTRIES = 2000


def check_robot_spec(spec: str) -> None:
    """Refuse a ``--robot`` that is neither a built-in robot nor an existing file, naming the
    closest built-in name or URDF file of its folder (a typo: ``ur10.udrf``, ``amr.urdf``).

    Raises
    ------
    SettingsError
        The file does not exist (the message suggests the closest name, or the .urdf suffix).
    """
    import difflib  # deferred: difflib, only for a robot name not known

    if spec in _BUILT_IN or spec == "urdf" or os.path.exists(spec):
        return
    path = Path(spec)
    folder = path.parent
    names: list[str] = []
    try:
        with os.scandir(folder) as entries:
            for i, entry in enumerate(entries):
                if i >= _MOST_ENTRIES:
                    break
                if entry.name.lower().endswith(".urdf"):
                    names.append(entry.name)
    except OSError:
        pass
    close = difflib.get_close_matches(path.name, names, n=1, cutoff=0.6)
    built = difflib.get_close_matches(spec, _BUILT_IN, n=1, cutoff=0.6)
    if path.with_suffix(".urdf").name in names:
        fix = f"pass --robot {folder / path.with_suffix('.urdf').name}"
    elif close:
        fix = f"pass --robot {folder / close[0]} (the closest URDF file there)"
    elif built and not is_urdf_spec(spec):
        fix = f"pass --robot {built[0]} (a built-in robot)"
    else:
        fix = "give the path of an existing URDF file (.urdf), or puma560 or planar2"
    raise SettingsError(f"--robot {spec[:80]}: the file {spec[:80]} does not exist, and it is not a built-in robot "
                        f"(puma560, planar2); fix: {fix}")


def _one_or_all(values: list[float]) -> float | list[float]:
    return values[0] if len(values) == 1 else values


def check_joint_order(given: list[str] | None, order: list[str] | None) -> None:
    """Refuse ``--joints`` that name the robot's joints in another order than its q (the URDF's):
    a log's columns are read in the order ``--joints`` gives, and would be fitted to the wrong
    joints without a word (and ``--armature`` values given to the wrong ones)."""
    if not given or not order or list(given) == list(order) or sorted(given) != sorted(order):
        return
    shown = ",".join(order)
    raise SettingsError(f"--joints lists the joints in another order than the robot's q, which follows the URDF "
                        f"({shown[:200]}); the log's columns would go to the wrong joints; fix: --joints {shown[:400]}")


def robot_from_args(args: argparse.Namespace, **kwargs: Any):
    """The robot of ``args.robot`` (a built-in name or a URDF path) with the robot options.

    Parameters
    ----------
    args : argparse.Namespace
        ``robot`` and, where the verb has them, the :data:`PLANT_OPTIONS`.
    **kwargs
        More settings for the robot's factory (e.g. ``friction=True``).

    Raises
    ------
    SettingsError
        An option the robot cannot take (the message names it and the fix).
    RobotError
        From the factory: e.g. a joint name the URDF does not have (the message lists them).
    """
    from .. import robots  # deferred: numpy, kept out of the CLI's start

    spec = args.robot
    check_robot_spec(spec)
    given = {key: getattr(args, key, None) for key in PLANT_OPTIONS}
    named = [f"--{key}" for key, value in given.items() if value is not None]
    if is_urdf_spec(spec):
        options = {"joints": given["joints"], "locked": given["lock"]}
        for option, key in (("motor_inertia", "armature"), ("viscous", "viscous"), ("coulomb", "coulomb")):
            if given[key] is not None:
                options[option] = _one_or_all(given[key])
        robot = robots.from_urdf(spec, **options, **kwargs)
        check_joint_order(given["joints"], list(robot.joint_names))
        return robot
    if spec == "urdf":
        raise SettingsError("--robot urdf needs the file: pass --robot PATH.urdf instead")
    if spec == "planar2":
        wrong = [flag for flag in named if flag not in ("--viscous", "--coulomb")]
        for key in ("viscous", "coulomb"):
            values = given[key]
            if values is not None:
                if len(values) not in (1, 2):
                    raise SettingsError(f"--{key} has {len(values)} values but planar2 has 2 joints; fix: give one "
                                        "value, or two separated by a comma")
                kwargs[key] = _one_or_all(values)
    else:
        wrong = named
    if wrong:
        why = " (the built-in PUMA 560 has its own motor inertia and friction: --friction)" if spec == "puma560" else ""
        raise SettingsError(f"--robot {spec[:40]} takes no {', '.join(wrong)}{why}; fix: drop {', '.join(wrong)}, "
                            "or pass a URDF file (--robot PATH.urdf)")
    return robots.get(spec, **kwargs)


def warn_tracking(datasets, robot, controller_name: str) -> float:
    """Print one warning to stderr when a simulated robot missed its reference.

    Reads ``meta["tracking_error_deg"]`` of each dataset (the noise-free per-joint max
    |q − q_d| that :func:`robodyn.simulation.simulate` records); warns when the largest
    entry exceeds :data:`robodyn.simulation.TRACKING_TOLERANCE_DEG`.

    Parameters
    ----------
    datasets : Dataset or list of Dataset
        One simulation, or the episodes of one run.
    robot : Robot
        The plant (its name and joint names go into the message).
    controller_name : str
        The controller's CLI name.

    Returns
    -------
    worst : float
        The largest tracking error, degrees (NaN when no meta has one).
    """
    from ..simulation import TRACKING_TOLERANCE_DEG  # deferred: numpy, kept out of the CLI's start

    recorded = [d.meta.get("tracking_error_deg") for d in (datasets if isinstance(datasets, list) else [datasets])
                if isinstance(d.meta, dict)]
    recorded = [e for e in recorded if isinstance(e, list) and e]
    if not recorded or len({len(e) for e in recorded}) != 1:
        return math.nan
    errors = [max(column) for column in zip(*recorded)]
    joint = max(range(len(errors)), key=lambda j: errors[j])
    worst = float(errors[joint])
    if worst > TRACKING_TOLERANCE_DEG:
        names = getattr(robot, "joint_names", None)
        label = f"{joint + 1} ({names[joint]})" if names and len(names) == len(errors) else f"{joint + 1}"
        print(f"robodyn: warning: {robot.name} under {controller_name} tracks its reference only to {worst:.3g} deg "
              f"on joint {label} (tolerance {TRACKING_TOLERANCE_DEG:g} deg); fix: slow the reference "
              "(robodyn excite --qd-max/--qdd-max), give the URDF its motor inertia (--armature), or try "
              "another --controller", file=sys.stderr)
    return worst
