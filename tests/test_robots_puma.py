"""The PUMA 560 against its oracle, the Robotics Toolbox for Python's ``models.DH.Puma560``.

Units: SI and radians. Norm-wise relative errors per quantity at seeded random states.
"""

from __future__ import annotations

import numpy as np
import pytest

import robodyn.robots as robots

rtb = pytest.importorskip("roboticstoolbox")

N_STATES = 25
TOL = 1e-8


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


@pytest.fixture(scope="module")
def rtb_puma():
    return rtb.models.DH.Puma560()


@pytest.fixture(scope="module")
def rtb_rigid(rtb_puma):
    return rtb_puma.nofriction(coulomb=True, viscous=True)


@pytest.fixture(scope="module")
def samples() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(560)
    q = rng.uniform(-np.pi, np.pi, (N_STATES, 6))
    qd = rng.normal(0.0, 1.5, (N_STATES, 6))
    tau = rng.normal(0.0, 20.0, (N_STATES, 6))
    qd[:3, 1] = 0.0  # some joints at rest: Coulomb friction is then zero
    return q, qd, tau


def test_table_matches_toolbox(rtb_puma) -> None:
    for ours, link in zip(robots.PUMA560_LINKS, rtb_puma.links, strict=True):
        assert (ours.d, ours.a, ours.alpha, ours.m) == (link.d, link.a, link.alpha, link.m)
        np.testing.assert_array_equal(ours.r, link.r)
        np.testing.assert_array_equal(ours.inertia_matrix, link.I)
        assert (ours.Jm, ours.G, ours.B) == (link.Jm, link.G, link.B)
        np.testing.assert_array_equal(ours.Tc, link.Tc)


def test_inertia_gravity_coriolis_match_toolbox(rtb_puma, rtb_rigid, samples) -> None:
    robot = robots.puma560()
    q, qd, _ = samples
    M, G, C = robot.inertia(q), robot.gravity(q), robot.coriolis(q, qd)
    for k in range(N_STATES):
        assert rel(M[k], rtb_puma.inertia(q[k])) < TOL
        assert rel(G[k], rtb_puma.gravload(q[k])) < TOL
        ref = rtb_rigid.coriolis(q[k], qd[k]) @ qd[k]
        assert rel(C[k] @ qd[k], ref) < TOL
        # bias (computed by Pinocchio's RNEA, not from C and G) against the toolbox too
        assert rel(robot.bias(q[k], qd[k]), ref + rtb_puma.gravload(q[k])) < TOL


def test_motor_inertia(rtb_puma) -> None:
    q0 = np.zeros(6)
    M_rtb = rtb_puma.inertia(q0)
    assert M_rtb[0, 0] == pytest.approx(3.9611, abs=1e-4)  # the toolbox includes Jm G²
    on, off = robots.puma560(), robots.puma560(motor_inertia=False)
    assert rel(on.inertia(q0), M_rtb) < TOL
    JmG2 = np.array([link.Jm * link.G**2 for link in rtb_puma.links])
    np.testing.assert_allclose(JmG2[0], 200e-6 * 62.6111**2, rtol=1e-15)
    np.testing.assert_allclose(on.armature, JmG2, rtol=1e-15)
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, (10, 6))
    difference = on.inertia(q) - off.inertia(q)
    np.testing.assert_allclose(difference, np.broadcast_to(np.diag(JmG2), (10, 6, 6)), rtol=0, atol=1e-13)
    # armature is constant: C and G do not change
    qd = np.ones((10, 6))
    np.testing.assert_allclose(on.coriolis(q, qd), off.coriolis(q, qd), rtol=0, atol=1e-13)
    np.testing.assert_array_equal(on.gravity(q), off.gravity(q))


def test_armature_consistent_in_crba_aba_rnea(samples) -> None:
    # Pinocchio's armature must enter crba (inertia), aba (forward) and rnea (inverse) alike.
    robot = robots.puma560()
    q, qd, tau = samples
    M = robot.inertia(q)
    h = robot.bias(q, qd)
    qdd = robot.forward_dynamics(q, qd, tau)  # aba
    assert rel(np.einsum("kij,kj->ki", M, qdd) + h, tau) < 1e-12
    for i in range(6):  # rnea with a unit acceleration gives a column of M
        e = np.zeros((N_STATES, 6))
        e[:, i] = 1.0
        assert rel(robot.inverse_dynamics(q, qd, e) - h, M[:, :, i]) < 1e-12


def test_friction_matches_toolbox(rtb_puma, samples) -> None:
    robot = robots.puma560(friction=True)
    q, qd, _ = samples
    F = robot.friction(qd)
    for k in range(N_STATES):
        assert rel(F[k], -rtb_puma.friction(qd[k])) < TOL  # the toolbox's: the torque friction exerts
    assert np.all(F[:3, 1] == 0.0)
    # off by default
    assert np.all(robots.puma560().friction(qd) == 0.0)
    # a hand value: joint 1 (G = -62.6111, B = 1.48e-3, Tc+ = 0.395) at qd = 1 rad/s
    qd1 = np.array([1.0, 0, 0, 0, 0, 0])
    assert robot.friction(qd1)[0] == pytest.approx(1.48e-3 * 62.6111**2 + 62.6111 * 0.395, rel=1e-14)


def test_forward_dynamics_matches_toolbox_accel(rtb_puma, rtb_rigid, samples) -> None:
    q, qd, tau = samples
    with_friction, rigid = robots.puma560(friction=True), robots.puma560()
    qdd_f = with_friction.forward_dynamics(q, qd, tau)
    qdd = rigid.forward_dynamics(q, qd, tau)
    for k in range(N_STATES):
        assert rel(qdd_f[k], rtb_puma.accel(q[k], qd[k], tau[k])) < TOL
        assert rel(qdd[k], rtb_rigid.accel(q[k], qd[k], tau[k])) < TOL
    # and the single-state fast path agrees with the batch path
    for k in range(3):
        np.testing.assert_array_equal(with_friction.forward_dynamics(q[k], qd[k], tau[k]), qdd_f[k])


def test_inverse_dynamics_matches_toolbox_rne(rtb_puma, samples) -> None:
    q, qd, qdd = samples
    robot = robots.puma560(friction=True)
    tau = robot.inverse_dynamics(q, qd, qdd)
    for k in range(N_STATES):
        assert rel(tau[k], rtb_puma.rne(q[k], qd[k], qdd[k])) < TOL


def test_gravity_and_potential_hand_values() -> None:
    # At q = 0 (standard DH, alpha1 = π/2): frame 1 has x1 = x0, y1 = z0, z1 = -y0 at height
    # d1 = 26.45 in = 0.67183 m; joints 2 and 3 turn about -y0, through x0 = 0 and
    # x0 = a2 = 0.4318. The COMs (r in their link frames) land at base coordinates
    #   link 2: x = a2 - 0.3638 = 0.068,        z = d1 + 0.006
    #   link 3: x = a2 + a3 - 0.0203 = 0.4318,  z = d1 + 0.070
    #   link 4: x = a2 + a3 = 0.4521,           z = d1 + d4 + 0.019
    #   link 5: x = 0.4521,                     z = d1 + d4
    #   link 6: x = 0.4521,                     z = d1 + d4 + 0.032       (d4 = 0.4318)
    # G2 = g Σ m x = g (17.4·0.068 + 4.8·0.4318 + 1.25·0.4521) = 37.4837 N·m
    # G3 = g Σ m (x - 0.4318) = g · 1.25 · 0.0203 = 0.24893 N·m; G1 = G4 = G5 = G6 = 0
    g, d1, d4 = 9.81, 26.45 * 0.0254, 0.4318
    robot = robots.puma560()
    q = np.zeros(6)
    G = robot.gravity(q)
    np.testing.assert_allclose(G[[0, 3, 4, 5]], 0.0, atol=1e-12)
    assert G[1] == pytest.approx(g * (17.4 * 0.068 + 4.8 * 0.4318 + 1.25 * 0.4521), rel=1e-12)
    assert G[2] == pytest.approx(g * 1.25 * 0.0203, rel=1e-12)
    U = g * (
        17.4 * (d1 + 0.006) + 4.8 * (d1 + 0.070) + 0.82 * (d1 + d4 + 0.019) + 0.34 * (d1 + d4)
        + 0.09 * (d1 + d4 + 0.032)
    )
    assert robot.potential_energy(q) == pytest.approx(U, rel=1e-12)
    assert robots.puma560(gravity=0.0).potential_energy(q) == 0.0
