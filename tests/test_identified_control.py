"""An identified rigid-body model inside computed torque: its friction is fed forward at the
reference velocity, as the true robot's is, not switched by the measured velocity."""

from __future__ import annotations

import numpy as np

import robodyn as rd
from robodyn.identification import FourierTrajectory
from robodyn.models.rigid_body import RigidBody


def assert_the_export_has_the_models_dynamics(report, model, q: np.ndarray) -> None:
    """M(q) and G(q) of the exported URDF equal the model's to the export's own mismatch.

    The identified set need not be physically consistent (the data are simulated, not in the
    model's discrete terms): the export then moves to the nearest consistent set and reports
    the relative torque mismatch that costs, `base_residual` (~4e-6 here). The comparison is
    norm-wise over the states (an entry near zero, e.g. the gravity of a vertical axis, has
    no relative error of its own); ×10 because the mismatch is measured at the export's own
    states, and 1e-9 for the rounding of a consistent set (mismatch 0). Measured: 7e-7 for
    M and 8e-7 for G against a bound of 4e-5 (locked fingers).
    """
    exported = report.load()
    bound = 10 * report.base_residual + 1e-9
    for ours, theirs in ((exported.inertia(q), model.inertia(q)),
                         (exported.gravity(q), model.bias(q, np.zeros_like(q)))):
        assert np.linalg.norm(ours - theirs) <= bound * np.linalg.norm(theirs)


# The excitations below run SLSQP to its own stopping test (time_budget=None; ~1.5 s of CPU):
# a wall-clock budget would stop it at another iteration on a loaded machine, and the fit,
# the export and its mismatch would then change with the load.


def test_identified_friction_and_computed_torque_match_the_true_robot():
    robot = rd.robots.planar2(viscous=(0.8, 0.5), coulomb=(1.5, 0.7))
    reference = FourierTrajectory.from_coefficients(
        4.0, [0.1, -0.2], np.array([[0.6, 0.4], [0.2, -0.5], [0.3, 0.2], [-0.1, 0.3]]))
    data = rd.simulate(robot, reference, rd.ComputedTorque(robot), T=8.0, progress=False)
    model = RigidBody(robot="planar2", discretisation="zoh", armature=False, coulomb_column="window").fit(data)
    qd = np.array([[0.4, -0.7], [-1.2, 0.3]])
    np.testing.assert_allclose(model.friction(qd), robot.friction(qd), rtol=0.02, atol=0.02)
    errors = {}
    for label, controller_model in (("true", robot), ("identified", model)):
        run = rd.simulate(robot, reference, rd.ComputedTorque(controller_model), T=4.0, progress=False)
        errors[label] = np.abs(run.q - reference.evaluate(run.t)[0]).max()
    # fed forward at the measured velocity instead, the Coulomb term chatters: 0.67° here
    assert errors["identified"] <= 2 * errors["true"] + np.deg2rad(0.01), errors


def test_export_reads_the_robots_joints_not_those_of_a_transmission(tmp_path):
    """ROS URDFs (a UR5's, say) name every joint again inside <transmission> elements."""
    from robodyn.export import export_urdf
    from robodyn.robots.urdf import to_urdf

    text = to_urdf(rd.robots.puma560(motor_inertia=False))
    joints = [line.split('"')[1] for line in text.splitlines() if "<joint name=" in line]
    block = "".join(f'<transmission name="t{i}"><type>x</type><joint name="{name}">'
                    f"<hardwareInterface>h</hardwareInterface></joint></transmission>"
                    for i, name in enumerate(joints))
    (tmp_path / "arm.urdf").write_text(text.replace("</robot>", block + "</robot>"))
    robot = rd.robots.from_urdf(tmp_path / "arm.urdf")
    from robodyn.identification import optimise_excitation, paper_box

    reference, _ = optimise_excitation(robot, paper_box(), harmonics=3, period=4.0, starts=1, time_budget=None)
    data = rd.simulate(robot, reference, rd.ComputedTorque(robot), T=4.0, progress=False)
    model = RigidBody(robot=robot, discretisation="zoh", armature=False).fit(data)
    report = export_urdf(model, tmp_path / "arm.urdf", tmp_path / "out.urdf")
    assert report.base_residual < 1e-4
    assert_the_export_has_the_models_dynamics(report, model, data.q[::50])


def test_export_of_a_robot_with_locked_fingers(tmp_path):
    """Fingers locked: their links ride in the last body, and the exported file, read with
    the same joints kept, has the identified model's inertia."""
    from test_robot_options import ARM_JOINTS, gripper_arm_urdf

    from robodyn.export import export_urdf
    from robodyn.identification import optimise_excitation
    from robodyn.identification.fourier import limits_from_robot

    (tmp_path / "arm.urdf").write_text(gripper_arm_urdf())
    robot = rd.robots.from_urdf(tmp_path / "arm.urdf", joints=ARM_JOINTS, locked={"finger_left": 0.01})
    limits = limits_from_robot(robot, qd_max=2.0, qdd_max=10.0)
    reference, _ = optimise_excitation(robot, limits, harmonics=3, period=4.0, starts=1, time_budget=None)
    data = rd.simulate(robot, reference, rd.ComputedTorque(robot), T=4.0, progress=False)
    model = RigidBody(robot=robot, discretisation="zoh", armature=False).fit(data)
    report = export_urdf(model, tmp_path / "arm.urdf", tmp_path / "out.urdf")
    exported = report.load()
    assert exported.n == 3 and report.joints == tuple(ARM_JOINTS)
    assert_the_export_has_the_models_dynamics(report, model, data.q[::40])
