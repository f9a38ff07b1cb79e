"""URDF robots: a hand-written planar-arm URDF against the closed form, PUMA export round trip,
and refusals that name the file.

Units: SI and radians.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import robodyn.robots as robots

TOL = 1e-10
ARM = dict(m1=2.0, m2=3.0, l1=1.5, l2=1.2, lc1=0.7, lc2=0.4, I1=0.1, I2=0.05)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


def planar2_urdf(m1, m2, l1, l2, lc1, lc2, I1, I2, joint2="revolute", damping=""):  # noqa: N803
    # The arm in the x–z plane: links along x at q = 0, joint axes along -y so that a positive
    # angle lifts the link (x towards +z), gravity -z. Inertia about the COM: I about y (the
    # axis of motion); the other moments do not enter planar motion and are arbitrary.
    limit = '<limit lower="-10" upper="10" effort="100" velocity="10"/>'
    limit2 = limit if joint2 == "revolute" else ""
    return f"""<?xml version="1.0"?>
<robot name="planar2_urdf">
  <link name="base"/>
  <link name="upper_arm">
    <inertial>
      <origin xyz="{lc1} 0 0" rpy="0 0 0"/>
      <mass value="{m1}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="{I1}" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="{lc2} 0 0" rpy="0 0 0"/>
      <mass value="{m2}"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="{I2}" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <link name="tool"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>{limit}{damping}
  </joint>
  <joint name="elbow" type="{joint2}">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="{l1} 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>{limit2}{damping}
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="forearm"/><child link="tool"/>
    <origin xyz="{l2} 0 0" rpy="0 0 0"/>
  </joint>
</robot>
"""


@pytest.fixture
def arm_file(tmp_path: Path) -> Path:
    path = tmp_path / "planar2.urdf"
    path.write_text(planar2_urdf(**ARM))
    return path


def random_states(n: int, N: int = 20, seed: int = 11) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (N, n)), rng.normal(size=(N, n)), rng.normal(0, 5, (N, n))


def test_planar2_urdf_matches_closed_form(arm_file: Path) -> None:
    urdf, closed = robots.from_urdf(arm_file), robots.planar2(**ARM)
    assert urdf.n == 2 and urdf.joint_names == ["shoulder", "elbow"] and urdf.name == "planar2_urdf"
    q, qd, tau = random_states(2)
    for k in range(len(q)):
        assert rel(urdf.inertia(q[k]), closed.inertia(q[k])) < TOL
        assert rel(urdf.gravity(q[k]), closed.gravity(q[k])) < TOL
        assert rel(urdf.coriolis(q[k], qd[k]), closed.coriolis(q[k], qd[k])) < TOL
    assert rel(urdf.bias(q, qd), closed.bias(q, qd)) < TOL
    assert rel(urdf.forward_dynamics(q, qd, tau), closed.forward_dynamics(q, qd, tau)) < TOL
    assert rel(urdf.potential_energy(q), closed.potential_energy(q)) < TOL


def test_continuous_joint_has_one_coordinate(tmp_path: Path) -> None:
    path = tmp_path / "continuous.urdf"
    path.write_text(planar2_urdf(**ARM, joint2="continuous"))
    urdf, closed = robots.from_urdf(path), robots.planar2(**ARM)
    assert urdf.n == 2
    q, qd, _ = random_states(2, 5)
    q[:, 1] *= 3  # beyond ±π: an angle, not a bounded coordinate
    assert rel(urdf.inertia(q), closed.inertia(q)) < TOL
    assert rel(urdf.bias(q, qd), closed.bias(q, qd)) < TOL


def test_friction_and_motor_inertia_from_options(tmp_path: Path) -> None:
    path = tmp_path / "damped.urdf"
    path.write_text(planar2_urdf(**ARM, damping='<dynamics damping="0.4" friction="0.2"/>'))
    closed = robots.planar2(**ARM, viscous=0.4, coulomb=0.2)
    urdf = robots.from_urdf(path, friction=True, motor_inertia=[0.5, 0.25])
    qd = np.array([[1.0, -2.0], [0.0, 0.5]])
    assert rel(urdf.friction(qd), closed.friction(qd)) < 1e-14
    assert np.all(robots.from_urdf(path).friction(qd) == 0.0)  # off by default
    q = np.array([[0.3, -0.2], [1.0, 2.0]])
    expected = np.broadcast_to(np.diag([0.5, 0.25]), (2, 2, 2))
    np.testing.assert_allclose(urdf.inertia(q) - closed.inertia(q), expected, atol=1e-12)
    with pytest.raises(ValueError, match="motor_inertia"):
        robots.from_urdf(path, motor_inertia=[1.0, 2.0, 3.0])


def test_puma_round_trip_through_urdf(tmp_path: Path) -> None:
    rigid, full = robots.puma560(motor_inertia=False), robots.puma560()
    path = tmp_path / "puma560.urdf"
    text = robots.to_urdf(rigid, path)
    assert path.read_text() == text
    loaded = robots.from_urdf(path)
    loaded_full = robots.from_urdf(path, motor_inertia=full.armature)
    q, qd, tau = random_states(6)
    assert rel(loaded.inertia(q), rigid.inertia(q)) < TOL
    assert rel(loaded.gravity(q), rigid.gravity(q)) < TOL
    assert rel(loaded.coriolis(q, qd), rigid.coriolis(q, qd)) < TOL
    assert rel(loaded_full.inertia(q), full.inertia(q)) < TOL
    assert rel(loaded_full.forward_dynamics(q, qd, tau), full.forward_dynamics(q, qd, tau)) < TOL
    # and a second export is the same robot again
    robots.to_urdf(loaded, tmp_path / "again.urdf")
    again = robots.from_urdf(tmp_path / "again.urdf")
    assert rel(again.inertia(q), rigid.inertia(q)) < TOL


def test_describe_rebuilds_and_pins_the_file(arm_file: Path) -> None:
    robot = robots.from_urdf(arm_file, motor_inertia=0.1)
    d = robot.describe()
    # a robot's description rebuilds it from anywhere: the absolute path (a model file names
    # the URDF relative to itself instead, tests/test_urdf_names.py)
    assert d["name"] == "urdf" and d["path"] == str(arm_file.resolve()) and d["motor_inertia"] == [0.1, 0.1]
    assert json.loads(json.dumps(d)) == d
    again = robots.get(**d)
    q = np.array([0.2, 0.4])
    np.testing.assert_array_equal(again.inertia(q), robot.inertia(q))
    arm_file.write_text(planar2_urdf(**{**ARM, "m2": 4.0}))
    with pytest.raises(ValueError, match="SHA-256"):
        robots.get(**d)


def test_to_urdf_refuses_closed_form_robot() -> None:
    with pytest.raises(ValueError, match="Pinocchio"):
        robots.to_urdf(robots.planar2())


@pytest.mark.parametrize(
    "content, why",
    [
        (None, "no such file"),
        ("<robot name='x'><link name='a'/><joint", "not well-formed"),
        ("<sdf version='1.6'/>", "not URDF"),
        ("<robot name='x'><link name='a'/></robot>", "no revolute"),
        (planar2_urdf(**{**ARM, "m1": 0.0, "m2": 0.0}), "zero mass"),
        (planar2_urdf(**ARM).replace('type="revolute"', 'type="floating"', 1), "floating"),
        (planar2_urdf(**{**ARM, "m2": 0.0, "I2": 0.0}), "singular"),  # the elbow moves nothing
    ],
    ids=["missing", "malformed", "not-urdf", "no-joints", "massless", "floating", "singular"],
)
def test_bad_urdf_names_the_file(tmp_path: Path, content: str | None, why: str) -> None:
    path = tmp_path / "broken_robot.urdf"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ValueError, match=why) as info:
        robots.from_urdf(path)
    assert str(path) in str(info.value)
