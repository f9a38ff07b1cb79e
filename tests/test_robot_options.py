"""Robot options: locked joints, plant options URDFs lack, gains that scale with the robot,
the tracking check of ``simulate``, and the same from the command line.

Oracles: a URDF written with the locked joints as fixed joints at the locked positions (the
kinematics Pinocchio's parser merges, independent of ``buildReducedModel``); armature and
friction written out by hand; the scaling of M with the masses; hand-made datasets.

Units: SI and radians (prismatic positions in m); tracking errors in degrees.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd
from robodyn import robots
from robodyn.cli import main
from robodyn.control import SlidingMode, sliding_mode_gains
from robodyn.evaluation import oracle_robot
from robodyn.identification import FourierTrajectory, limits_from_robot, save_trajectory
from robodyn.simulation import simulate, tracking_error_deg
from robodyn.trajectories import CosineTrajectory

ARM_JOINTS = ["j1", "j2", "j3"]
ALL_JOINTS = ARM_JOINTS + ["finger_left", "finger_right"]
LIMITS = {"j1": (-2.5, 2.5), "j2": (-2.0, 2.0), "j3": (-2.5, 2.5),
          "finger_left": (0.0, 0.04), "finger_right": (0.002, 0.04)}


def _link(name: str, m: float, com: str, I: tuple[float, float, float]) -> str:
    return (f'  <link name="{name}"><inertial><origin xyz="{com}" rpy="0 0 0"/><mass value="{m}"/>'
            f'<inertia ixx="{I[0]}" ixy="0.001" ixz="0" iyy="{I[1]}" iyz="0" izz="{I[2]}"/></inertial>'
            '<visual><geometry><mesh filename="package://nowhere/link.stl"/></geometry></visual></link>')


def _joint(name, kind, parent, child, xyz, axis="0 0 1", rpy="0 0 0", extra=""):
    limit = "" if kind == "fixed" else (f'<limit lower="{LIMITS[name][0]}" upper="{LIMITS[name][1]}" '
                                       'effort="100" velocity="3"/>')
    return (f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}{extra}</joint>')


def gripper_arm_urdf(*, fixed: dict[str, float] | None = None, dynamics: str = "") -> str:
    """A 3-joint arm with a two-finger prismatic gripper; ``fixed`` writes the named joints
    as fixed joints at those positions (the oracle of locking)."""
    fixed = fixed or {}

    def joint(name, kind, parent, child, xyz, axis):
        if name not in fixed:
            return _joint(name, kind, parent, child, xyz, axis, extra=dynamics)
        value = fixed[name]
        if kind == "prismatic":  # shift the origin along the axis
            x, y, z = (float(v) for v in xyz.split())
            ax = np.array([float(v) for v in axis.split()])
            x, y, z = (float(v) for v in np.array([x, y, z]) + value * ax)
            return _joint(name, "fixed", parent, child, f"{x!r} {y!r} {z!r}")
        assert axis == "0 1 0"  # a rotation about y is the URDF pitch
        return _joint(name, "fixed", parent, child, xyz, rpy=f"0 {value!r} 0")

    parts = [
        '<?xml version="1.0"?>', '<robot name="gripper_arm">', '  <link name="base"/>',
        _link("link1", 4.0, "0 0 0.1", (0.05, 0.05, 0.02)),
        _link("link2", 3.0, "0.2 0 0", (0.01, 0.06, 0.06)),
        _link("link3", 2.0, "0.15 0 0.01", (0.005, 0.03, 0.03)),
        _link("palm", 0.5, "0.02 0 0", (0.001, 0.001, 0.001)),
        _link("finger_l", 0.1, "0.02 0 0", (1e-4, 1e-4, 1e-4)),
        _link("finger_r", 0.1, "0.02 0 0", (1e-4, 1e-4, 1e-4)),
        joint("j1", "revolute", "base", "link1", "0 0 0.3", "0 0 1"),
        joint("j2", "revolute", "link1", "link2", "0 0 0.2", "0 1 0"),
        joint("j3", "revolute", "link2", "link3", "0.4 0 0", "0 1 0"),
        _joint("palm_mount", "fixed", "link3", "palm", "0.3 0 0"),
        joint("finger_left", "prismatic", "palm", "finger_l", "0.05 0.01 0", "0 1 0"),
        joint("finger_right", "prismatic", "palm", "finger_r", "0.05 -0.01 0", "0 -1 0"),
        "</robot>",
    ]
    return "\n".join(parts) + "\n"


@pytest.fixture
def arm_file(tmp_path: Path) -> Path:
    path = tmp_path / "gripper_arm.urdf"
    path.write_text(gripper_arm_urdf())
    return path


def oracle(tmp_path: Path, fixed: dict[str, float]) -> robots.URDFRobot:
    path = tmp_path / f"oracle_{len(list(tmp_path.iterdir()))}.urdf"
    path.write_text(gripper_arm_urdf(fixed=fixed))
    return robots.from_urdf(path)


def states(n: int, N: int = 12, seed: int = 3):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.5, 1.5, (N, n)), rng.normal(size=(N, n)), rng.normal(0, 3, (N, n))


def rel(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


# ------------------------------------------------------------------------------ locking


def test_locked_fingers_give_the_fixed_joint_arm(arm_file, tmp_path):
    full = robots.from_urdf(arm_file)
    assert full.n == 5 and full.joint_names == ALL_JOINTS
    robot = robots.from_urdf(arm_file, joints=ARM_JOINTS, locked={"finger_left": 0.01})
    assert robot.n == 3 and robot.joint_names == ARM_JOINTS
    # finger_right is locked at 0 clipped into its limits [0.002, 0.04]
    assert robot.describe()["locked"] == {"finger_left": 0.01, "finger_right": 0.002}
    fixed = oracle(tmp_path, {"finger_left": 0.01, "finger_right": 0.002})
    assert fixed.n == 3
    q, qd, qdd = states(3)
    assert rel(robot.inertia(q), fixed.inertia(q)) < 1e-12
    assert rel(robot.gravity(q), fixed.gravity(q)) < 1e-12
    assert rel(robot.bias(q, qd), fixed.bias(q, qd)) < 1e-12
    assert rel(robot.inverse_dynamics(q, qd, qdd), fixed.inverse_dynamics(q, qd, qdd)) < 1e-12


def test_a_joint_locked_at_an_angle_changes_the_kinematics(arm_file, tmp_path):
    robot = robots.from_urdf(arm_file, joints=["j1", "j2"], locked={"j3": 0.7})
    assert robot.joint_names == ["j1", "j2"]
    fixed = oracle(tmp_path, {"j3": 0.7, "finger_left": 0.0, "finger_right": 0.002})
    q, qd, _ = states(2)
    assert rel(robot.inertia(q), fixed.inertia(q)) < 1e-12
    assert rel(robot.bias(q, qd), fixed.bias(q, qd)) < 1e-12
    straight = robots.from_urdf(arm_file, joints=["j1", "j2"], locked={"j3": 0.0})
    assert rel(straight.inertia(q), robot.inertia(q)) > 1e-2  # the locked angle matters
    # locking without naming kept joints keeps all the others, in the file's order
    same = robots.from_urdf(arm_file, locked={"j3": 0.7, "finger_left": 0.0, "finger_right": 0.002})
    np.testing.assert_array_equal(same.inertia(q), robot.inertia(q))


def test_kept_joints_keep_their_limits_for_excitation(arm_file):
    robot = robots.from_urdf(arm_file, joints=["j3", "j1"])  # any order: q follows the file
    assert robot.joint_names == ["j1", "j3"]
    limits = limits_from_robot(robot, qd_max=2.0, qdd_max=10.0)
    assert limits.q_min == (LIMITS["j1"][0], LIMITS["j3"][0]) and limits.q_max == (LIMITS["j1"][1], LIMITS["j3"][1])


@pytest.mark.parametrize("kwargs, words", [
    ({"joints": ["j1", "nope"]}, ["'nope'", *ALL_JOINTS]),
    ({"locked": {"finger": 0.01}}, ["'finger'", *ALL_JOINTS]),
    ({"joints": ["j1", "j1"]}, ["twice"]),
    ({"joints": ["j1"], "locked": {"j1": 0.0}}, ["both kept and locked"]),
    ({"locked": {"finger_left": 0.05}}, ["outside its limits", "0.04"]),
    ({"locked": {"j2": math.nan}}, ["outside its limits"]),
    ({"joints": []}, ["every joint would be locked"]),
])
def test_bad_names_and_positions_are_refused_in_one_line(arm_file, kwargs, words):
    with pytest.raises(robots.RobotError) as info:
        robots.from_urdf(arm_file, **kwargs)
    message = str(info.value)
    assert "\n" not in message and "; fix: " in message and str(arm_file) in message
    for word in words:
        assert word in message


def test_a_link_named_like_a_locked_joint_is_no_obstacle(tmp_path):
    # a URDF may call a link and a joint alike (the SO-100 names both "gripper")
    path = tmp_path / "clash.urdf"
    path.write_text(gripper_arm_urdf().replace('"finger_l"', '"finger_left"'))
    robot = robots.from_urdf(path, joints=ARM_JOINTS, locked={"finger_left": 0.01})
    fixed = oracle(tmp_path, {"finger_left": 0.01, "finger_right": 0.002})
    q, _, _ = states(3)
    assert rel(robot.inertia(q), fixed.inertia(q)) < 1e-12


# ------------------------------------------------------------------------------ plant options


def test_armature_adds_to_the_diagonal_and_friction_is_as_given(arm_file):
    bare = robots.from_urdf(arm_file, joints=ARM_JOINTS)
    armature, viscous, coulomb = np.array([0.3, 0.2, 0.1]), np.array([1.5, 0.7, 0.2]), 0.4
    robot = robots.from_urdf(arm_file, joints=ARM_JOINTS, motor_inertia=armature, viscous=viscous, coulomb=coulomb)
    q, qd, qdd = states(3)
    np.testing.assert_allclose(robot.inertia(q) - bare.inertia(q), np.broadcast_to(np.diag(armature), (12, 3, 3)),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(robot.friction(qd), viscous * qd + coulomb * np.sign(qd), rtol=1e-15)
    np.testing.assert_allclose(robot.forward_dynamics(q, qd, robot.inverse_dynamics(q, qd, qdd)), qdd,
                               rtol=1e-9, atol=1e-9)
    d = robot.describe()
    assert d["motor_inertia"] == armature.tolist() and d["viscous"] == viscous.tolist()
    assert d["coulomb"] == [0.4] * 3
    assert "viscous" not in bare.describe() and "locked" in bare.describe()


def test_given_friction_replaces_the_files_damping(tmp_path):
    path = tmp_path / "damped.urdf"
    path.write_text(gripper_arm_urdf(dynamics='<dynamics damping="0.3" friction="0.2"/>'))
    qd = np.array([0.5, -1.0, 2.0])
    from_file = robots.from_urdf(path, joints=ARM_JOINTS, friction=True)
    np.testing.assert_allclose(from_file.friction(qd), 0.3 * qd + 0.2 * np.sign(qd), rtol=1e-15)
    viscous_given = robots.from_urdf(path, joints=ARM_JOINTS, friction=True, viscous=[1.0, 2.0, 3.0])
    np.testing.assert_allclose(viscous_given.friction(qd), [1.0, 2.0, 3.0] * qd + 0.2 * np.sign(qd), rtol=1e-15)
    np.testing.assert_array_equal(robots.from_urdf(path, joints=ARM_JOINTS).friction(qd), 0.0)


@pytest.mark.parametrize("kwargs", [{"motor_inertia": [0.1, 0.2]}, {"viscous": -1.0}, {"coulomb": [0.1, "x", 0.2]},
                                    {"viscous": [[1.0, 2.0, 3.0]]}])
def test_plant_options_that_do_not_fit_are_refused(arm_file, kwargs):
    with pytest.raises(robots.RobotError, match="does not fit its 3 joints"):
        robots.from_urdf(arm_file, joints=ARM_JOINTS, **kwargs)


def test_the_datasets_meta_rebuilds_the_same_plant(arm_file):
    robot = robots.from_urdf(arm_file, joints=ARM_JOINTS, locked={"finger_left": 0.03}, motor_inertia=0.05,
                             viscous=[0.5, 0.4, 0.3], coulomb=[0.2, 0.1, 0.05])
    trajectory = CosineTrajectory(q_min=(-0.3, -0.2, 0.1), q_max=(0.3, 0.4, 0.6), omega=(1.0, 1.5, 2.0),
                                  phi=(0.0, 0.3, 0.6))
    data = simulate(robot, trajectory, SlidingMode(robot, switching="saturation"), T=0.2, progress=False)
    data.save(arm_file.parent / "data.npz")
    meta = rd.load_dataset(arm_file.parent / "data.npz").meta
    again, reason = oracle_robot(meta, base_dir=arm_file.parent)
    assert reason == "" and again.describe() == robot.describe()
    q, qd, _ = states(3)
    np.testing.assert_array_equal(again.inertia(q), robot.inertia(q))
    np.testing.assert_array_equal(again.friction(qd), robot.friction(qd))


# ------------------------------------------------------------------------------ gains


def heavy_arm_urdf(scale: float = 1.0) -> str:
    """A 6R arm with industrial-robot masses (30, 20, 12, 4, 3, 1 kg times ``scale``),
    complete inertials and limits; no armature."""
    joints = [("j1", "0 0 1", "0 0 0.4", 30.0, 0.3), ("j2", "0 1 0", "0 0 0.3", 20.0, 0.8),
              ("j3", "0 1 0", "0 0 0.8", 12.0, 0.7), ("j4", "0 0 1", "0 0 0.7", 4.0, 0.15),
              ("j5", "0 1 0", "0 0 0.15", 3.0, 0.1), ("j6", "0 0 1", "0 0 0.1", 1.0, 0.05)]
    limits_deg = [170, 120, 150, 180, 120, 180]
    out = ['<?xml version="1.0"?>', '<robot name="heavy6">', '  <link name="base"/>']
    parent = "base"
    for (name, axis, xyz, m, length), limit in zip(joints, limits_deg):
        m *= scale
        side, along = m * length**2 / 12 + 1e-3 * m, 2e-3 * m  # a rod along z, with some girth
        link = (f'  <link name="{name}_link"><inertial><origin xyz="0 0.02 {length / 2}" rpy="0 0 0"/>'
                f'<mass value="{m}"/><inertia ixx="{side}" ixy="0" ixz="0" iyy="{side}" iyz="0" izz="{along}"/>'
                '</inertial></link>')
        joint = (f'  <joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{name}_link"/>'
                 f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/><limit lower="{-math.radians(limit)!r}" '
                 f'upper="{math.radians(limit)!r}" effort="1000" velocity="3"/></joint>')
        out += [link, joint]
        parent = f"{name}_link"
    return "\n".join(out + ["</robot>"]) + "\n"


def test_the_puma_keeps_its_gains_and_other_six_joint_arms_do_not_get_them(tmp_path):
    for puma in (robots.puma560(), robots.puma560(motor_inertia=False, friction=True)):
        smc = SlidingMode(puma, switching="saturation")
        np.testing.assert_array_equal(smc.lam, [10.0] * 6)
        np.testing.assert_array_equal(smc.K, [4.0, 4.0, 2.0, 0.2, 0.2, 0.2])
        np.testing.assert_array_equal(smc.boundary, [0.05] * 6)
    path = tmp_path / "heavy6.urdf"
    path.write_text(heavy_arm_urdf())
    heavy = SlidingMode(robots.from_urdf(path))
    assert heavy.K[1] > 10 * 4.0 and heavy.K[5] < 0.2 / 10  # its own shoulder and wrist


def test_the_gains_follow_the_inertia(tmp_path):
    # one joint: M is a constant, the coupling ε is 1, so a = r Λ / Tp exactly
    single = tmp_path / "single.urdf"
    bar = _link("bar", 2.0, "0.3 0 0", (0.01, 0.02, 0.05))
    single.write_text(f'<?xml version="1.0"?><robot name="one"><link name="base"/>{bar}'
                      f'{_joint("j1", "revolute", "base", "bar", "0 0 0")}</robot>')
    robot = robots.from_urdf(single)
    lam, K, boundary = sliding_mode_gains(robot)
    a = math.radians(0.1) * 60.0 / 0.01
    M = 0.05 + 2.0 * 0.3**2
    np.testing.assert_allclose(robot.inertia([0.0]), [[M]], rtol=1e-14)
    np.testing.assert_allclose([lam[0], K[0], boundary[0]], [60.0, a * M, a / 4], rtol=1e-12)
    # ten times the masses and inertias: M and so K ten times, Λ and φ the same
    light, heavy = tmp_path / "light.urdf", tmp_path / "heavy.urdf"
    light.write_text(heavy_arm_urdf(1.0))
    heavy.write_text(heavy_arm_urdf(10.0))
    one, ten = sliding_mode_gains(robots.from_urdf(light)), sliding_mode_gains(robots.from_urdf(heavy))
    np.testing.assert_allclose(ten[1], 10 * one[1], rtol=1e-10)
    np.testing.assert_allclose(ten[2], one[2], rtol=1e-10)
    np.testing.assert_array_equal(ten[0], one[0])
    # a huge armature decouples the joints (ε → 1): K → a (armature + mean M_jj)
    geared = robots.from_urdf(light, motor_inertia=1e6)
    _, K_geared, _ = sliding_mode_gains(geared)
    lo, hi = np.array(geared.model.lowerPositionLimit), np.array(geared.model.upperPositionLimit)
    q = lo + (hi - lo) * np.random.default_rng(0).uniform(size=(64, 6))
    mean = np.einsum("kii->ki", geared.inertia(q)).mean(axis=0)
    np.testing.assert_allclose(K_geared, a * mean, rtol=1e-4)


def test_a_heavy_six_joint_arm_tracks_within_half_a_degree(tmp_path):
    path = tmp_path / "heavy6.urdf"
    path.write_text(heavy_arm_urdf())
    robot = robots.from_urdf(path)
    mid = 0.3
    reference = CosineTrajectory(q_min=(mid - 0.6,) * 6, q_max=(mid + 0.6,) * 6, omega=(1.0, 1.3, 1.6, 1.9, 2.2, 2.5),
                                 phi=tuple(np.arange(6) * 0.7))
    data = simulate(robot, reference, SlidingMode(robot, switching="saturation"), T=3.0, progress=False)
    assert tracking_error_deg(data, reference).max() < 0.5
    # the PUMA's fixed gains (the old default of every 6-joint robot) do not manage it
    old = SlidingMode(robot, switching="saturation", lam=10.0, K=[4.0, 4.0, 2.0, 0.2, 0.2, 0.2], boundary=0.05)
    assert tracking_error_deg(simulate(robot, reference, old, T=3.0, progress=False), reference).max() > 1.0


# ------------------------------------------------------------------------------ tracking error


def test_tracking_error_is_the_worst_offset_in_degrees():
    reference = CosineTrajectory(q_min=(0.0, -1.0), q_max=(1.0, 1.0), omega=(1.0, 2.0), phi=(0.0, 0.0))
    t = np.arange(50) * 0.01
    q = reference.evaluate(t)[0].copy()
    q[17, 0] += math.radians(0.3)
    q[30, 1] -= math.radians(1.25)
    data = rd.Dataset(t=t, q=q, tau=np.zeros_like(q))
    np.testing.assert_allclose(tracking_error_deg(data, reference), [0.3, 1.25], rtol=1e-9)
    np.testing.assert_allclose(tracking_error_deg(data, reference.evaluate(t)[0]), [0.3, 1.25], rtol=1e-9)
    with pytest.raises(ValueError, match="shape"):
        tracking_error_deg(data, q[:, :1])


def test_simulate_records_the_noise_free_tracking_error(planar):
    reference = CosineTrajectory(q_min=(-0.5, 0.2), q_max=(0.7, 1.4), omega=(1.3, 2.1), phi=(0.0, 0.5))
    controller = SlidingMode(planar, switching="saturation")
    clean = simulate(planar, reference, controller, T=1.0, progress=False)
    noisy = simulate(planar, reference, controller, T=1.0, progress=False,
                     measurement=rd.Measurement(noise_std=math.radians(2.0), seed=1))
    np.testing.assert_allclose(clean.meta["tracking_error_deg"], tracking_error_deg(clean, reference), rtol=1e-12)
    assert noisy.meta["tracking_error_deg"] == clean.meta["tracking_error_deg"]
    assert tracking_error_deg(noisy, reference).min() > 1.0 > max(clean.meta["tracking_error_deg"])


# ------------------------------------------------------------------------------ command line


def run(capsys, argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _fast_planar_trajectory(path: Path, speed: float) -> Path:
    trajectory = FourierTrajectory(period=1.0, q0=(0.3, 0.5), a=((speed, -speed), (speed / 2, speed / 2)),
                                   b=((0.0, speed / 2), (speed / 3, 0.0)))
    save_trajectory(trajectory, path)
    return path


def test_simulate_warns_once_when_the_robot_misses_its_reference(tmp_path, capsys):
    fast = _fast_planar_trajectory(tmp_path / "fast.json", 10.0)  # |q̈| up to 130 rad/s²
    code, out, err = run(capsys, ["simulate", "--robot", "planar2", "--trajectory", fast, "--controller", "smc-sat",
                                  "--out", tmp_path / "fast.npz"])
    assert code == 0 and "wrote" in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robodyn: warning: planar2 under smc-sat tracks its reference "
                                                   "only to ") and "(tolerance 0.5 deg); fix: " in lines[0]
    worst = max(rd.load_dataset(tmp_path / "fast.npz").meta["tracking_error_deg"])
    assert worst > 0.5 and f"only to {worst:.3g} deg on joint 2" in lines[0]
    gentle = _fast_planar_trajectory(tmp_path / "gentle.json", 2.0)
    code, out, err = run(capsys, ["simulate", "--robot", "planar2", "--trajectory", gentle, "--controller",
                                  "smc-sat", "--out", tmp_path / "gentle.npz"])
    assert code == 0 and err == ""


def test_the_robot_options_build_the_plant_from_the_command_line(arm_file, tmp_path, capsys):
    trajectory = tmp_path / "arm.json"
    code, _, err = run(capsys, ["excite", "--robot", arm_file, "--joints", "j1,j2,j3", "--lock", "finger_left=0.02",
                                  "--armature", "0.05", "--viscous", "0.3,0.2,0.1", "--coulomb", "0.1",
                                  "--starts", "1", "--harmonics", "2", "--time-budget", "5", "--qd-max", "1",
                                  "--qdd-max", "3", "--out", trajectory])
    assert code == 0, err
    described = json.loads(trajectory.read_text())["robot"]
    expected = robots.from_urdf(arm_file, joints=ARM_JOINTS, locked={"finger_left": 0.02}, motor_inertia=0.05,
                                viscous=[0.3, 0.2, 0.1], coulomb=0.1)
    assert described == expected.describe()
    out_file = tmp_path / "arm.npz"
    code, _, err = run(capsys, ["simulate", "--robot", arm_file, "--joints", "j1,j2,j3", "--lock", "finger_left=0.02",
                                  "--armature", "0.05", "--viscous", "0.3,0.2,0.1", "--coulomb", "0.1",
                                  "--trajectory", trajectory, "--duration", "1", "--controller", "smc-sat",
                                  "--out", out_file])
    assert code == 0, err
    assert rd.load_dataset(out_file).meta["robot"] == expected.describe()


@pytest.mark.parametrize("extra, words", [
    (["--joints", "j1,nope,j3"], ["has no joint 'nope'", *ALL_JOINTS]),
    (["--lock", "finger_left=0.5"], ["outside its limits"]),
    (["--armature", "0.1,0.2"], ["does not fit its 3 joints"]),
])
def test_bad_robot_options_exit_2_in_one_line_and_write_nothing(arm_file, tmp_path, capsys, extra, words):
    out_file = tmp_path / "never.npz"
    joints = [] if extra[0] == "--joints" else ["--joints", "j1,j2,j3"]
    code, out, err = run(capsys, ["simulate", "--robot", arm_file, *joints, *extra, "--preset", "paper-test",
                                  "--out", out_file])
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    for word in words:
        assert word in err
    assert not out_file.exists() and list(tmp_path.iterdir()) == [arm_file]


@pytest.mark.parametrize("argv, words", [
    (["--robot", "puma560", "--armature", "0.1"], ["takes no --armature", "own motor inertia"]),
    (["--robot", "puma560", "--joints", "joint1"], ["takes no --joints"]),
    (["--robot", "planar2", "--viscous", "0.1,0.2,0.3"], ["planar2 has 2 joints"]),
    (["--robot", "planar2", "--lock", "joint1"], ["name=value"]),
    (["--robot", "planar2", "--coulomb", "-1"], ["one number >= 0"]),
])
def test_options_a_robot_cannot_take_are_refused(tmp_path, capsys, argv, words):
    code, _, err = run(capsys, ["simulate", *argv, "--preset", "paper-test", "--out", tmp_path / "x.npz"])
    assert code == 2 and len(err.strip().splitlines()) == 1
    for word in words:
        assert word in err
    assert list(tmp_path.iterdir()) == []


def test_planar2_takes_friction_from_the_command_line(tmp_path, capsys):
    gentle = _fast_planar_trajectory(tmp_path / "gentle.json", 1.0)
    code, _, err = run(capsys, ["simulate", "--robot", "planar2", "--viscous", "0.4", "--coulomb", "0.1,0.2",
                                  "--trajectory", gentle, "--controller", "smc-sat", "--out", tmp_path / "f.npz"])
    assert code == 0, err
    described = rd.load_dataset(tmp_path / "f.npz").meta["robot"]
    assert described["viscous"] == [0.4, 0.4] and described["coulomb"] == [0.1, 0.2]


def test_repr_of_a_urdf_robot_with_given_friction_does_not_say_it_has_none(tmp_path):
    from robodyn.robots.urdf import to_urdf

    path = tmp_path / "arm.urdf"
    path.write_text(to_urdf(rd.robots.puma560(motor_inertia=False)))
    text = repr(rd.robots.from_urdf(path, viscous=0.5, coulomb=0.2))
    assert " friction=False" not in text and "viscous=[0.5, 0.5," in text and "coulomb=[0.2, 0.2," in text
    assert "urdf_dynamics_friction=False" in text  # the file's <dynamics> flag, named as such
