"""The smooth Coulomb column (``coulomb_column="smooth"``): friction fc·tanh(q̇/v_s), none at rest.

A real log's joints stand still for seconds, and the velocity a logger records there is
noise: its sign flips sign(q̇)'s ±fc from sample to sample though the joint feels no
friction. Here the oracle is a planar arm whose friction is fv·q̇ + fc·tanh(q̇/v_s) exactly,
which moves, then stands still (the measured velocity there: noise of 1e-4 rad/s, well below
v_s = 0.01 rad/s), then moves again; the torque is the arm's own inverse dynamics plus that
friction, in closed form at every sample.

Units: q in rad, q̇ in rad/s, τ in N·m; fv in N·m·s/rad, fc in N·m.
"""

from __future__ import annotations

import numpy as np
import pytest

import robodyn as rd
from robodyn.data import Dataset
from robodyn.signals.friction import SMOOTH_VELOCITY, coulomb_law
from robodyn.models.rigid_body import RigidBody

FV, FC = np.array([0.4, 0.25]), np.array([0.8, 0.5])
TP = 1e-3


def _log(seed: int) -> Dataset:
    """6 s at 1 kHz: moving, slowing to rest over 0.5 s, 1.5 s at rest, moving again; q̇
    measured (with noise at rest). The motion runs on a clock s(t) whose rate r(t) falls
    from 1 to 0 and back by cosine ramps, so q, q̇ and q̈ stay continuous; q̇, q̈ are
    differences on a grid 10 times finer (errors ~1e-8 of the signals)."""
    rng = np.random.default_rng(seed)
    fine = np.arange(60000) * (TP / 10)
    r = np.ones_like(fine)
    down, up = (fine >= 1.5) & (fine < 2.0), (fine >= 3.5) & (fine < 4.0)
    r[down] = 0.5 * (1 + np.cos(np.pi * (fine[down] - 1.5) / 0.5))
    r[(fine >= 2.0) & (fine < 3.5)] = 0.0
    r[up] = 0.5 * (1 - np.cos(np.pi * (fine[up] - 3.5) / 0.5))
    s = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1])) * (TP / 10)])
    w = 2 * np.pi * np.array([0.9, 1.3]) * (1 + 0.1 * seed)
    q = np.column_stack([0.7 * np.sin(w[0] * s), 0.5 * np.sin(w[1] * s + 0.4)])
    qd = np.gradient(q, TP / 10, axis=0, edge_order=2)
    qdd = np.gradient(qd, TP / 10, axis=0, edge_order=2)
    q, qd, qdd, t, rest = q[::10], qd[::10], qdd[::10], fine[::10], (r == 0.0)[::10]
    arm = rd.robots.planar2()  # no friction of its own
    tau = arm.inverse_dynamics(q, qd, qdd) + FV * qd + FC * np.tanh(qd / SMOOTH_VELOCITY)
    measured = qd + np.where(rest[:, None], rng.normal(0.0, 1e-4, qd.shape), 0.0)
    return Dataset(t, q, tau, {}, measured)


@pytest.fixture(scope="module")
def logs():
    return _log(0), _log(1)


def _coulomb(model) -> np.ndarray:
    found = dict(zip(model.base_names_, model.base_parameters_))
    return np.array([found[f"joint{j + 1}.coulomb"] for j in range(2)])


def _held_out_error(model, data) -> np.ndarray:
    tau_hat, tau = model.predict_torque(data), model.torque_input(data)
    return 100 * np.linalg.norm(tau_hat - tau, axis=0) / np.linalg.norm(tau, axis=0)


def test_the_smooth_column_identifies_the_friction_a_joint_at_rest_does_not_feel(logs):
    train, held = logs
    smooth = RigidBody(robot="planar2", discretisation="zoh", coulomb_column="smooth").fit(train)
    sign = RigidBody(robot="planar2", discretisation="zoh", coulomb_column="sign").fit(train)
    # the law of the data: fc recovered to the discretisation's error (measured: 2.3 / 3.0 %;
    # "zoh" reads each torque sample as held over its period, and this torque is continuous:
    # "paper" gets 0.3 / 0.5 %), where sign(noise) at rest biases it (measured: 0.30 / 0.20
    # N·m for 0.8 / 0.5)
    np.testing.assert_allclose(_coulomb(smooth), FC, rtol=0.05)
    assert np.all(np.abs(_coulomb(sign) - FC) / FC > 5 * np.abs(_coulomb(smooth) - FC) / FC)
    assert np.all(_held_out_error(smooth, held) < 0.5 * _held_out_error(sign, held))


def test_the_models_friction_is_the_law_it_was_fitted_with(logs):
    model = RigidBody(robot="planar2", discretisation="zoh", coulomb_column="smooth").fit(logs[0])
    found = dict(zip(model.base_names_, model.base_parameters_))
    fv = np.array([found[f"joint{j + 1}.viscous"] for j in range(2)])
    qd = np.array([[0.0, 0.0], [0.005, -0.02], [1.0, -1.0]])
    expected = fv * qd + _coulomb(model) * np.tanh(qd / SMOOTH_VELOCITY)
    np.testing.assert_allclose(model.friction(qd), expected, rtol=1e-12, atol=1e-14)
    # bias and inverse_dynamics carry the same friction (what a controller or simulator uses):
    # at 1 mrad/s the Coriolis torque (∝ q̇²) is ~1e-6 N·m, the smooth friction 10 % of fc
    # (sign(q̇) would give all of it)
    q, slow = np.zeros((1, 2)), np.array([[1e-3, -1e-3]])
    expected = fv * slow + _coulomb(model) * np.tanh(slow / SMOOTH_VELOCITY)
    np.testing.assert_allclose(model.bias(q, slow) - model.bias(q, 0 * slow), expected, rtol=0, atol=1e-4)
    np.testing.assert_allclose(model.inverse_dynamics(q, slow, 0 * slow) - model.bias(q, 0 * slow), expected,
                               rtol=0, atol=1e-4)


def test_the_law_at_a_held_velocity():
    v = np.array([-1.0, -SMOOTH_VELOCITY, 0.0, 1e-5, 2 * SMOOTH_VELOCITY])
    c, off = coulomb_law(v, "smooth")
    np.testing.assert_allclose(c, np.tanh(v / SMOOTH_VELOCITY), rtol=0, atol=0)
    np.testing.assert_allclose(off, np.abs(c), rtol=0, atol=0)
    assert c[0] == pytest.approx(-1.0, abs=1e-12) and abs(c[3]) < 2e-3 and c[4] == pytest.approx(0.964, abs=1e-3)
    for column in ("sign", "window"):
        c, off = coulomb_law(v, column)
        np.testing.assert_array_equal(c, np.sign(v))
        np.testing.assert_array_equal(off, np.abs(np.sign(v)))


def test_the_exported_urdf_names_the_smooth_law(logs, tmp_path):
    from robodyn.export.urdf_export import export_urdf

    smooth = RigidBody(robot="planar2", discretisation="zoh", coulomb_column="smooth").fit(logs[0])
    report = export_urdf(smooth, None, tmp_path / "smooth.urdf")
    assert f"friction x tanh(qd / {SMOOTH_VELOCITY:g} rad/s)" in (tmp_path / "smooth.urdf").read_text()
    assert "a robot loaded from the URDF applies friction x sign(qd)" in report.summary()
    sign = RigidBody(robot="planar2", discretisation="zoh", coulomb_column="sign").fit(logs[0])
    report = export_urdf(sign, None, tmp_path / "sign.urdf")
    assert "tanh" not in (tmp_path / "sign.urdf").read_text() and "tanh" not in report.summary()


def test_a_measured_velocity_enters_the_columns_as_it_is():
    # "paper"'s own velocity is the backward difference, which the columns move to t(k) by
    # Tp/2 γ; a measured velocity is q̇(k) already and must not be moved
    from robodyn.signals.friction import coulomb_columns

    qd = np.array([[0.004, -0.02], [0.0, 0.01]])
    gamma = np.array([[10.0, -5.0], [3.0, 0.0]])
    measured, _ = coulomb_columns(qd, gamma, 1e-3, "paper", "smooth", measured=True)
    np.testing.assert_allclose(measured, np.tanh(qd / SMOOTH_VELOCITY), rtol=1e-15)
    backward, _ = coulomb_columns(qd, gamma, 1e-3, "paper", "smooth")
    np.testing.assert_allclose(backward, np.tanh((qd + 0.5e-3 * gamma) / SMOOTH_VELOCITY), rtol=1e-15)


def test_a_coulomb_column_or_an_acceleration_not_offered_is_one_line_naming_the_choices():
    from robodyn.errors import SettingsError
    from robodyn.signals.filtering import check_acceleration
    from robodyn.signals.friction import check_coulomb_column

    for check, bad, words in ((check_coulomb_column, "tanh", "coulomb_column must be one of ['sign', 'window', "
                                                             "'smooth'], got 'tanh'; fix:"),
                              (check_acceleration, "speed", "acceleration must be one of ['position', 'velocity']")):
        with pytest.raises(SettingsError) as caught:
            check(bad)
        assert words in str(caught.value) and "\n" not in str(caught.value)
    assert check_coulomb_column("smooth") == "smooth" and check_acceleration("velocity") == "velocity"
