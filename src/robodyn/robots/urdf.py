"""Robots from URDF files (through Pinocchio's parser), and URDF export of Pinocchio robots.

Units: SI and radians, as URDF itself: lengths m, masses kg, inertias kg·m², joint
damping N·m·s/rad, joint friction N·m, gravity m/s².

The base is fixed (no floating root joint). Fixed joints are merged into their parent
body by Pinocchio; revolute, prismatic and continuous joints become the n joints, in
Pinocchio's depth-first order (``robot.joint_names``). A continuous joint is loaded as an
unbounded revolute joint with one coordinate (the angle), not Pinocchio's default
(cos, sin) pair, so that ``q`` always has n entries.
"""

from __future__ import annotations

import hashlib
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..io.atomic import atomic_write
from .base import RobotError
from .locking import reduce_model
from .pinocchio_robot import PinocchioRobot

__all__ = ["URDFRobot", "from_urdf", "to_urdf"]

_MOVING = {"revolute", "prismatic", "continuous"}
_UNSUPPORTED = {"floating", "planar"}
_BIG = repr(float(np.finfo(float).max))  # Pinocchio's own "no limit"
#: The largest URDF file read, bytes (robot descriptions are kilobytes; meshes are separate files).
MAX_URDF_BYTES = 16 * 2**20
#: The most moving joints a URDF robot may have.
MAX_URDF_JOINTS = 64


class URDFRobot(PinocchioRobot):
    """A robot loaded from a URDF file; build it with :func:`from_urdf`."""

    path: str

    def describe(self) -> dict[str, Any]:
        # "name" is the factory ("urdf") so that robots.get(**describe()) reloads the file;
        # the URDF's own robot name is self.name.
        return {"name": "urdf", **self._settings}


def _fail(path: str | os.PathLike[str], problem: str, fix: str) -> RobotError:
    return RobotError(f"{path}: {problem}; fix: {fix}")


def from_urdf(
    path: str | os.PathLike[str],
    *,
    joints: Sequence[str] | None = None,
    locked: Mapping[str, float] | None = None,
    motor_inertia: ArrayLike | None = None,
    friction: bool = False,
    viscous: ArrayLike | None = None,
    coulomb: ArrayLike | None = None,
    gravity: float = 9.81,
    sha256: str | None = None,
) -> URDFRobot:
    """Load a fixed-base robot with inertial data from a URDF file.

    Parameters
    ----------
    path : str or path-like
        The URDF file. Meshes it names are not read.
    joints : sequence of str, optional
        Keep only these moving joints, by name; lock every other one (see ``locked``).
        The kept joints stay in the file's (Pinocchio's depth-first) order, which is the
        order of q (``robot.joint_names``). Default: keep every joint not in ``locked``.
    locked : mapping of str to float, optional
        Positions of locked joints, rad (m for prismatic joints), within their limits. A
        joint neither kept nor listed is locked at 0 clipped into its limits. A locked
        joint is rigid: its links are merged into its parent at that position
        (:func:`robodyn.robots.locking.reduce_model`).
    motor_inertia : float or array_like, shape (n,), optional
        Motor inertia (armature) reflected to each kept joint (``Jm G²``), kg·m², added to
        the diagonal of M. URDF has no field for it; default none.
    friction : bool
        Use each joint's ``<dynamics damping="…" friction="…"/>`` as viscous
        (N·m·s/rad) and symmetric Coulomb (N·m) friction. Default off.
    viscous : float or array_like, shape (n,), optional
        Viscous friction of each kept joint, N·m·s/rad (≥ 0); replaces the file's
        ``damping`` (with or without ``friction``).
    coulomb : float or array_like, shape (n,), optional
        Symmetric Coulomb friction of each kept joint, N·m (≥ 0); replaces the file's
        ``friction`` (with or without ``friction``).
    gravity : float
        Magnitude of gravity along -z of the base, m/s².
    sha256 : str, optional
        Expected SHA-256 of the file (as in :meth:`describe`); refuse the file if it differs.

    Returns
    -------
    robot : URDFRobot
        ``robot.name`` is the URDF's robot name; ``robot.describe()`` holds
        ``{"name": "urdf", "path", "sha256", "motor_inertia", "friction", "gravity"}``,
        plus ``"joints"`` (kept names) and ``"locked"`` (every locked joint's position)
        when joints are locked, and ``"viscous"``/``"coulomb"`` (lists) when given, so
        that ``robots.get(**robot.describe())`` rebuilds the same plant.

    Raises
    ------
    RobotError (a ValueError)
        The file is missing or unreadable, is not URDF, has no revolute, prismatic or
        continuous joint, has a floating or planar joint, has no mass anywhere, its M(q) is
        singular, or its hash differs from ``sha256``; a joint name it does not have (the
        message lists the joints it has), a locked position outside the joint's limits, or
        plant options that do not fit the kept joints. The message names the file.
    """
    path = Path(path)
    digest, root = _read_urdf(path, sha256)
    _check_joints(path, root)
    model = _build_model(path, root)
    name = model.name or path.stem
    model, positions = (reduce_model(model, joints=joints, locked=locked, source=str(path))
                        if joints is not None or locked else (model, {}))
    armature = _per_joint(path, "motor_inertia", motor_inertia, model.nv, "kg·m²")
    viscous_v = _per_joint(path, "viscous", viscous, model.nv, "N·m·s/rad")
    coulomb_v = _per_joint(path, "coulomb", coulomb, model.nv, "N·m")
    kwargs = _friction(model, friction, viscous_v, coulomb_v)
    settings = _settings(path, digest, armature, friction, gravity, positions, list(model.names)[1:], viscous_v,
                         coulomb_v)
    robot = URDFRobot(model, name=name, armature=armature, gravity=gravity, settings=settings, **kwargs)
    robot.path = str(path.resolve())
    _check_inertia(path, model, robot)
    return robot


def _read_urdf(path: Path, sha256: str | None) -> tuple[str, ET.Element]:
    """The file's SHA-256 and its XML root, refused if missing, too large, changed or not URDF."""
    if not path.is_file():
        raise _fail(path, "no such file", "check the path to the URDF file")
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise _fail(path, f"cannot be read ({exc.strerror})", "check its permissions") from None
    if size > MAX_URDF_BYTES:
        raise _fail(path, f"has {size / 2**20:.0f} MiB, more than the {MAX_URDF_BYTES // 2**20} MiB a URDF may have",
                    "pass the robot's URDF (meshes stay in their own files)")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise _fail(path, f"cannot be read ({exc.strerror})", "check its permissions") from None
    digest = hashlib.sha256(raw).hexdigest()
    if sha256 is not None and sha256 != digest:
        raise _fail(
            path,
            f"its SHA-256 is {digest}, not the expected {sha256} (the file has changed)",
            "restore the file the data was made with, or load it without sha256",
        )
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise _fail(path, f"is not well-formed XML ({exc})", "repair the URDF") from None
    if root.tag != "robot":
        raise _fail(
            path, f"is not URDF: the root element is <{root.tag}>, not <robot>", "pass a URDF file"
        )
    return digest, root


def _check_joints(path: Path, root: ET.Element) -> None:
    """Refuse a floating or planar joint, no moving joint or too many; make each continuous
    joint a revolute one without position limits (one coordinate per joint)."""
    moving = 0
    for joint in root.findall("joint"):  # the robot's joints, not those named inside <transmission>
        kind = joint.get("type", "")
        if kind in _UNSUPPORTED:
            raise _fail(
                path,
                f"joint {joint.get('name')!r} is of type {kind!r}",
                "use revolute, prismatic, continuous or fixed joints (the base is fixed)",
            )
        if kind == "continuous":
            # One coordinate per joint: make it a revolute joint without position limits.
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort=_BIG, velocity=_BIG)
            limit.set("lower", "-" + _BIG)
            limit.set("upper", _BIG)
        moving += kind in _MOVING
    if moving > MAX_URDF_JOINTS:
        raise _fail(path, f"has {moving} moving joints, more than the {MAX_URDF_JOINTS} robodyn models",
                    "pass a manipulator's URDF, or lock joints in the file (type fixed)")
    if moving == 0:
        raise _fail(
            path, "has no revolute, prismatic or continuous joint", "describe the robot's moving joints"
        )


def _build_model(path: Path, root: ET.Element) -> pin.Model:
    """Pinocchio's model of the (checked) URDF: one coordinate per joint, some mass."""
    try:
        model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    except (ValueError, RuntimeError) as exc:
        raise _fail(path, f"Pinocchio could not build a model from it ({exc})", "repair the URDF") from None
    if model.nq != model.nv:
        raise _fail(
            path,
            f"has joints with more than one coordinate (nq = {model.nq}, nv = {model.nv})",
            "use one-degree-of-freedom joints",
        )
    if sum(model.inertias[i].mass for i in range(1, model.njoints)) <= 0:
        raise _fail(path, "every link has zero mass", "give the moving links <inertial> data")
    return model


def _friction(model: pin.Model, friction: bool, viscous_v: np.ndarray | None,
              coulomb_v: np.ndarray | None) -> dict[str, Any]:
    """The friction keywords of :class:`URDFRobot`: the file's (``friction``), replaced by
    the viscous (N·m·s/rad) and Coulomb (N·m) values given."""
    kwargs: dict[str, Any] = {}
    if friction:
        kwargs = dict(
            viscous=np.array(model.damping),
            coulomb_pos=np.array(model.upperDryFrictionLimit),
            coulomb_neg=np.array(model.lowerDryFrictionLimit),
        )
    if viscous_v is not None:
        kwargs["viscous"] = viscous_v
    if coulomb_v is not None:
        kwargs.update(coulomb_pos=coulomb_v, coulomb_neg=-coulomb_v)
    return kwargs


def _settings(path: Path, digest: str, armature: np.ndarray | None, friction: bool, gravity: float,
              positions: dict[str, float], kept: list[str], viscous_v: np.ndarray | None,
              coulomb_v: np.ndarray | None) -> dict[str, Any]:
    """What ``describe()`` records so that ``robots.get(**robot.describe())`` rebuilds the plant."""
    settings: dict[str, Any] = {
        "path": str(path.resolve()),
        "sha256": digest,
        "motor_inertia": None if armature is None else armature.tolist(),
        "friction": bool(friction),
        "gravity": float(gravity),
    }
    if positions:
        settings["joints"] = kept
        settings["locked"] = positions
    if viscous_v is not None:
        settings["viscous"] = viscous_v.tolist()
    if coulomb_v is not None:
        settings["coulomb"] = coulomb_v.tolist()
    return settings


def _check_inertia(path: Path, model: pin.Model, robot: URDFRobot) -> None:
    """Refuse a robot whose M(q) is singular (a joint that moves no mass)."""
    # A joint that moves no mass gives a singular M; test at a generic configuration.
    lo = np.clip(np.array(model.lowerPositionLimit), -math.pi, math.pi)
    hi = np.clip(np.array(model.upperPositionLimit), -math.pi, math.pi)
    q = lo + (hi - lo) * np.random.default_rng(0).uniform(0.2, 0.8, model.nv)
    try:
        np.linalg.cholesky(robot.inertia(q))
    except np.linalg.LinAlgError:
        raise _fail(
            path,
            "its inertia matrix M(q) is singular: some joint moves no mass or inertia",
            "add <inertial> data to the links that joint carries, or pass motor_inertia",
        ) from None


def _per_joint(path: Path, what: str, value: ArrayLike | None, n: int, unit: str) -> np.ndarray | None:
    """One number for every joint or one per joint, finite and ≥ 0, as shape (n,); or None."""
    if value is None:
        return None
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = np.full(n + 1, np.nan)
    if v.ndim > 1 or v.size not in (1, n) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise _fail(path, f"{what} {value!r} does not fit its {n} joints",
                    f"pass one number or {n} numbers ≥ 0, {unit}, one per joint")
    return np.broadcast_to(v.reshape(-1), (n,)).copy()


def _joint_kind(joint: pin.JointModel) -> tuple[str, np.ndarray]:
    name = joint.shortname()
    axes = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return "revolute", axes[name[-1]]
    if name in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return "continuous", axes[name[-1]]
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return "prismatic", axes[name[-1]]
    if name == "JointModelRevoluteUnaligned":
        return "revolute", np.array(joint.extract().axis)
    if name == "JointModelRevoluteUnboundedUnaligned":
        return "continuous", np.array(joint.extract().axis)
    if name == "JointModelPrismaticUnaligned":
        return "prismatic", np.array(joint.extract().axis)
    raise RobotError(f"to_urdf: joint type {name} has no URDF equivalent")


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v: ArrayLike) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=float))


def to_urdf(robot: PinocchioRobot | pin.Model, path: str | os.PathLike[str] | None = None) -> str:
    """Write the rigid-body model of a Pinocchio-backed robot as URDF.

    Each Pinocchio joint becomes a URDF joint and a link ``<joint name>_link`` holding the
    joint's total inertia (its bodies merged), expressed in the joint frame. Numbers are
    written with full precision, so :func:`from_urdf` reproduces M, C and G to rounding.
    Motor inertia (armature) and friction are not written: URDF has no armature field, and
    the toolbox's asymmetric Coulomb friction has no URDF form; pass them to
    :func:`from_urdf` again (``motor_inertia=robot.armature``).

    Parameters
    ----------
    robot : PinocchioRobot or pinocchio.Model
        A fixed-base model with one-degree-of-freedom joints (e.g. :func:`puma560`).
    path : str or path-like, optional
        Where to write the file (atomically: a temporary file, then a rename).

    Returns
    -------
    urdf : str
        The URDF text.
    """
    model = robot.model if isinstance(robot, PinocchioRobot) else robot
    if not isinstance(model, pin.Model):
        raise RobotError(
            f"to_urdf needs a Pinocchio-backed robot (puma560, from_urdf) or a pinocchio.Model, "
            f"got {type(robot).__name__}"
        )
    names = list(model.names)
    link = ["base"] + [f"{names[i]}_link" for i in range(1, model.njoints)]
    lines = ['<?xml version="1.0"?>', f'<robot name="{model.name or "robot"}">', '  <link name="base"/>']
    for i in range(1, model.njoints):
        Y = model.inertias[i]
        I = np.array(Y.inertia)  # noqa: E741 (about the COM, joint-frame axes)
        lines += [
            f'  <link name="{link[i]}">',
            "    <inertial>",
            f'      <origin xyz="{_vec(Y.lever)}" rpy="0 0 0"/>',
            f'      <mass value="{_num(Y.mass)}"/>',
            f'      <inertia ixx="{_num(I[0, 0])}" ixy="{_num(I[0, 1])}" ixz="{_num(I[0, 2])}" '
            f'iyy="{_num(I[1, 1])}" iyz="{_num(I[1, 2])}" izz="{_num(I[2, 2])}"/>',
            "    </inertial>",
            "  </link>",
        ]
    for i in range(1, model.njoints):
        kind, axis = _joint_kind(model.joints[i])
        idx = model.joints[i].idx_q
        lo, hi = float(model.lowerPositionLimit[idx]), float(model.upperPositionLimit[idx])
        limited = math.isfinite(lo) and math.isfinite(hi) and max(abs(lo), abs(hi)) < 1e300
        if kind == "revolute" and not limited:
            kind = "continuous"
        X = model.jointPlacements[i]
        lines += [
            f'  <joint name="{names[i]}" type="{kind}">',
            f'    <parent link="{link[model.parents[i]]}"/>',
            f'    <child link="{link[i]}"/>',
            f'    <origin xyz="{_vec(X.translation)}" rpy="{_vec(pin.rpy.matrixToRpy(X.rotation))}"/>',
            f'    <axis xyz="{_vec(axis)}"/>',
        ]
        effort = float(model.effortLimit[model.joints[i].idx_v])
        velocity = float(model.velocityLimit[model.joints[i].idx_v])
        effort = effort if math.isfinite(effort) else float(_BIG)
        velocity = velocity if math.isfinite(velocity) else float(_BIG)
        bounds = f' lower="{_num(lo)}" upper="{_num(hi)}"' if kind != "continuous" and limited else ""
        if kind == "prismatic" and not limited:
            bounds = f' lower="-{_BIG}" upper="{_BIG}"'
        lines += [f'    <limit{bounds} effort="{_num(effort)}" velocity="{_num(velocity)}"/>', "  </joint>"]
    lines.append("</robot>")
    text = "\n".join(lines) + "\n"
    if path is not None:
        atomic_write(path, lambda f: f.write(text), text=True)
    return text
