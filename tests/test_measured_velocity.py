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
from robodyn.errors import SettingsError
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


def _encoder_log(seed: int, counts: int = 2**12) -> tuple[Dataset, np.ndarray]:
    """The planar arm along a smooth motion at 1 kHz, its q read by an encoder of ``counts``
    per turn, its velocity measured exactly; and the exact torque (N·m)."""
    robot = rd.robots.planar2(**PLANAR_PARAMS)
    t = np.arange(4000) * 1e-3
    w = 2 * np.pi * np.array([0.6, 0.9]) * (1 + 0.1 * seed)
    q = np.column_stack([0.8 * np.sin(w[0] * t), 0.6 * np.sin(w[1] * t + 0.3)])
    qd = np.column_stack([0.8 * w[0] * np.cos(w[0] * t), 0.6 * w[1] * np.cos(w[1] * t + 0.3)])
    qdd = np.column_stack([-0.8 * w[0] ** 2 * np.sin(w[0] * t), -0.6 * w[1] ** 2 * np.sin(w[1] * t + 0.3)])
    tau = robot.inverse_dynamics(q, qd, qdd)
    step = 2 * np.pi / counts
    return Dataset(t, np.round(q / step) * step, tau, {}, qd), tau


def test_the_acceleration_from_a_measured_velocity_is_its_central_difference():
    from robodyn.signals.filtering import filtered_signals

    data, _ = _encoder_log(0)
    _, _, gamma, _ = filtered_signals(data, None, "zoh", measured_velocity=True, acceleration="velocity")
    np.testing.assert_allclose(gamma, (data.qd[2:] - data.qd[:-2]) / (2 * data.Tp), rtol=1e-15)
    _, _, from_q, _ = filtered_signals(data, None, "zoh", measured_velocity=True)
    np.testing.assert_allclose(from_q, data.gamma(), rtol=1e-15)  # the default stays the positions'
    with pytest.raises(SettingsError, match="acceleration must be one of"):
        filtered_signals(data, None, "zoh", measured_velocity=True, acceleration="speed")


def test_a_velocity_sensor_beats_an_encoders_second_difference():
    # a 12-bit encoder at 1 kHz: its second difference is noise of (2π/4096)/Tp² ≈ 1500 rad/s²
    # against accelerations of a few rad/s², where the measured velocity, differenced once, is
    # exact to O(Tp²); both through the same 10 Hz filter (measured: the true torque's error
    # 2.3 / 1.1 % from the positions, 0.10 / 0.07 % from the velocity)
    from robodyn.signals.filtering import FilterSettings

    train, _ = _encoder_log(0)
    held, exact = _encoder_log(1)
    errors = {}
    for source in ("position", "velocity"):
        model = RigidBody(robot=rd.robots.planar2(**PLANAR_PARAMS), discretisation="zoh", viscous=False, coulomb=False,
                          filter=FilterSettings("butterworth"), acceleration=source).fit(train)
        tau_hat = model.predict_torque(held)
        truth = exact[1:-1]
        errors[source] = 100 * np.linalg.norm(tau_hat - truth, axis=0) / np.linalg.norm(truth, axis=0)
    assert np.all(errors["velocity"] < 0.2 * errors["position"]), errors


def test_auto_takes_the_acceleration_from_whichever_source_predicts_the_datas_last_part_better(tmp_path):
    # the encoder log above: its velocity sensor wins; the same log with a velocity sensor that
    # reads 40 % high and late (a bad one): the positions win; without a velocity: positions, no trial fits
    from robodyn.signals.filtering import FilterSettings

    train, _ = _encoder_log(0)
    settings = dict(robot=rd.robots.planar2(**PLANAR_PARAMS), discretisation="zoh", viscous=False, coulomb=False,
                    filter=FilterSettings("butterworth"))
    auto = RigidBody(acceleration="auto", **settings).fit(train)
    assert auto.acceleration_ == "velocity" and set(auto.acceleration_scores_) == {"position", "velocity"}
    assert auto.acceleration_scores_["velocity"] < auto.acceleration_scores_["position"]
    chosen = RigidBody(acceleration="velocity", **settings).fit(train)
    np.testing.assert_array_equal(auto.base_parameters_, chosen.base_parameters_)  # refitted on all of it
    bad = Dataset(train.t, train.q, train.tau, train.meta, 1.4 * np.roll(train.qd, 30, axis=0))
    assert RigidBody(acceleration="auto", **settings).fit(bad).acceleration_ == "position"
    none = Dataset(train.t, train.q, train.tau, train.meta)
    plain = RigidBody(acceleration="auto", **settings).fit(none)
    assert plain.acceleration_ == "position" and plain.acceleration_scores_ == {}
    np.testing.assert_array_equal(plain.base_parameters_,
                                  RigidBody(acceleration="position", **settings).fit(none).base_parameters_)
    # the file keeps the source used; the setting stays "auto"
    auto.save(tmp_path / "auto.npz")
    again = rd.load_model(tmp_path / "auto.npz")
    assert (again.acceleration, again.acceleration_) == ("auto", "velocity")
    np.testing.assert_allclose(again.predict_torque(train), auto.predict_torque(train), rtol=1e-12, atol=1e-12)
    with pytest.raises(SettingsError, match="acceleration must be one of"):
        RigidBody(acceleration="sometimes", **settings).fit(train)


def _lagging(data: Dataset, lag: int) -> Dataset:
    """``data`` with a velocity sensor that reports each velocity ``lag`` samples late."""
    late = np.vstack([np.repeat(data.qd[:1], lag, axis=0), data.qd[:-lag]])
    return Dataset(data.t, data.q, data.tau, data.meta, late)


def test_a_velocity_that_is_the_positions_derivative_agrees_and_a_late_one_does_not():
    from robodyn.signals.velocity import MAX_DISAGREEMENT, velocity_agrees, velocity_disagreement

    data, _ = _encoder_log(0)
    share, lag = velocity_disagreement([data])
    assert np.all(share < 0.2 * MAX_DISAGREEMENT) and np.all(lag == 0) and velocity_agrees(share)
    # 150 ms late at 0.6-0.9 Hz: off by 2 sin(π f d) ≈ 0.56-0.81 of the velocity, and the lag is named
    share, lag = velocity_disagreement([_lagging(data, 150)])
    assert np.all(share > 0.5) and not velocity_agrees(share)
    np.testing.assert_allclose(lag, 0.150, atol=2e-3)
    # a joint that never moves is not compared (nothing contradicts its velocity)
    still = Dataset(data.t, np.column_stack([data.q[:, 0], np.zeros(data.N)]), data.tau, {},
                    np.column_stack([data.qd[:, 0], np.zeros(data.N)]))
    share, _ = velocity_disagreement([still])
    assert np.isfinite(share[0]) and np.isnan(share[1]) and velocity_agrees(share)


def test_auto_uses_a_measured_velocity_only_where_it_is_the_positions_derivative(tmp_path):
    from robodyn.signals.filtering import FilterSettings

    data, _ = _encoder_log(0)
    settings = dict(robot=rd.robots.planar2(**PLANAR_PARAMS), discretisation="zoh", viscous=False, coulomb=False,
                    filter=FilterSettings("butterworth"))
    good = RigidBody(velocity="auto", **settings).fit(data)
    assert good.velocity_ == "measured" and max(good.velocity_check_["disagreement"]) < 0.01
    np.testing.assert_array_equal(good.base_parameters_, RigidBody(**settings).fit(data).base_parameters_)
    late = _lagging(data, 150)
    model = RigidBody(velocity="auto", **settings).fit(late)
    assert model.velocity_ == "positions"
    without = Dataset(late.t, late.q, late.tau, late.meta)
    plain = RigidBody(**settings).fit(without)  # the fit that never saw the velocity
    np.testing.assert_array_equal(model.base_parameters_, plain.base_parameters_)
    np.testing.assert_array_equal(model.predict_torque(late), plain.predict_torque(without))
    used = RigidBody(velocity="measured", **settings).fit(late)  # the late velocity, used: worse
    exact = late.tau[1:-1]
    errors = [np.linalg.norm(m.predict_torque(late) - exact) for m in (model, used)]
    assert errors[0] < 0.5 * errors[1], errors
    model.save(tmp_path / "m.npz")
    assert rd.load_model(tmp_path / "m.npz").velocity_ == "positions"
    with pytest.raises(SettingsError, match="velocity must be one of"):
        RigidBody(velocity="sensor", **settings).fit(data)
