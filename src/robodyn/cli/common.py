"""What the verbs of the command line share: output checks and the robot they name.

Each verb checks its outputs before any work (:func:`check_output`), and builds the robot
of ``--robot`` (a built-in name or a URDF path) with :func:`robot_from_spec`.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import SettingsError
from .robot import check_robot_spec, robot_from_args

__all__ = ["check_output", "refuse_same", "robot_from_spec"]


def check_output(path: str, suffixes: tuple[str, ...], what: str, *inputs) -> None:
    """An output path of the right kind, not one of the inputs, writable: before any work."""
    from ..io.atomic import check_writable  # deferred: io.atomic (secrets, hashlib), kept out of the CLI's start

    if Path(path).suffix.lower() not in suffixes:
        shown = " or ".join(suffixes)
        raise SettingsError(f"{path[:80]}: {what} are written as {shown}; fix: name the output with a "
                            f"{shown} extension")
    check_writable(path)
    refuse_same(path, *inputs)


def refuse_same(out: str, *sources) -> None:
    """Refuse an output path that is one of the inputs (it would be overwritten)."""
    target = Path(out).resolve()
    for source in sources:
        if source and Path(source).resolve() == target:
            raise SettingsError(f"{out[:80]}: the output would overwrite the input {str(source)[:80]}; "
                                "fix: choose another output path")


def robot_from_spec(spec, **kwargs):
    """A robot from the command line: a built-in name or the path of a URDF file.

    ``spec`` is ``--robot``'s text, or the parsed arguments: then the robot options
    (``--joints``, ``--lock``, ``--armature``, ``--viscous``, ``--coulomb``) apply too
    (:func:`robodyn.cli.robot.robot_from_args`).
    """
    from .. import robots  # deferred: numpy, kept out of the CLI's start

    if not isinstance(spec, str):
        return robot_from_args(spec, **kwargs)

    check_robot_spec(spec)
    if spec.lower().endswith(".urdf") or os.sep in spec:
        return robots.from_urdf(spec, **kwargs)
    if spec == "urdf":
        raise SettingsError("--robot urdf needs the file: pass --robot PATH.urdf instead")
    return robots.get(spec, **kwargs)
