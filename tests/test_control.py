"""Tests of robodyn.control: sliding mode (Slotine–Li) and computed torque.

Units: q in rad, q̇ in rad/s, q̈ in rad/s², τ in N·m; Λ in 1/s, K in N·m, φ in rad/s.

The expected torques are computed by hand from the closed-form M, C, G of the planar arm
(``conftest.planar_M_C_G``), not from the controller's own arithmetic.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import PLANAR_PARAMS, planar_M_C_G

from robodyn import paper, robots
from robodyn.control import CONTROLLERS, ComputedTorque, SlidingMode, controller_from_name

# One state of the planar arm with tracking error in position and velocity (all rad, rad/s).
Q = np.array([0.3, -0.7])
QD = np.array([0.5, 1.1])
Q_D = np.array([0.25, -0.6])
QD_D = np.array([0.4, 1.3])
QDD_D = np.array([-0.8, 2.0])
LAM = np.array([3.0, 5.0])
K = np.array([2.0, 0.7])


def slotine_li_by_hand(q, qd, q_d, qd_d, qdd_d, lam, K, sw):
    """τ = M q̈_r + C(q, q̇) q̇_r + G − K sw(s), with the formulas of the paper trail."""
    M, C, G = planar_M_C_G(q, qd)
    e, e_dot = q - q_d, qd - qd_d
    s = e_dot + lam * e
    qd_r = qd_d - lam * e
    qdd_r = qdd_d - lam * e_dot
    return M @ qdd_r + C @ qd_r + G - K * sw(s), s


def test_sliding_mode_sign_matches_hand_computation(planar):
    smc = SlidingMode(planar, switching="sign", lam=LAM, K=K)
    expected, s = slotine_li_by_hand(Q, QD, Q_D, QD_D, QDD_D, LAM, K, np.sign)
    assert np.all(s != 0)
    got = smc.torque(0.0, Q, QD, Q_D, QD_D, QDD_D)
    assert got.shape == (2,)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-13)
    # C multiplies q̇_r, not q̇ (the Slotine–Li form): using the bias C q̇ instead moves τ.
    M, C, G = planar_M_C_G(Q, QD)
    wrong = M @ (QDD_D - LAM * (QD - QD_D)) + C @ QD + G - K * np.sign(s)
    assert np.abs(wrong - got).max() > 1e-2


def test_sliding_mode_saturation_matches_hand_computation(planar):
    phi = np.array([0.1, 10.0])  # joint 2 inside its boundary layer, joint 1 outside
    smc = SlidingMode(planar, switching="saturation", lam=LAM, K=K, boundary=phi)
    expected, s = slotine_li_by_hand(
        Q, QD, Q_D, QD_D, QDD_D, LAM, K, lambda s: np.clip(s / phi, -1.0, 1.0)
    )
    assert abs(s[0]) > phi[0] and abs(s[1]) < phi[1]
    np.testing.assert_allclose(smc.torque(0.0, Q, QD, Q_D, QD_D, QDD_D), expected, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("switching", ["sign", "saturation"])
def test_switching_term_sign_versus_saturation(planar, switching):
    """The switching term alone: equivalent control (K = 0) minus the controller's τ = K sw(s)."""
    phi = 0.05
    gain = np.array([3.0, 1.5])
    smc = SlidingMode(planar, switching=switching, lam=LAM, K=gain, boundary=phi)
    equivalent = SlidingMode(planar, switching=switching, lam=LAM, K=0.0, boundary=phi)
    # s = ė (e = 0): joint 1 inside the layer (|s| < φ), joint 2 far outside; then flipped.
    for s in (np.array([0.02, -0.3]), np.array([-0.03, 0.7]), np.array([0.0, 0.0])):
        qd = QD_D + s
        term = equivalent.torque(0.0, Q_D, qd, Q_D, QD_D, QDD_D) - smc.torque(0.0, Q_D, qd, Q_D, QD_D, QDD_D)
        if switching == "sign":
            expected = gain * np.sign(s)  # ±K whatever |s|
        else:
            expected = gain * np.where(np.abs(s) < phi, s / phi, np.sign(s))  # K s/φ inside, ±K outside
        np.testing.assert_allclose(term, expected, rtol=1e-12, atol=1e-12)
    # Inside the layer the two laws differ: the boundary layer is really used.
    s = np.array([0.01, 0.02])
    qd = QD_D + s
    sign_term = equivalent.torque(0, Q_D, qd, Q_D, QD_D, QDD_D) - SlidingMode(
        planar, switching="sign", lam=LAM, K=gain).torque(0, Q_D, qd, Q_D, QD_D, QDD_D)
    np.testing.assert_allclose(sign_term, gain, rtol=1e-12)


def test_sliding_mode_lyapunov_identity(planar, puma):
    """With plant = model, M ṡ + C s = −K sw(s) exactly at each instant (so V̇ = −sᵀK sw(s) ≤ 0)."""
    rng = np.random.default_rng(3)
    for robot in (planar, puma):
        n = robot.n
        lam, gain = rng.uniform(2, 8, n), rng.uniform(0.5, 3, n)
        q, qd, q_d, qd_d, qdd_d = (rng.normal(size=n) for _ in range(5))
        for switching in ("sign", "saturation"):
            smc = SlidingMode(robot, switching=switching, lam=lam, K=gain, boundary=0.3)
            tau = smc.torque(0.0, q, qd, q_d, qd_d, qdd_d)
            qdd = robot.forward_dynamics(q, qd, tau)
            e, e_dot = q - q_d, qd - qd_d
            s = e_dot + lam * e
            s_dot = qdd - (qdd_d - lam * e_dot)
            lhs = robot.inertia(q) @ s_dot + robot.coriolis(q, qd) @ s
            np.testing.assert_allclose(lhs, -gain * smc._switch(s), rtol=1e-9, atol=1e-9)


def test_computed_torque_matches_hand_computation(planar):
    ct = ComputedTorque(planar, omega_n=7.0, zeta=0.6)
    M, C, G = planar_M_C_G(Q, QD)
    kp, kd = 49.0, 2 * 0.6 * 7.0
    expected = M @ (QDD_D - kd * (QD - QD_D) - kp * (Q - Q_D)) + C @ QD + G
    np.testing.assert_allclose(ct.torque(0.0, Q, QD, Q_D, QD_D, QDD_D), expected, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("make", [
    lambda r: SlidingMode(r, switching="sign"),
    lambda r: SlidingMode(r, switching="saturation"),
    lambda r: ComputedTorque(r),
], ids=["smc-sign", "smc-sat", "computed-torque"])
def test_on_the_reference_torque_is_inverse_dynamics(planar, puma, make):
    """Zero error: s = 0, sw(0) = 0 and τ = M q̈_d + C q̇_d + G = ID(q_d, q̇_d, q̈_d)."""
    for robot, trajectory in ((puma, paper.train_trajectory()), (puma, paper.test_trajectory()), (planar, None)):
        controller = make(robot)
        times = np.array([0.0, 1.7, 6.3])
        if trajectory is None:
            q_d = np.array([[0.1, 0.2], [-1.0, 2.0], [2.5, -0.4]])
            qd_d = np.array([[0.0, 0.0], [1.5, -0.5], [-2.0, 3.0]])
            qdd_d = np.array([[1.0, -1.0], [0.3, 4.0], [-6.0, 0.5]])
        else:
            q_d, qd_d, qdd_d = trajectory.evaluate(times)
        for k, t in enumerate(times):
            tau = controller.torque(t, q_d[k], qd_d[k], q_d[k], qd_d[k], qdd_d[k])
            expected = robot.inverse_dynamics(q_d[k], qd_d[k], qdd_d[k])
            np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())
    # ... and the hand computation agrees for the planar arm.
    M, C, G = planar_M_C_G(Q_D, QD_D)
    np.testing.assert_allclose(make(planar).torque(0, Q_D, QD_D, Q_D, QD_D, QDD_D),
                               M @ QDD_D + C @ QD_D + G, rtol=1e-13, atol=1e-13)


def test_default_gains_per_joint(planar, puma):
    smc = SlidingMode(puma)
    assert smc.switching == "sign"
    np.testing.assert_array_equal(smc.K, [4.0, 4.0, 2.0, 0.2, 0.2, 0.2])
    np.testing.assert_array_equal(smc.lam, np.full(6, 10.0))
    assert SlidingMode(planar).K.shape == (2,)
    # Scalars broadcast to every joint.
    np.testing.assert_array_equal(SlidingMode(planar, lam=4.0, K=0.5, boundary=0.1).lam, [4.0, 4.0])
    description = SlidingMode(puma, switching="saturation").describe()
    assert json.loads(json.dumps(description)) == description
    assert description["switching"] == "saturation" and description["model"]["name"] == "puma560"
    assert json.loads(json.dumps(ComputedTorque(planar).describe()))["omega_n"] == 20.0


@pytest.mark.parametrize("kwargs, token", [
    ({"switching": "tanh"}, "switching"),
    ({"switching": "Sign"}, "switching"),
    ({"lam": -1.0}, "lam"),
    ({"lam": 0.0}, "lam"),
    ({"lam": [1.0, np.nan]}, "lam"),
    ({"lam": [1.0, 2.0, 3.0]}, "lam"),
    ({"lam": np.ones((2, 2))}, "lam"),
    ({"K": [1.0, -0.1]}, "K"),
    ({"K": np.inf}, "K"),
    ({"K": [1.0]}, "K"),
    ({"boundary": -0.05}, "boundary"),
    ({"switching": "saturation", "boundary": 0.0}, "boundary"),
    ({"switching": "saturation", "boundary": [0.05, 0.0]}, "boundary"),
])
def test_sliding_mode_bad_settings_raise(planar, kwargs, token):
    with pytest.raises(ValueError, match=token):
        SlidingMode(planar, **kwargs)


@pytest.mark.parametrize("kwargs", [
    {"omega_n": 0.0}, {"omega_n": -5.0}, {"zeta": 0.0}, {"omega_n": np.nan}, {"omega_n": np.inf},
    {"zeta": np.inf},
])
def test_computed_torque_bad_settings_raise(planar, kwargs):
    with pytest.raises(ValueError, match="omega_n|zeta"):
        ComputedTorque(planar, **kwargs)


def test_wrong_state_shape_raises(planar):
    smc = SlidingMode(planar)
    with pytest.raises(ValueError):
        smc.torque(0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))


def test_controller_from_name(planar):
    assert set(CONTROLLERS) == {"smc-sign", "smc-sat", "computed-torque"}
    assert controller_from_name("smc-sign", planar).switching == "sign"
    assert controller_from_name("smc-sat", planar).switching == "saturation"
    assert isinstance(controller_from_name("computed-torque", planar), ComputedTorque)
    with pytest.raises(ValueError) as info:
        controller_from_name("pid", planar)
    message = str(info.value)
    assert "'pid'" in message and "\n" not in message
    for name in CONTROLLERS:
        assert name in message


VISCOUS, COULOMB = np.array([0.3, 0.15]), np.array([0.8, 0.4])


def test_friction_of_the_model_is_compensated(planar):
    """τ(with friction model) − τ(frictionless) = F̂(q̇_r) for SMC and F̂(q̇_d) for CT,
    with F = b q̇ + c sign q̇ written out by hand."""
    rough = robots.planar2(**PLANAR_PARAMS, viscous=VISCOUS, coulomb=COULOMB)
    qd = np.array([-0.2, -0.3])
    qd_r = QD_D - LAM * (Q - Q_D)
    assert np.all(np.sign(qd_r) != np.sign(qd))  # q̇_r and the measured q̇ differ in sign here
    for switching in ("sign", "saturation"):
        delta = (SlidingMode(rough, switching=switching, lam=LAM, K=K).torque(0, Q, qd, Q_D, QD_D, QDD_D)
                 - SlidingMode(planar, switching=switching, lam=LAM, K=K).torque(0, Q, qd, Q_D, QD_D, QDD_D))
        np.testing.assert_allclose(delta, VISCOUS * qd_r + COULOMB * np.sign(qd_r), rtol=1e-12, atol=1e-12)
    delta = ComputedTorque(rough).torque(0, Q, qd, Q_D, QD_D, QDD_D) - ComputedTorque(planar).torque(
        0, Q, qd, Q_D, QD_D, QDD_D)
    np.testing.assert_allclose(delta, VISCOUS * QD_D + COULOMB * np.sign(QD_D), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("make", [SlidingMode, ComputedTorque], ids=["smc", "computed-torque"])
def test_on_the_reference_with_friction_torque_is_inverse_dynamics(make):
    """Zero error: the controller gives ID(q_d, q̇_d, q̈_d) = M q̈ + C q̇ + G + F(q̇), friction included."""
    traj = paper.train_trajectory()
    for robot, (q_d, qd_d, qdd_d) in (
        (robots.puma560(friction=True), traj.evaluate(np.array([1.7, 6.3]))),
        (robots.planar2(**PLANAR_PARAMS, viscous=VISCOUS, coulomb=COULOMB),
         (np.array([[0.1, 0.2], [-1.0, 2.0]]), np.array([[0.5, -0.5], [-1.5, 3.0]]),
          np.array([[1.0, -1.0], [0.3, 4.0]]))),
    ):
        for k in range(len(q_d)):
            expected = robot.inverse_dynamics(q_d[k], qd_d[k], qdd_d[k])
            assert np.abs(robot.friction(qd_d[k])).max() > 0.1  # friction matters at this state
            tau = make(robot).torque(0.0, q_d[k], qd_d[k], q_d[k], qd_d[k], qdd_d[k])
            np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())
