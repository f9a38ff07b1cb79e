"""Computed torque with an identified model, directly and through an exported URDF.

Run:  python examples/computed_torque.py

It simulates the two-link arm (with joint friction) along an excitation, identifies the
rigid-body model by least squares, exports it as a URDF with physically consistent
inertial parameters (in a temporary folder), loads that URDF back as a robot, and drives
the true arm along a different trajectory under computed torque with (a) the true model,
(b) the identified model and (c) the exported URDF's robot. Each controller needs only
``inertia(q)``, ``bias(q, qd)`` and ``friction(qd)`` (``robodyn.dynamics``); each has its
friction fed forward at the reference velocity, so (b) and (c) differ only by the
identified parameters. It exits with status 1 if
(b) or (c) tracks more than twice as badly as (a), plus 0.01 degrees. A few seconds.
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

import robodyn as rd
from robodyn.export import export_urdf

robot = rd.robots.planar2(m1=1.3, m2=0.7, l1=0.9, lc1=0.4, lc2=0.35, I1=0.05, I2=0.02,
                          viscous=(0.3, 0.2), coulomb=(0.2, 0.1))
excitation = rd.CosineTrajectory(q_min=(-1.5, -2.0), q_max=(1.0, 2.0), omega=(1.3, 2.9), phi=(0.0, 0.5))
held_out = rd.CosineTrajectory(q_min=(-0.8, -1.2), q_max=(0.9, 1.3), omega=(1.1, 2.5), phi=(0.3, 1.0))

train = rd.simulate(robot, excitation, rd.SlidingMode(robot, switching="saturation", K=2.0, boundary=0.5), T=20.0)
model = rd.RigidBody(robot=robot, discretisation="zoh", armature=False).fit(train)  # the arm has no motors
print(f"identified {model.n_base_} base parameters (condition number {model.condition_number_:.3g})")

with tempfile.TemporaryDirectory() as folder:
    report = export_urdf(model, None, Path(folder) / "identified.urdf")
    print(report.summary())
    exported = report.load()  # from_urdf(..., motor_inertia=armature, friction=True)

T = 10.0
errors = {}
for label, controller_model in (("(a) true model", robot), ("(b) identified model", model),
                                ("(c) exported URDF", exported)):
    run = rd.simulate(robot, held_out, rd.ComputedTorque(controller_model), T=T, progress=False)
    e = np.rad2deg(np.abs(run.q - held_out.evaluate(run.t)[0]))
    errors[label] = e.max(axis=0)
    print(f"{label:22s} max tracking error per joint: " + "  ".join(f"{v:.5f}" for v in e.max(axis=0))
          + " deg; RMS " + "  ".join(f"{v:.5f}" for v in np.sqrt(np.mean(e**2, axis=0))) + " deg")

floor = errors["(a) true model"].max()
worst = max(errors["(b) identified model"].max(), errors["(c) exported URDF"].max())
ok = worst <= 2.0 * floor + 0.01
print("OK: the identified and exported models track as the true one does" if ok else
      f"FAILED: {worst:.4f} deg is more than twice the true model's {floor:.4f} deg + 0.01")
sys.exit(0 if ok else 1)
