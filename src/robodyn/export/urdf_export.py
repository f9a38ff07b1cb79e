"""Write an identified rigid-body model into a URDF: consistent inertials, joint friction.

Units: as URDF: lengths m, masses kg, inertias kg·m² (about the centre of mass, in the
link frame), joint damping N·m·s/rad, joint friction N·m; armature kg·m².

:func:`export_urdf` copies a URDF (the robot's own, a given one with the same kinematics,
or :func:`robodyn.robots.to_urdf` of a built-in robot) and replaces its mass data by the
parameters of :func:`~.physical.physical_parameters`: body i (joint i's child link and the
links fixed to it, which Pinocchio merges into one body) gets one ``<inertial>`` on the
child link, the links fixed to it lose theirs, and each moving joint gets
``<dynamics damping="viscous" friction="Coulomb"/>`` (0 where the model has no such
column). URDF has no field for armature (motor inertia reflected to the joint) nor for an
asymmetric Coulomb offset: they go into XML comments and the :class:`ExportReport`;
``report.load()`` passes the armature back to :func:`robodyn.robots.from_urdf`.

The input is untrusted and read as :mod:`robodyn.robots.urdf` reads URDF: at most
``MAX_URDF_BYTES``, parsed by ElementTree (comments kept), checked by ``from_urdf``; the
output is written atomically and is never the input file.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..errors import RobotError, SettingsError
from ..identification.regressor import pinocchio_model, regressor_batch
from ..io.atomic import atomic_write, check_writable
from ..robots.urdf import MAX_URDF_BYTES, URDFRobot, from_urdf, to_urdf
from ..signals.friction import SMOOTH_VELOCITY
from .physical import PhysicalParameters, _rigid_body, physical_parameters

__all__ = ["ExportReport", "export_urdf"]

#: Comments this module writes start so (and are replaced when a file is exported again).
TAG = "robodyn export"
#: Largest relative difference between the written and the solved parameters (a self-check).
ROUND_TRIP_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class ExportReport:
    """What :func:`export_urdf` wrote.

    Attributes
    ----------
    path : Path
        The URDF written.
    source : str
        The URDF copied (a path), or ``"robodyn.robots.to_urdf(<robot>)"``.
    parameters : PhysicalParameters
        The parameters written, with the base residual and the consistency verdict.
    links : dict of str to str
        Each moving joint's child link, which holds the body's ``<inertial>``.
    cleared : tuple of str
        Links fixed to a moving body whose ``<inertial>`` was removed (merged into it).
    gravity : float
        The model's gravity, m/s² (URDF has none: pass it to ``from_urdf``).
    """

    path: Path
    source: str
    parameters: PhysicalParameters
    links: dict[str, str]
    cleared: tuple[str, ...]
    gravity: float
    joints: tuple[str, ...] | None = None
    locked: dict[str, float] | None = None
    coulomb_column: str = "sign"

    @property
    def armature(self) -> NDArray[np.float64] | None:
        """Armature per joint (n,) kg·m², or None if the model has no armature column."""
        a = self.parameters.drive.get("armature")
        return None if a is None else a.copy()

    @property
    def base_residual(self) -> float:
        """Relative RMS torque mismatch of the written parameters (see PhysicalParameters)."""
        return self.parameters.base_residual

    @property
    def identified_consistent(self) -> bool:
        """Whether the identified base parameters were physically consistent."""
        return self.parameters.identified_consistent

    def load(self):
        """The exported robot: ``from_urdf(path, motor_inertia=armature, friction=True, gravity)``.

        It has the model's M, C, G, viscous and symmetric Coulomb friction; not a Coulomb
        offset (the URDF keeps that in a comment only)."""
        return from_urdf(self.path, motor_inertia=self.armature, friction=True, gravity=self.gravity,
                         joints=self.joints, locked=self.locked)

    def summary(self) -> str:
        """Lines for people: the file, the residual and the verdict, and the armature (which a
        URDF has no field for) with the call that loads the robot with it."""
        p = self.parameters
        verdict = ("consistent: the URDF reproduces them exactly" if p.identified_consistent else
                   "NOT consistent: the URDF has the nearest consistent set")
        text = (f"wrote {self.path}: {len(p.body_names)} bodies from {self.source}, prior {p.prior}\n"
                f"identified base parameters {verdict}; base-parameter residual {p.base_residual:.3g} "
                f"(relative RMS torque), armature {'below' if self.armature is not None else 'none'}")
        if self.armature is not None:
            values = ", ".join(f"{a:.6g}" for a in self.armature)
            text += (f"\narmature per joint, kg·m² (also in the file's comments): [{values}]; load with "
                     f"robodyn.robots.from_urdf({str(self.path)!r}, motor_inertia=[{values}], friction=True)")
        if self.coulomb_column == "smooth":
            text += (f"\nnote: the model's Coulomb friction is friction x tanh(qd / {SMOOTH_VELOCITY:g} rad/s); "
                     "a robot loaded from the URDF applies friction x sign(qd)")
        return text


def _num(x: float) -> str:
    return repr(float(x))


def _comment(text: str) -> ET.Element:
    return ET.Comment(" " + text.replace("--", "- -") + " ")


def _read(path: Path) -> tuple[bytes, str]:
    """The bytes and SHA-256 of an input URDF, bounded as from_urdf bounds them."""
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_URDF_BYTES + 1)
    except OSError as exc:
        raise RobotError(f"{path}: cannot be read ({exc.strerror}); fix: check the path to the URDF file") from None
    if len(raw) > MAX_URDF_BYTES:
        raise RobotError(f"{path}: is larger than the {MAX_URDF_BYTES // 2**20} MiB a URDF may have; "
                         "fix: pass the robot's URDF (meshes stay in their own files)")
    return raw, hashlib.sha256(raw).hexdigest()


def _parse(raw: bytes, source: str) -> ET.Element:
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    try:
        parser.feed(raw)
        root = parser.close()
    except ET.ParseError as exc:
        raise RobotError(f"{source}: is not well-formed XML ({exc}); fix: repair the URDF") from None
    if root.tag != "robot":
        raise RobotError(f"{source}: is not URDF: the root element is <{root.tag}>; fix: pass a URDF file")
    return root


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def _check_kinematics(robot, pin_model, other, source: str) -> None:
    """Refuse a URDF whose joints (count, frames, axes) differ from the model's robot."""
    mine, theirs = list(pin_model.names)[1:], list(other.names)[1:]
    same = other.nv == pin_model.nv and other.njoints == pin_model.njoints
    if same:
        other = pin.Model(other)
        other.gravity = pin_model.gravity
        rng = np.random.default_rng(7)
        q, qd, qdd = (rng.uniform(-b, b, (8, pin_model.nv)) for b in (np.pi, 2.0, 10.0))
        Y1 = regressor_batch(pin_model, pin_model.createData(), q, qd, qdd, (False, False, False))
        Y2 = regressor_batch(other, other.createData(), q, qd, qdd, (False, False, False))
        same = bool(np.abs(Y1 - Y2).max() <= 1e-9 * max(1.0, np.abs(Y1).max()))
    if not same:
        raise SettingsError(f"{source}: its joints {theirs[:12]} do not match those of the model's robot "
                            f"{robot.name} {mine[:12]} (number, frames or axes differ); fix: pass the URDF of "
                            "the robot the model was trained on, or leave --urdf out")


def _input(model, urdf_in, out: Path) -> tuple[ET.Element, str, list[str]]:
    """The URDF to copy, parsed, its name and its moving joints (in the model's order);
    checked against the model's robot."""
    robot = model.robot_
    pin_model = pinocchio_model(robot)
    if urdf_in is None and isinstance(robot, URDFRobot):
        urdf_in = robot.path
        expected = robot.describe().get("sha256")
    else:
        expected = None
    if urdf_in is None:
        text = to_urdf(pin_model)
        return _parse(text.encode(), "<to_urdf>"), f"robodyn.robots.to_urdf({robot.name})", list(pin_model.names)[1:]
    path = Path(urdf_in)
    if _same_file(path, out):
        raise SettingsError(f"{str(out)[:80]}: the output would overwrite the input URDF {str(path)[:80]}; "
                            "fix: choose another output path")
    if not path.is_file():
        raise RobotError(f"{path}: no such file; fix: check the path to the URDF file")
    raw, digest = _read(path)
    if expected is not None and digest != expected:
        raise RobotError(f"{path}: the model's URDF has changed since the model was made (its SHA-256 differs); "
                         "fix: restore the file, or pass --urdf with a URDF of the same robot")
    # every check of the loader, on these very bytes, with the model's joints kept and locked
    settings = robot.describe() if isinstance(robot, URDFRobot) else {}
    other = from_urdf(path, sha256=digest, joints=settings.get("joints"), locked=settings.get("locked"))
    _check_kinematics(robot, pin_model, other.model, str(path))
    return _parse(raw, str(path)), str(path), other.joint_names


def _bodies(root: ET.Element, joint_names: list[str], source: str) -> tuple[dict[str, str], dict[str, list[str]]]:
    """Each moving joint's child link, and the links fixed to it (merged into its body).

    A joint the model does not keep (locked: a gripper's fingers, say) counts as fixed: the
    identified body holds its links at the locked position, and they are left massless."""
    joints = {j.get("name"): j for j in root.findall("joint")}  # not the <transmission> ones
    kept = set(joint_names)
    children: dict[str, list[tuple[str, str]]] = {}
    for name, j in joints.items():
        parent, child = j.find("parent"), j.find("child")
        if parent is not None and child is not None:
            kind = j.get("type", "") if name in kept else "fixed"
            children.setdefault(parent.get("link", ""), []).append((kind, child.get("link", "")))
    links, merged = {}, {}
    for name in joint_names:
        element = joints.get(name)
        child = None if element is None else element.find("child")
        if child is None:
            raise SettingsError(f"{source}: has no joint {name!r} with a child link; fix: pass the robot's URDF")
        links[name] = child.get("link", "")
        stack, found = [links[name]], []
        while stack:
            for kind, link in children.get(stack.pop(), []):
                if kind == "fixed" and link not in found:
                    found.append(link)
                    stack.append(link)
        merged[name] = found
    return links, merged


def _inertial(mass: float, com: NDArray[np.float64], I: NDArray[np.float64]) -> ET.Element:
    element = ET.Element("inertial")
    ET.SubElement(element, "origin", xyz=" ".join(_num(x) for x in com), rpy="0 0 0")
    ET.SubElement(element, "mass", value=_num(mass))
    ET.SubElement(element, "inertia", ixx=_num(I[0, 0]), ixy=_num(I[0, 1]), ixz=_num(I[0, 2]),
                  iyy=_num(I[1, 1]), iyz=_num(I[1, 2]), izz=_num(I[2, 2]))
    return element


def _edit(root: ET.Element, params: PhysicalParameters, joint_names: list[str], source: str):
    """Replace the inertials and dynamics in place; returns (links, cleared)."""
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag is ET.Comment and (child.text or "").strip().startswith(TAG):
                parent.remove(child)
    links, merged = _bodies(root, joint_names, source)
    by_name = {link.get("name"): link for link in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}  # not the <transmission> ones
    n = len(joint_names)
    viscous = params.drive.get("viscous", np.zeros(n))
    coulomb = params.drive.get("coulomb", np.zeros(n))
    armature, offset = params.drive.get("armature"), params.drive.get("coulomb_offset")
    cleared = []
    for i, name in enumerate(joint_names):
        for link_name in [links[name], *merged[name]]:
            link = by_name.get(link_name)
            if link is None:
                raise SettingsError(f"{source}: joint {name!r} names a link {link_name!r} it does not define; "
                                    "fix: repair the URDF")
            for old in link.findall("inertial"):
                link.remove(old)
            if link_name != links[name]:
                cleared.append(link_name)
        by_name[links[name]].insert(0, _inertial(params.mass[i], params.com[i], params.inertia_com[i]))
        joint = joints[name]
        dynamics = joint.find("dynamics")
        if dynamics is None:
            dynamics = ET.SubElement(joint, "dynamics")
        dynamics.set("damping", _num(viscous[i]))
        dynamics.set("friction", _num(coulomb[i]))
        notes = []
        if armature is not None:
            notes.append(f"armature {_num(armature[i])} kg·m² (motor inertia at the joint)")
        if offset is not None:
            notes.append(f"Coulomb offset {_num(offset[i])} N·m (c+ = friction + offset, c- = -friction + offset)")
        if notes:
            joint.insert(0, _comment(f"{TAG}: {'; '.join(notes)}; URDF has no field for it"))
    return links, tuple(cleared)


def _header(params: PhysicalParameters, gravity: float, coulomb_column: str = "sign") -> ET.Element:
    verdict = "were" if params.identified_consistent else "were NOT (nearest consistent set written)"
    text = (f"{TAG}: inertials and joint dynamics of a RigidBody model; its base parameters {verdict} "
            f"physically consistent; base-parameter residual {params.base_residual:.3g} (relative RMS torque); "
            f"prior {params.prior}; gravity {gravity:g} m/s²")
    if coulomb_column == "smooth":
        text += (f"; Coulomb friction identified as friction x tanh(qd / {SMOOTH_VELOCITY:g} rad/s), "
                 "not friction x sign(qd)")
    armature = params.drive.get("armature")
    if armature is not None:
        text += ("; armature per joint (kg·m², load with robodyn.robots.from_urdf(path, motor_inertia=[...], "
                 f"friction=True)): [{', '.join(_num(a) for a in armature)}]")
    return _comment(text)


def _round_trip(text: str, params: PhysicalParameters, joint_names: list[str]) -> None:
    """The written file holds the solved parameters (a self-check, not an input check)."""
    model = pin.buildModelFromXML(text)
    written = np.array([model.inertias[model.getJointId(name)].toDynamicParameters() for name in joint_names])
    scale = np.abs(params.standard).max(axis=1, keepdims=True)
    if not np.all(np.abs(written - params.standard) <= ROUND_TRIP_RTOL * scale):
        raise RuntimeError("the exported URDF does not hold the solved parameters (a bug in robodyn.export)")


def export_urdf(model: Any, urdf_in: str | os.PathLike[str] | None, out_path: str | os.PathLike[str], *,
                prior: Any = None) -> ExportReport:
    """Write a URDF with a rigid-body model's physically consistent parameters.

    Parameters
    ----------
    model : RigidBody
        A fitted rigid-body model.
    urdf_in : path-like or None
        The URDF to copy: one with the kinematics of the model's robot (checked). None: the
        robot's own URDF (a URDF robot, unchanged since the fit), else
        :func:`robodyn.robots.to_urdf` of the built-in robot.
    out_path : path-like
        Where to write (atomically); never the input.
    prior : see :func:`~.physical.physical_parameters`

    Returns
    -------
    ExportReport

    Raises
    ------
    SettingsError
        Not a RigidBody model; a URDF whose joints do not match the model's robot; an
        output that would overwrite the input.
    RobotError
        An unreadable or invalid input URDF.
    OutputError
        The output cannot be written.
    """
    model = _rigid_body(model)
    out = Path(out_path)
    check_writable(out)
    robot = model.robot_
    own = getattr(robot, "path", None)
    if own is not None and _same_file(Path(own), out):
        raise SettingsError(f"{str(out)[:80]}: the output would overwrite the model's URDF {own[:80]}; "
                            "fix: choose another output path")
    root, source, joint_names = _input(model, urdf_in, out)
    params = physical_parameters(model, prior=prior)
    gravity = float(-robot.gravity_vector[2])
    links, cleared = _edit(root, params, joint_names, source)
    root.insert(0, _header(params, gravity, getattr(model, "coulomb_column", "sign")))
    ET.indent(root)
    text = '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    _round_trip(text, params, joint_names)
    atomic_write(out, lambda f: f.write(text), text=True)
    settings = robot.describe() if hasattr(robot, "describe") else {}
    kept = settings.get("joints")
    return ExportReport(path=out, source=source, parameters=params, links=links, cleared=cleared, gravity=gravity,
                        joints=None if kept is None else tuple(kept), locked=settings.get("locked"),
                        coulomb_column=getattr(model, "coulomb_column", "sign"))
