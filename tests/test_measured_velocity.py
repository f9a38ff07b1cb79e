"""The rigid-body model takes a measured velocity (``Dataset.qd``) for q̇ and the friction columns.

Units: SI and radians; friction coefficients in N·m·s/rad (viscous) and N·m (Coulomb);
torque errors 100·‖τ̂ − τ‖/‖τ‖ per joint, %.

Measured (PUMA 560 with armature, viscous and asymmetric Coulomb friction under computed
torque, 20 s at 100 Hz, noise-free, "zoh", window Coulomb column, its URDF's kinematics only):
relative error of the identified viscous coefficients 3.6 / 0.25 / 1.8 / 2.3 / 12 / 4.1 %
from the differenced q̇, 0.47 / 0.01 / 0.28 / 1.9 / 6.3 / 2.0 % from the measured one; of the
Coulomb coefficients 0.72 / 0.42 / 0.72 / 0.58 / 0.99 / 1.4 % and 0.06 / 0.09 / 0.18 / 0.44 /
0.18 / 0.47 %.
"""

from __future__ import annotations

import numpy as np
import pytest

import robodyn as rd
from conftest import PLANAR_PARAMS
from robodyn.control import ComputedTorque
from robodyn.data import Dataset
from robodyn.identification import paper_box
from robodyn.models.rigid_body import RigidBody
from test_rigid_body import PLANAR_BOX, random_fourier, smooth


class Recording:
    """A controller that keeps the true velocity it is given at each sample: a noise-free
    velocity sensor."""

    def __init__(self, inner) -> None:
        self.inner, self.qd = inner, []

    def torque(self, t, q, qd, *reference):
        self.qd.append(np.array(qd, dtype=float))
        return self.inner.torque(t, q, qd, *reference)

    def describe(self):
        return self.inner.describe()


def with_velocity(robot, controller, trajectory, T: float) -> tuple[Dataset, Dataset]:
    """The simulated log without and with its noise-free measured velocity."""
    recording = Recording(controller)
    data = rd.simulate(robot, trajectory, recording, T=T, progress=False)
    return data, Dataset(data.t, data.q, data.tau, data.meta, np.array(recording.qd))


def test_a_measured_velocity_equal_to_the_difference_gives_the_same_fit():
    robot = rd.robots.planar2(**PLANAR_PARAMS, viscous=(0.3, 0.2), coulomb=(0.5, 0.25))
    data = rd.simulate(robot, random_fourier(PLANAR_BOX, 1), smooth(robot), T=5)
    backward = np.vstack([np.zeros((1, 2)), np.diff(data.q, axis=0) / data.Tp])  # "paper"'s q̇(k)
    same = Dataset(data.t, data.q, data.tau, data.meta, backward)
    a, b = (RigidBody(robot=robot, discretisation="paper").fit(d) for d in (data, same))
    np.testing.assert_allclose(b.base_parameters_, a.base_parameters_, rtol=1e-9, atol=1e-12)
    # and a velocity that is not the difference changes the fit: it is used, not carried along
    other = Dataset(data.t, data.q, data.tau, data.meta, 1.1 * backward)
    assert not np.allclose(RigidBody(robot=robot, discretisation="paper").fit(other).base_parameters_,
                           a.base_parameters_, rtol=1e-3)


@pytest.fixture(scope="module")
def friction_log(tmp_path_factory):
    plant = rd.robots.puma560(friction=True)
    folder = tmp_path_factory.mktemp("puma")
    rd.robots.urdf.to_urdf(rd.robots.puma560(), folder / "puma560.urdf")
    kinematics = rd.robots.from_urdf(folder / "puma560.urdf")  # no armature, no friction
    return plant, kinematics, with_velocity(plant, ComputedTorque(plant), random_fourier(paper_box(), 1), T=20)


def test_friction_is_identified_better_from_the_measured_velocity(friction_log):
    plant, kinematics, (differenced, measured) = friction_log
    true = {"viscous": plant._viscous, "coulomb": 0.5 * (plant._coulomb_pos - plant._coulomb_neg)}
    errors = {}
    for label, data in (("differenced", differenced), ("measured", measured)):
        # least squares alone (consistent=False): the URDF carries no friction, and its prior
        # would pull both fits' friction toward zero; this test is about the velocity signal
        model = RigidBody(robot=kinematics, discretisation="zoh", coulomb_column="window",
                          coulomb_offset=True, consistent=False).fit(data)
        found = dict(zip(model.base_names_, model.base_parameters_))
        errors[label] = {key: np.abs(np.array([found[f"joint{j + 1}.{key}"] for j in range(6)]) - value) / value
                         for key, value in true.items()}
    for key in true:  # every coefficient of every joint is nearer the plant's
        assert np.all(errors["measured"][key] < errors["differenced"][key]), (key, errors)
