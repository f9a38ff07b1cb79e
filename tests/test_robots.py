"""The robot interface, the closed-form planar arm, and physics every robot must obey.

Units: SI and radians. Oracle tests against the Robotics Toolbox PUMA 560 are in
``test_robots_puma.py``; URDF loading and export in ``test_robots_urdf.py``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn.robots as robots

G0 = 9.81
RNG_SEED = 20240611


def rel(a: np.ndarray, b: np.ndarray) -> float:
    """Norm-wise relative error of a against the reference b."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


ROBOTS = {
    "planar2": lambda: robots.planar2(),
    "planar2-odd": lambda: robots.planar2(m1=2.0, m2=3.0, l1=1.5, l2=1.2, lc1=0.7, lc2=0.4, I1=0.1, I2=0.05),
    "puma560": lambda: robots.puma560(),
    "puma560-rigid": lambda: robots.puma560(motor_inertia=False),
}


@pytest.fixture(params=list(ROBOTS), scope="module")
def robot(request: pytest.FixtureRequest) -> robots.Robot:
    return ROBOTS[request.param]()


def states(robot: robots.Robot, N: int, seed: int = RNG_SEED) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (N, robot.n)), rng.normal(0.0, 1.0, (N, robot.n))


# ---------------------------------------------------------------- planar arm closed form
class TestPlanar2HandComputed:
    """Default arm: two uniform rods, m = 1 kg, l = 1 m, lc = 0.5 m, I = 1/12 kg·m²."""

    def test_stretched_horizontal(self) -> None:
        r = robots.planar2()
        # q = 0, c2 = 1: M11 = 1·0.25 + 1·(1 + 0.25 + 2·0.5) + 1/12 + 1/12 = 2.5 + 1/6 = 8/3
        #                M12 = 0.25 + 0.5 + 1/12 = 5/6,  M22 = 0.25 + 1/12 = 1/3
        # G1 = (1·0.5 + 1·1)·g + 1·0.5·g = 2 g,  G2 = 0.5 g,  U = 0 (both COMs at base height)
        q = np.zeros(2)
        np.testing.assert_allclose(r.inertia(q), [[8 / 3, 5 / 6], [5 / 6, 1 / 3]], rtol=0, atol=1e-15)
        np.testing.assert_allclose(r.gravity(q), [2 * G0, 0.5 * G0], rtol=0, atol=1e-14)
        assert r.potential_energy(q) == pytest.approx(0.0, abs=1e-15)
        # s2 = 0: no Coriolis or centrifugal torque at any velocity
        np.testing.assert_allclose(r.coriolis(q, [1.3, -0.7]), np.zeros((2, 2)), atol=1e-15)

    def test_elbow_right_angle(self) -> None:
        r = robots.planar2()
        # q = (0, π/2), c2 = 0, s2 = 1: M11 = 0.25 + 1 + 0.25 + 1/6 = 5/3, M12 = M22 = 1/3.
        # c1 = 1, c12 = 0: G1 = 1.5 g, G2 = 0.  h = -m2 l1 lc2 s2 = -0.5.
        q = np.array([0.0, np.pi / 2])
        np.testing.assert_allclose(r.inertia(q), [[5 / 3, 1 / 3], [1 / 3, 1 / 3]], atol=1e-15)
        np.testing.assert_allclose(r.gravity(q), [1.5 * G0, 0.0], atol=1e-14)
        # qd = (1, 0): C qd = [h qd2 qd1 + h (qd1 + qd2) qd2, -h qd1²] = [0, 0.5]
        # (centrifugal force of joint 1's rotation straightens the elbow: joint 2 needs +0.5 N·m)
        np.testing.assert_allclose(r.coriolis(q, [1.0, 0.0]) @ [1.0, 0.0], [0.0, 0.5], atol=1e-15)
        # qd = (0, 1): C qd = [h qd2², 0] = [-0.5, 0]
        np.testing.assert_allclose(r.coriolis(q, [0.0, 1.0]) @ [0.0, 1.0], [-0.5, 0.0], atol=1e-15)
        # qd = (1, 1): C qd = [h (1 + 2) , -h] = [-1.5, 0.5]; bias adds G
        np.testing.assert_allclose(r.bias(q, [1.0, 1.0]), [-1.5 + 1.5 * G0, 0.5], atol=1e-14)

    def test_upright(self) -> None:
        r = robots.planar2()
        # q = (π/2, 0): straight up, no gravity torque; U = g (0.5 + 1) + g 0.5 = 2 g
        q = np.array([np.pi / 2, 0.0])
        np.testing.assert_allclose(r.gravity(q), [0.0, 0.0], atol=1e-14)
        assert r.potential_energy(q) == pytest.approx(2 * G0, rel=1e-15)

    def test_other_parameters(self) -> None:
        r = robots.planar2(m1=2.0, m2=3.0, l1=1.5, lc1=0.7, lc2=0.4, I1=0.1, I2=0.05, gravity=10.0)
        # q = 0: M22 = 3·0.16 + 0.05 = 0.53, M12 = 3·(0.16 + 1.5·0.4) + 0.05 = 2.33,
        # M11 = 2·0.49 + 3·(2.25 + 0.16 + 1.2) + 0.15 = 11.96
        # G1 = (2·0.7 + 3·1.5)·10 + 3·0.4·10 = 71, G2 = 12
        q = np.zeros(2)
        np.testing.assert_allclose(r.inertia(q), [[11.96, 2.33], [2.33, 0.53]], atol=1e-13)
        np.testing.assert_allclose(r.gravity(q), [71.0, 12.0], atol=1e-13)

    def test_friction(self) -> None:
        r = robots.planar2(viscous=[0.5, 0.2], coulomb=[0.3, 0.1])
        # F = b qd + c sign qd, the torque friction adds (F qd >= 0); zero Coulomb at rest
        np.testing.assert_allclose(r.friction([2.0, -1.0]), [1.3, -0.3], atol=1e-15)
        np.testing.assert_allclose(r.friction([0.0, 0.0]), [0.0, 0.0], atol=0)
        np.testing.assert_allclose(robots.planar2().friction([2.0, -1.0]), [0.0, 0.0], atol=0)

    def test_singular_parameters_refused(self) -> None:
        with pytest.raises(ValueError, match="singular"):
            robots.planar2(m2=0.0, I2=0.0)
        with pytest.raises(ValueError, match="m1"):
            robots.planar2(m1=-1.0)


# ---------------------------------------------------------------- physics, every robot
def test_inertia_symmetric_positive_definite(robot: robots.Robot) -> None:
    q, _ = states(robot, 50)
    M = robot.inertia(q)
    assert M.shape == (50, robot.n, robot.n)
    np.testing.assert_array_equal(M, np.swapaxes(M, 1, 2))
    eig = np.linalg.eigvalsh(M)
    assert eig.min() > 1e-6, eig.min()


def test_gravity_is_gradient_of_potential(robot: robots.Robot) -> None:
    q, _ = states(robot, 10)
    h = 1e-6
    for qk in q:
        E = np.eye(robot.n) * h
        U = robot.potential_energy
        dU = np.array([(U(qk + e) - U(qk - e)) / (2 * h) for e in E])
        G = robot.gravity(qk)
        assert rel(G, dU) < 1e-7, (G, dU)


def test_Mdot_minus_2C_skew(robot: robots.Robot) -> None:
    q, qd = states(robot, 10)
    h = 1e-6
    for qk, qdk in zip(q, qd):
        Mdot = (robot.inertia(qk + h * qdk) - robot.inertia(qk - h * qdk)) / (2 * h)
        C = robot.coriolis(qk, qdk)
        S = Mdot - 2 * C
        # the natural size of Ṁ is |M| |qd| (Ṁ itself can vanish, e.g. planar2 at sin q2 = 0,
        # where the finite difference leaves only its rounding, ~eps |M| / h)
        scale = np.linalg.norm(robot.inertia(qk)) * np.linalg.norm(qdk) + np.linalg.norm(C)
        assert np.linalg.norm(S + S.T) / scale < 1e-7
        assert abs(qdk @ S @ qdk) / (scale * qdk @ qdk) < 1e-7


def test_bias_is_C_qd_plus_G_plus_friction(robot: robots.Robot) -> None:
    q, qd = states(robot, 20)
    C = robot.coriolis(q, qd)
    expected = np.einsum("kij,kj->ki", C, qd) + robot.gravity(q)
    assert rel(robot.nonlinear_effects(q, qd), expected) < 1e-12
    assert rel(robot.bias(q, qd), expected + robot.friction(qd)) < 1e-12


def test_kinetic_energy_is_quadratic_form(robot: robots.Robot) -> None:
    q, qd = states(robot, 5)
    for qk, qdk in zip(q, qd):
        assert robot.kinetic_energy(qk, qdk) == pytest.approx(0.5 * qdk @ robot.inertia(qk) @ qdk, rel=1e-13)


def test_inverse_dynamics_inverts_forward_dynamics(robot: robots.Robot) -> None:
    q, qd = states(robot, 20)
    tau = np.random.default_rng(1).normal(0.0, 5.0, q.shape)
    qdd = robot.forward_dynamics(q, qd, tau)
    assert rel(robot.inverse_dynamics(q, qd, qdd), tau) < 1e-10
    # and M qdd + bias = tau, the equation of motion written out
    lhs = np.einsum("kij,kj->ki", robot.inertia(q), qdd) + robot.bias(q, qd)
    assert rel(lhs, tau) < 1e-10


@pytest.mark.parametrize(
    "make",
    [lambda: robots.planar2(viscous=[0.4, 0.1], coulomb=[0.2, 0.05]), lambda: robots.puma560(friction=True)],
    ids=["planar2-friction", "puma560-friction"],
)
def test_inverse_forward_identity_with_friction(make) -> None:
    robot = make()
    q, qd = states(robot, 20)
    qd[0, 0] = 0.0  # zero velocity: no Coulomb torque
    tau = np.random.default_rng(2).normal(0.0, 5.0, q.shape)
    F = robot.friction(qd)
    assert np.all(F * qd >= 0) and np.any(F != 0)  # the drive pays it: friction dissipates
    assert F[0, 0] == 0.0
    qdd = robot.forward_dynamics(q, qd, tau)
    assert rel(robot.inverse_dynamics(q, qd, qdd), tau) < 1e-10
    qdd_by_hand = np.linalg.solve(robot.inertia(q), (tau - F - robot.nonlinear_effects(q, qd))[..., None])[..., 0]
    assert rel(qdd, qdd_by_hand) < 1e-10
    # the single-state fast path agrees with the batch path
    for k in range(5):
        single = robot.forward_dynamics(q[k], qd[k], tau[k])
        np.testing.assert_allclose(single, qdd[k], rtol=1e-13, atol=1e-13)


def _rk4_energy(robot: robots.Robot, q: np.ndarray, qd: np.ndarray, T: float, dt: float) -> np.ndarray:
    """Integrate free motion (tau = 0) of a batch of states; return the energy history (steps, N)."""
    tau = np.zeros_like(q)

    def f(x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return v, robot.forward_dynamics(x, v, tau)

    E = [robot.kinetic_energy(q, qd) + robot.potential_energy(q)]
    K = [robot.kinetic_energy(q, qd)]
    for _ in range(round(T / dt)):
        k1q, k1v = f(q, qd)
        k2q, k2v = f(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v)
        k3q, k3v = f(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v)
        k4q, k4v = f(q + dt * k3q, qd + dt * k3v)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        K.append(robot.kinetic_energy(q, qd))
        E.append(K[-1] + robot.potential_energy(q))
    return np.array(E), np.array(K)


def test_energy_conserved_in_free_motion(robot: robots.Robot) -> None:
    q, qd = states(robot, 3, seed=7)
    E, K = _rk4_energy(robot, q, qd, T=1.0, dt=1e-3)
    # scale: the larger of |E0| and the kinetic energy the motion reaches, so that a zero of
    # the potential's reference cannot make the test easy or impossible
    scale = np.maximum(np.abs(E[0]), K.max(axis=0))
    drift = np.abs(E - E[0]).max(axis=0) / scale
    assert drift.max() < 1e-6, drift
    # not vacuous: gravity exchanged a sizeable share of the energy with the motion
    assert np.all((K.max(axis=0) - K.min(axis=0)) > 0.1 * K.max(axis=0))


# ---------------------------------------------------------------- interface
def test_single_and_batch_agree(robot: robots.Robot) -> None:
    q, qd = states(robot, 4)
    tau = np.random.default_rng(3).normal(size=q.shape)
    for name, args in [
        ("inertia", (q,)),
        ("gravity", (q,)),
        ("coriolis", (q, qd)),
        ("bias", (q, qd)),
        ("friction", (qd,)),
        ("forward_dynamics", (q, qd, tau)),
        ("inverse_dynamics", (q, qd, tau)),
        ("potential_energy", (q,)),
        ("kinetic_energy", (q, qd)),
    ]:
        method = getattr(robot, name)
        batch = method(*args)
        single = np.array([method(*(a[k] for a in args)) for k in range(4)])
        assert np.shape(batch)[0] == 4
        np.testing.assert_allclose(batch, single, rtol=1e-14, atol=1e-14, err_msg=name)
    # lists and other sequences are accepted
    np.testing.assert_allclose(robot.inertia(list(q[0])), robot.inertia(q[0]), rtol=0, atol=0)
    assert robot.inertia(q[0]).shape == (robot.n, robot.n)
    assert robot.gravity(q[0]).shape == (robot.n,)
    assert isinstance(robot.potential_energy(q[0]), float)


def test_bad_shapes_raise(robot: robots.Robot) -> None:
    n = robot.n
    with pytest.raises(ValueError, match=rf"shape \({n},\) for one state"):
        robot.inertia(np.zeros(n + 1))
    with pytest.raises(ValueError, match="q has shape"):
        robot.gravity(np.zeros((2, 3, n)))
    with pytest.raises(ValueError, match="same shape"):
        robot.bias(np.zeros((3, n)), np.zeros((2, n)))
    with pytest.raises(ValueError, match="same shape"):
        robot.forward_dynamics(np.zeros(n), np.zeros(n), np.zeros((1, n)))
    with pytest.raises(ValueError, match="numeric"):
        robot.friction(["a"] * n)


def test_describe_is_json_and_rebuilds(robot: robots.Robot) -> None:
    d = robot.describe()
    assert d["name"] == robot.name
    assert json.loads(json.dumps(d)) == d
    again = robots.get(**d)
    assert again.describe() == d
    q, qd = states(robot, 3)
    np.testing.assert_array_equal(again.bias(q, qd), robot.bias(q, qd))


def test_gravity_vector_and_setting() -> None:
    for make in (robots.planar2, robots.puma560):
        r, r2, r0 = make(), make(gravity=2 * G0), make(gravity=0.0)
        np.testing.assert_array_equal(r.gravity_vector, [0.0, 0.0, -G0])
        q, _ = states(r, 5)
        assert rel(r2.gravity(q), 2 * r.gravity(q)) < 1e-14
        np.testing.assert_allclose(r0.gravity(q), 0.0, atol=1e-15)


def test_get_resolves_names() -> None:
    expected = {"name": "puma560", "motor_inertia": True, "friction": False, "gravity": 9.81}
    assert robots.get("puma560").describe() == expected
    assert robots.get("planar2", m1=2.0).m1 == 2.0
    assert isinstance(robots.get("puma560", friction=True), robots.Robot)


def test_get_unknown_names_the_known_robots() -> None:
    with pytest.raises(ValueError, match="nope") as info:
        robots.get("nope")
    assert "puma560" in str(info.value) and "planar2" in str(info.value)
    with pytest.raises(ValueError, match="motor_inertia"):
        robots.get("puma560", motor_inertial=True)


def test_get_without_a_required_setting_is_a_robot_error() -> None:
    with pytest.raises(robots.RobotError, match="missing setting.*path"):
        robots.get("urdf")
