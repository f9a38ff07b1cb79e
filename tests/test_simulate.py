"""Tests of robodyn.simulation (integration, zero-order hold, metadata, measurement) and of
robodyn.trajectories / robodyn.paper (eq. 14, Table 1).

Units: t in s, q in rad, q̇ in rad/s, τ in N·m; degrees only where Table 1 is quoted.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ConstantTorque, ScheduledTorque
from scipy.integrate import solve_ivp

from robodyn import paper
from robodyn.control import ComputedTorque, SlidingMode
from robodyn.data import Dataset, load_dataset
from robodyn.simulation import Measurement, SimulationError, simulate
from robodyn.trajectories import CosineTrajectory, trajectory_from_description

TP = 0.01


def planar_trajectory(name: str = "planar") -> CosineTrajectory:
    return CosineTrajectory(q_min=(-0.5, 0.2), q_max=(0.7, 1.4), omega=(1.3, 2.1), phi=(0.0, 0.5), name=name)


def reference_solution(robot, tau_of_interval, q0, qd0, t_samples, Tp):
    """q at each t_k by solve_ivp (rtol 1e-10), torque tau_of_interval(k) held over [t_k, t_k+Tp)."""
    n = robot.n
    state = np.concatenate([q0, qd0])
    out = [np.array(q0)]
    for k in range(len(t_samples) - 1):
        tau = np.asarray(tau_of_interval(k), dtype=float)

        def rhs(_t, x, tau=tau):
            return np.concatenate([x[n:], robot.forward_dynamics(x[:n], x[n:], tau)])

        sol = solve_ivp(rhs, (t_samples[k], t_samples[k] + Tp), state, method="DOP853", rtol=1e-10, atol=1e-12)
        state = sol.y[:, -1]
        out.append(state[:n].copy())
    return np.array(out)


# ------------------------------------------------------------------------- integration


def test_constant_torque_matches_high_accuracy_integration(planar_zero_g):
    """Free arm (g = 0), τ held constant: RK4 with substeps vs DOP853 at rtol 1e-10."""
    tau = np.array([0.6, -0.25])
    q0, qd0 = np.array([0.2, 0.9]), np.array([0.0, 0.3])
    data = simulate(planar_zero_g, planar_trajectory(), ConstantTorque(tau), Tp=TP, T=1.0, q0=q0, qd0=qd0)
    np.testing.assert_array_equal(data.tau, np.tile(tau, (data.N, 1)))

    n = planar_zero_g.n

    def rhs(_t, x):
        return np.concatenate([x[n:], planar_zero_g.forward_dynamics(x[:n], x[n:], tau)])

    sol = solve_ivp(rhs, (0.0, data.t[-1]), np.concatenate([q0, qd0]), t_eval=data.t,
                    method="DOP853", rtol=1e-10, atol=1e-12)
    q_ref = sol.y[:2].T
    assert np.abs(q_ref[-1] - q0).max() > 0.5  # the arm really moved
    np.testing.assert_allclose(data.q, q_ref, rtol=0, atol=1e-9)
    # Under gravity the same comparison holds (the integrator is not special-cased).


def test_zero_order_hold_torque_changes_each_sample(planar):
    """τ(k) is applied over [t_k, t_k + Tp) and recorded at sample k; the controller sees q(t_k)."""
    rng = np.random.default_rng(0)
    schedule = rng.uniform(-3.0, 3.0, size=(40, 2)) + planar.gravity([0.2, 0.9])

    def tau_of_t(t):
        return schedule[int(round(t / TP))]

    controller = ScheduledTorque(tau_of_t)
    q0, qd0 = np.array([0.2, 0.9]), np.array([0.1, -0.2])
    data = simulate(planar, planar_trajectory(), controller, Tp=TP, T=40 * TP, q0=q0, qd0=qd0)
    assert data.N == 40
    np.testing.assert_array_equal(data.tau, schedule)
    q_ref = reference_solution(planar, lambda k: schedule[k], q0, qd0, data.t, TP)
    np.testing.assert_allclose(data.q, q_ref, rtol=0, atol=1e-9)
    # A one-sample shift in the hold (τ(k−1) over [t_k, t_k+Tp)) is visibly different.
    q_shift = reference_solution(planar, lambda k: schedule[max(k - 1, 0)], q0, qd0, data.t, TP)
    assert np.abs(q_shift - data.q).max() > 1e-4
    # The controller is called once per sample, at t_k, with the state recorded there.
    assert [c[0] for c in controller.calls] == pytest.approx(list(data.t), abs=0)
    np.testing.assert_array_equal(np.array([c[1] for c in controller.calls]), data.q)
    np.testing.assert_array_equal(controller.calls[0][2], qd0)


def test_substeps_converge(planar):
    """RK4 is 4th order: 1 substep is worse than 10, and both agree to the expected size."""
    tau = np.array([1.0, -2.0]) + planar.gravity([0.0, 0.0])
    runs = {s: simulate(planar, planar_trajectory(), ConstantTorque(tau), Tp=0.02, T=1.0,
                        substeps=s, q0=np.zeros(2), qd0=np.zeros(2)).q for s in (1, 2, 20)}
    e1 = np.abs(runs[1] - runs[20]).max()
    e2 = np.abs(runs[2] - runs[20]).max()
    assert 1e-12 < e2 < e1 < 1e-2
    assert e1 / e2 > 8  # ≈ 16 for a fourth-order method
    with pytest.raises(ValueError, match="substeps"):
        simulate(planar, planar_trajectory(), ConstantTorque(tau), substeps=0)


def test_default_initial_state_is_reference_at_zero(planar):
    traj = planar_trajectory()
    controller = ScheduledTorque(lambda t: np.zeros(2))
    data = simulate(planar, traj, controller, Tp=TP, T=0.05)
    q_ref, qd_ref, _ = traj.evaluate(0.0)
    np.testing.assert_array_equal(data.q[0], q_ref)
    np.testing.assert_array_equal(controller.calls[0][2], qd_ref)


# ------------------------------------------------------------------ samples, determinism, meta


@pytest.mark.parametrize("T, Tp, N", [(1.0, 0.01, 100), (0.2, 0.03, 7), (1.0, 0.003, 333), (0.1, 0.004, 25)])
def test_sample_count_and_times(planar, T, Tp, N):
    data = simulate(planar, planar_trajectory(), SlidingMode(planar), Tp=Tp, T=T)
    assert data.N == N == round(T / Tp)
    np.testing.assert_array_equal(data.t, np.arange(N) * Tp)
    assert data.t[0] == 0.0 and data.Tp == pytest.approx(Tp, rel=1e-12)


def test_bad_times_raise(planar):
    for kwargs in ({"Tp": 0.0}, {"T": -1.0}, {"T": 0.015, "Tp": 0.01}):
        with pytest.raises(ValueError):
            simulate(planar, planar_trajectory(), SlidingMode(planar), **kwargs)


def test_deterministic(planar):
    runs = [simulate(planar, planar_trajectory(), SlidingMode(planar, switching="sign"), Tp=TP, T=1.0,
                     measurement=Measurement(noise_std=1e-4, seed=5)) for _ in range(2)]
    a, b = runs
    for key in ("t", "q", "tau"):
        assert getattr(a, key).tobytes() == getattr(b, key).tobytes()
    assert json.dumps(a.meta, sort_keys=True) == json.dumps(b.meta, sort_keys=True)


def test_meta_describes_the_run(planar, tmp_path):
    traj = planar_trajectory("my-traj")
    controller = SlidingMode(planar, switching="saturation", lam=3.0, K=0.5, boundary=0.2)
    data = simulate(planar, traj, controller, Tp=0.02, T=0.5, meta={"seed": 11})
    meta = data.meta
    assert meta["robot"] == planar.describe()
    assert meta["controller"] == controller.describe()
    assert meta["controller"]["switching"] == "saturation" and meta["controller"]["lam"] == [3.0, 3.0]
    assert meta["trajectory"] == traj.describe() and meta["trajectory"]["name"] == "my-traj"
    assert meta["Tp"] == 0.02 and meta["seed"] == 11 and "robodyn_version" in meta
    # The metadata is enough to rebuild the trajectory, and survives a file round trip.
    q_again = trajectory_from_description(meta["trajectory"]).evaluate(data.t)[0]
    np.testing.assert_array_equal(q_again, traj.evaluate(data.t)[0])
    data.save(tmp_path / "d.npz")
    assert load_dataset(tmp_path / "d.npz").meta == json.loads(json.dumps(meta))


# ------------------------------------------------------------------------- measurement


def test_measurement_noise_is_seeded(planar):
    def run(measurement):
        return simulate(planar, planar_trajectory(), SlidingMode(planar), Tp=TP, T=2.0, measurement=measurement)

    clean = run(None)
    same_a, same_b = run(Measurement(noise_std=1e-3, seed=1)), run(Measurement(noise_std=1e-3, seed=1))
    other = run(Measurement(noise_std=1e-3, seed=2))
    np.testing.assert_array_equal(same_a.q, same_b.q)
    assert np.abs(other.q - same_a.q).min() > 0  # every sample differs
    noise = same_a.q - clean.q
    assert noise.std() == pytest.approx(1e-3, rel=0.1)
    assert abs(noise.mean()) < 3 * 1e-3 / np.sqrt(noise.size) * 2
    # Only the record is noisy: the controller saw the true state, so the torques are unchanged.
    np.testing.assert_array_equal(same_a.tau, clean.tau)
    assert same_a.meta["measurement"] == {"noise_std": 1e-3, "quantum": 0.0, "seed": 1}
    assert clean.meta["measurement"] is None


def test_measurement_quantisation_puts_q_on_the_grid(planar):
    quantum = np.deg2rad(0.01)
    clean = simulate(planar, planar_trajectory(), SlidingMode(planar), Tp=TP, T=1.0)
    data = simulate(planar, planar_trajectory(), SlidingMode(planar), Tp=TP, T=1.0,
                    measurement=Measurement(quantum=quantum))
    steps = data.q / quantum
    np.testing.assert_allclose(steps, np.round(steps), rtol=0, atol=1e-6)
    assert np.abs(data.q - clean.q).max() <= quantum / 2 + 1e-15
    assert np.abs(data.q - clean.q).max() > quantum / 10  # it did round


def test_measurement_validation_and_apply():
    with pytest.raises(ValueError, match="noise_std"):
        Measurement(noise_std=-1e-3)
    with pytest.raises(ValueError, match="quantum"):
        Measurement(quantum=np.nan)
    q = np.linspace(0, 1, 20).reshape(10, 2)
    np.testing.assert_array_equal(Measurement().apply(q), q)
    m = Measurement(noise_std=0.1, seed=4)
    np.testing.assert_array_equal(m.apply(q), m.apply(q))
    assert not np.array_equal(m.apply(q), Measurement(noise_std=0.1, seed=5).apply(q))


# ---------------------------------------------------------------------- closed loop


@pytest.mark.parametrize("controller_name", ["smc-sign", "smc-sat"])
@pytest.mark.parametrize("preset", ["paper-train", "paper-test"])
def test_puma_tracks_table1_to_a_fraction_of_a_degree(puma, controller_name, preset):
    switching = "sign" if controller_name == "smc-sign" else "saturation"
    traj = paper.preset_trajectory(preset)
    data = simulate(puma, traj, SlidingMode(puma, switching=switching), Tp=paper.TP, T=paper.DURATION)
    assert data.N == 1000
    error_deg = np.rad2deg(np.abs(data.q - traj.evaluate(data.t)[0]))
    assert error_deg.max() < 0.1, error_deg.max(axis=0)
    if switching == "sign":
        # Chattering: the sign law flips its switching torque often (docs/paper.md, finding 4).
        flips = np.abs(np.diff(np.sign(np.diff(data.tau, axis=0)), axis=0)).sum(axis=0)
        assert flips.min() > 50
    else:
        assert error_deg.max() < 0.02  # the boundary layer tracks tighter still


def test_planar_tracks_under_every_controller(planar):
    traj = planar_trajectory()
    for controller in (SlidingMode(planar), SlidingMode(planar, switching="saturation"), ComputedTorque(planar)):
        data = simulate(planar, traj, controller, Tp=TP, T=3.0, q0=traj.evaluate(0.0)[0] + 0.05)
        error = np.abs(data.q - traj.evaluate(data.t)[0])
        assert error[0].max() == pytest.approx(0.05)
        # The initial error decays (the sign law chatters at a few mrad with the generic K = 1).
        bound = 1e-3 if isinstance(controller, ComputedTorque) else 1e-2
        assert error[-50:].max() < bound, type(controller).__name__


@pytest.mark.filterwarnings("error")  # divergence is reported once, as the error, not as overflow warnings
def test_diverging_loop_raises(planar, puma):
    # Kp·Tp² = 1e4 ≫ 4, Λ·Tp = 1e3 ≫ 1: the sampled loops are unstable.
    for robot in (planar, puma):
        for absurd in (ComputedTorque(robot, omega_n=1e4), SlidingMode(robot, lam=1e5, K=1e3)):
            traj = planar_trajectory() if robot.n == 2 else paper.train_trajectory()
            q0 = traj.evaluate(0.0)[0] + 0.01
            with pytest.raises(SimulationError, match="diverged"):
                simulate(robot, traj, absurd, Tp=TP, T=5.0, q0=q0)


def test_controller_torque_of_wrong_shape_raises(planar):
    with pytest.raises(ValueError, match="shape"):
        simulate(planar, planar_trajectory(), ConstantTorque([1.0, 2.0, 3.0]), Tp=TP, T=0.1)


def test_size_mismatches_raise(planar, puma):
    with pytest.raises(ValueError, match="joints"):
        simulate(planar, paper.train_trajectory(), SlidingMode(planar))
    with pytest.raises(ValueError, match="joints"):
        simulate(puma, planar_trajectory(), SlidingMode(puma))
    with pytest.raises(ValueError, match="q0"):
        simulate(planar, planar_trajectory(), SlidingMode(planar), q0=np.zeros(3))


# ------------------------------------------------------------------ trajectories, Table 1


def test_cosine_trajectory_eq14_bounds():
    q_min = (-0.5, 0.2, 1.0)
    q_max = (0.7, 1.4, 1.0 + 1e-3)
    traj = CosineTrajectory(q_min=q_min, q_max=q_max, omega=(1.3, 2.1, 0.4), phi=(0.0, 0.5, np.pi))
    t = np.linspace(0, 40, 20001)
    q = traj.evaluate(t)[0]
    assert q.shape == (t.size, 3)
    assert np.all(q >= np.array(q_min) - 1e-15) and np.all(q <= np.array(q_max) + 1e-15)
    # Both bounds are reached: q_max at ω t + φ = 0, q_min at ω t + φ = π.
    np.testing.assert_allclose(CosineTrajectory(q_min, q_max, (1.0,) * 3, (0.0,) * 3).evaluate(0.0)[0], q_max,
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(CosineTrajectory(q_min, q_max, (1.0,) * 3, (0.0,) * 3).evaluate(np.pi)[0], q_min,
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(q.max(axis=0), q_max, atol=1e-7)
    np.testing.assert_allclose(q.min(axis=0), q_min, atol=1e-7)
    # The explicit formula (a/2) cos(ωt + φ) + a/2 + q_min at one instant.
    a = np.abs(np.array(q_max) - np.array(q_min))
    expected = a / 2 * np.cos(np.array([1.3, 2.1, 0.4]) * 3.3 + np.array([0.0, 0.5, np.pi])) + a / 2 + q_min
    np.testing.assert_allclose(traj.evaluate(3.3)[0], expected, rtol=1e-15, atol=1e-15)


def test_cosine_trajectory_derivatives_match_finite_differences():
    traj = planar_trajectory()
    t = np.linspace(0.0, 5.0, 11)
    h = 1e-5
    q_d, qd_d, qdd_d = traj.evaluate(t)
    q_p, qd_p, _ = traj.evaluate(t + h)
    q_m, qd_m, _ = traj.evaluate(t - h)
    np.testing.assert_allclose(qd_d, (q_p - q_m) / (2 * h), rtol=0, atol=1e-9)
    np.testing.assert_allclose(qdd_d, (qd_p - qd_m) / (2 * h), rtol=0, atol=1e-8)
    np.testing.assert_allclose(qdd_d, (q_p - 2 * q_d + q_m) / h**2, rtol=0, atol=1e-4)
    single = traj.evaluate(1.25)
    assert all(x.shape == (2,) for x in single)


def test_cosine_trajectory_validation_and_degrees():
    with pytest.raises(ValueError):
        CosineTrajectory(q_min=(0.0, 0.0), q_max=(1.0,), omega=(1.0, 1.0), phi=(0.0, 0.0))
    with pytest.raises(ValueError):
        CosineTrajectory(q_min=(), q_max=(), omega=(), phi=())
    with pytest.raises(ValueError):
        CosineTrajectory(q_min=(0.0,), q_max=(np.nan,), omega=(1.0,), phi=(0.0,))
    traj = CosineTrajectory.from_degrees((-20.0, 10.0), (160.0, 45.0), 18.0, (0.0, 180.0))
    np.testing.assert_allclose(traj.omega, np.deg2rad([18.0, 18.0]), rtol=1e-15)
    np.testing.assert_allclose(traj.phi, [0.0, np.pi], rtol=1e-15)
    np.testing.assert_allclose(np.rad2deg(traj.evaluate(0.0)[0]), [160.0, 10.0], atol=1e-12)


# Table 1 of the paper, degrees, copied here independently of robodyn.paper.
TABLE1_Q_MIN = (-20, 10, -180, -20, 20, -100)
TABLE1_Q_MAX_TRAIN = (160, 45, 225, 170, 100, 266)
TABLE1_Q_MAX_TEST = (86, 140, 30, 40, 90, 120)


def test_paper_presets_are_table1():
    train, test = paper.train_trajectory(), paper.test_trajectory()
    assert paper.TP == 0.01 and paper.DURATION == 10.0 and paper.OMEGA_DEG_S == 18.0
    for traj, q_max in ((train, TABLE1_Q_MAX_TRAIN), (test, TABLE1_Q_MAX_TEST)):
        assert traj.n == 6
        np.testing.assert_allclose(np.rad2deg(traj.q_min), TABLE1_Q_MIN, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.rad2deg(traj.q_max), q_max, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.rad2deg(traj.omega), 18.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.rad2deg(train.phi), 0.0, atol=0)
    np.testing.assert_allclose(np.rad2deg(test.phi), [0, 180, 180, 0, 180, 180], rtol=0, atol=1e-12)
    assert train.name == "paper-train" and test.name == "paper-test"
    assert paper.preset_trajectory("paper-train") == train
    assert paper.preset_trajectory("paper-test") == test


def test_paper_presets_sweep_their_ranges_in_ten_seconds():
    """ω = 18°/s: over T = 10 s each joint runs half a period, bound to bound."""
    train, test = paper.train_trajectory(), paper.test_trajectory()
    q0, q10 = (np.rad2deg(train.evaluate(t)[0]) for t in (0.0, 10.0))
    np.testing.assert_allclose(q0, TABLE1_Q_MAX_TRAIN, atol=1e-9)
    np.testing.assert_allclose(q10, TABLE1_Q_MIN, atol=1e-9)
    # Test: joints 2, 3, 5, 6 start at q_min (φ = 180°), joints 1 and 4 at q_max.
    q0 = np.rad2deg(test.evaluate(0.0)[0])
    start = np.where(np.array([0, 1, 1, 0, 1, 1], bool), TABLE1_Q_MIN, TABLE1_Q_MAX_TEST)
    np.testing.assert_allclose(q0, start, atol=1e-9)
    q = np.rad2deg(test.evaluate(np.arange(1000) * paper.TP)[0])
    assert np.all(q >= np.array(TABLE1_Q_MIN) - 1e-9) and np.all(q <= np.array(TABLE1_Q_MAX_TEST) + 1e-9)


def test_preset_unknown_name_lists_known():
    with pytest.raises(ValueError) as info:
        paper.preset_trajectory("paper-val")
    assert "paper-train" in str(info.value) and "paper-test" in str(info.value)


def test_simulated_dataset_is_a_dataset(planar):
    data = simulate(planar, planar_trajectory(), SlidingMode(planar), Tp=TP, T=0.1)
    assert isinstance(data, Dataset) and data.q.shape == (10, 2) and data.tau.shape == (10, 2)


def test_cosine_trajectory_refuses_bounds_in_the_wrong_order():
    with pytest.raises(ValueError, match="q_max must not be below q_min"):
        CosineTrajectory(q_min=(0.0, 1.0), q_max=(1.0, 0.5), omega=(1.0, 1.0), phi=(0.0, 0.0))
