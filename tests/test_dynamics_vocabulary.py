"""One dynamics vocabulary for every robot and every model kind (robodyn.dynamics):
``inverse_dynamics = M qdd + bias``, ``friction`` the torque friction adds (F q̇ ≥ 0), and
computed torque built from those words only.

Units: q in rad, q̇ in rad/s, q̈ in rad/s², τ in N·m.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from planar_episodes import episodes

import robodyn as rd
from robodyn import robots
from robodyn.control import ComputedTorque
from robodyn.models import MODEL_KINDS

FRICTION = dict(viscous=(0.6, 0.3), coulomb=(0.9, 0.4))
#: the settings that make each kind cheap to build: no epochs (the weights are its
#: initial ones, which have every term, friction included), or the least squares.
CHEAP = {"NIIM": dict(epochs=0), "IIM": dict(epochs=0), "PDNIIM": dict(epochs=0),
         "PDIIM": dict(epochs=0), "Lagrangian": dict(epochs=0, friction_law="viscous+coulomb"),
         "RigidBody": dict(robot="planar2", discretisation="zoh", coulomb_column="sign"),
         "Hybrid": dict(rigid_body=rd.RigidBody(robot="planar2", discretisation="zoh", coulomb_column="sign"),
                        epochs=2)}


@pytest.fixture(scope="module")
def arm():
    return robots.planar2(**FRICTION)


@pytest.fixture(scope="module")
def data(arm):
    return episodes(arm, 1, 3, T=1.0)[0]


@pytest.fixture(scope="module", params=sorted(MODEL_KINDS))
def model(request, data):
    assert set(CHEAP) == set(MODEL_KINDS)  # a new kind joins this test
    return MODEL_KINDS[request.param](**CHEAP[request.param]).fit(data)


def states(n, count=7, seed=11):
    rng = np.random.default_rng(seed)
    q, qd, qdd = (rng.uniform(-1.0, 1.0, (count, n)) * s for s in (1.0, 2.0, 6.0))
    qd[0] = 0.0  # at rest: no Coulomb torque
    return q, qd, qdd


def scale(a):
    return max(1.0, float(np.abs(a).max()))


def test_inverse_dynamics_is_inertia_times_acceleration_plus_bias(model):
    q, qd, qdd = states(model.n_)
    tau = model.inverse_dynamics(q, qd, qdd)
    expected = np.einsum("kij,kj->ki", model.inertia(q), qdd) + model.bias(q, qd)
    np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-10 * scale(expected))
    np.testing.assert_allclose(model.inverse_dynamics(q[3], qd[3], qdd[3]), tau[3], rtol=1e-10,
                               atol=1e-10 * scale(expected))
    np.testing.assert_allclose(model.inverse_dynamics(q, qd, np.zeros_like(q)), model.bias(q, qd), rtol=1e-12,
                               atol=1e-12 * scale(expected))


def test_friction_opposes_motion_and_vanishes_at_rest(model):
    _, qd, _ = states(model.n_)
    F = model.friction(qd)
    assert F.shape == qd.shape and model.friction(qd[1]).shape == (model.n_,)
    assert np.all(F * qd >= 0)
    np.testing.assert_array_equal(F[0], 0.0)
    if model.kind in ("Lagrangian", "RigidBody"):  # kinds with a friction term of their own
        assert np.abs(F[1:]).min() > 1e-3


def test_computed_torque_on_the_reference_at_rest_is_the_models_own_torque(model):
    """Zero tracking error and q̈_d = 0: τ = inverse_dynamics(q, q̇, 0), friction counted once."""
    q, qd, _ = states(model.n_)
    controller = ComputedTorque(model)
    for k in range(len(q)):
        tau = controller.torque(0.0, q[k], qd[k], q[k], qd[k], np.zeros(model.n_))
        expected = model.inverse_dynamics(q[k], qd[k], np.zeros(model.n_))
        np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-10 * scale(expected))


def test_computed_torque_feeds_friction_forward_at_the_reference_velocity(model):
    q, qd, _ = states(model.n_)
    qd_d = -0.5 * qd + 0.3
    controller = ComputedTorque(model)
    tau = controller.torque(0.0, q[2], qd[2], q[2], qd_d[2], np.zeros(model.n_))
    kd = 2.0 * controller.zeta * controller.omega_n
    expected = (model.inertia(q[2]) @ (-kd * (qd[2] - qd_d[2])) + model.bias(q[2], qd[2])
                - model.friction(qd[2]) + model.friction(qd_d[2]))
    np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-10 * scale(expected))


@pytest.mark.parametrize("make", [
    lambda: robots.planar2(**FRICTION),
    lambda: robots.puma560(friction=True),
    lambda: robots.puma560(motor_inertia=False),
], ids=["planar2-friction", "puma560-friction", "puma560-rigid"])
def test_a_robots_inverse_dynamics_is_pinocchios_rnea_plus_its_friction(make):
    robot = make()
    pin_model = robot.model if hasattr(robot, "model") else robot.pinocchio_model()
    data = pin_model.createData()
    q, qd, qdd = states(robot.n, seed=5)
    tau = robot.inverse_dynamics(q, qd, qdd)
    F = robot.friction(qd)
    for k in range(len(q)):
        rnea = pin.rnea(pin_model, data, q[k], qd[k], qdd[k])
        np.testing.assert_allclose(tau[k], rnea + F[k], rtol=1e-10, atol=1e-10 * scale(rnea))
        np.testing.assert_allclose(robot.bias(q[k], qd[k]), pin.rnea(pin_model, data, q[k], qd[k], 0 * q[k]) + F[k],
                                   rtol=1e-10, atol=1e-10 * scale(rnea))
    np.testing.assert_allclose(tau, np.einsum("kij,kj->ki", robot.inertia(q), qdd) + robot.bias(q, qd),
                               rtol=1e-10, atol=1e-10 * scale(tau))
    assert np.all(F * qd >= 0)
    np.testing.assert_array_equal(F[0], 0.0)


def test_a_robots_friction_is_the_torque_it_adds_by_hand():
    robot = robots.planar2(viscous=(0.5, 0.2), coulomb=(0.3, 0.1))
    np.testing.assert_allclose(robot.friction([2.0, -1.0]), [0.5 * 2.0 + 0.3, -0.2 - 0.1], rtol=1e-15)
    q, qd = np.array([0.4, -0.3]), np.array([2.0, -1.0])
    np.testing.assert_allclose(robot.bias(q, qd) - robots.planar2().bias(q, qd), [1.3, -0.3], rtol=1e-13)


def test_the_paper_models_bias_is_their_discrete_form_at_the_backward_difference(data):
    """NIIM/IIM keep their meaning: bias(q, q̇) = H_NN(q, q − Tp q̇) (IIM: −M̄⁻¹ P_NN)."""
    q, qd, _ = states(2)
    niim = rd.NIIM(epochs=0).fit(data)
    np.testing.assert_allclose(niim.bias(q, qd), niim.discrete_bias(q, q - niim.Tp_ * qd), rtol=1e-12)
    iim = rd.IIM(epochs=0).fit(data)
    expected = -np.einsum("kij,kj->ki", iim.inertia(q), iim.discrete_bias(q, q - iim.Tp_ * qd))
    np.testing.assert_allclose(iim.bias(q, qd), expected, rtol=1e-10, atol=1e-12)
