"""The Lagrangian model: exact Jacobians, physics by construction, recovery of a known arm.

Units: q in rad, q̇ in rad/s, q̈ and γ in rad/s², τ in N·m, M in kg·m², V and energies
in J, Tp and t in s.
"""

from __future__ import annotations

import numpy as np
import pytest
from planar_episodes import episodes

import robodyn as rd
from robodyn.errors import SettingsError
from robodyn.evaluation import naive_prediction, quality_indexes
from robodyn.models import load_model
from robodyn.models.episodes import episode_signals
from robodyn.models.lagrangian import Lagrangian

H = 1e-6


@pytest.fixture(scope="module")
def short():
    return episodes(rd.robots.planar2(viscous=0.2, coulomb=0.1), 2, 5, T=0.2)


def random_model(data, seed=0, scale=0.5, **settings) -> Lagrangian:
    """A Lagrangian 'fitted' without epochs, then given random weights."""
    model = Lagrangian(epochs=0, **settings).fit(data)
    model.weights_ = model.weights_ + scale * np.random.default_rng(seed).standard_normal(model.weights_.size)
    return model


@pytest.mark.parametrize("target, features, friction, discretisation", [
    ("torque", "trig", "viscous+coulomb", "paper"),
    ("acceleration", "trig", "viscous", "zoh"),
    ("torque", "raw", "coulomb", "zoh"),
    ("acceleration", "raw", "none", "paper"),
])
def test_full_residual_jacobian_matches_central_differences(target, features, friction, discretisation, short):
    """The Jacobian holds the mixed second derivatives of L (Coriolis) and V (gravity)."""
    model = random_model(short, hidden=(4, 3), hidden_potential=(3,), target=target, features=features,
                         friction_law=friction, coulomb_velocity=0.3, discretisation=discretisation)
    s = episode_signals(short, discretisation)
    w = model.weights_
    r, J = model._residual(w, s, True)
    numeric = np.stack([(model._residual(w + H * e, s, False)[0] - model._residual(w - H * e, s, False)[0])
                        / (2 * H) for e in np.eye(w.size)], axis=-1)
    np.testing.assert_allclose(J, numeric, atol=1e-7 * max(1.0, np.abs(J).max()))


@pytest.fixture(scope="module")
def model(short):
    return random_model(short, seed=3, scale=0.8, hidden=(6, 5), hidden_potential=(5,))


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(8)
    return rng.uniform(-np.pi, np.pi, (20, 2)), rng.uniform(-2, 2, (20, 2))


def test_inertia_and_bias_is_inertia_and_bias_from_one_evaluation(model, states, monkeypatch):
    """The plant's per-step call: M and bias bit for bit as apart, the networks run once."""
    from robodyn.protocols import ModelPlant

    q, qd = states
    M, h = model.inertia_and_bias(q, qd)
    np.testing.assert_array_equal(M, model.inertia(q))
    np.testing.assert_array_equal(h, model.bias(q, qd))
    M1, h1 = model.inertia_and_bias(q[3], qd[3])
    assert M1.shape == (2, 2) and h1.shape == (2,)
    np.testing.assert_array_equal(M1, model.inertia(q[3]))
    np.testing.assert_array_equal(h1, model.bias(q[3], qd[3]))
    calls = []
    terms = model._terms
    monkeypatch.setattr(model, "_terms", lambda *a: calls.append(1) or terms(*a))
    tau = np.array([0.3, -0.2])
    qdd = ModelPlant(model).forward_dynamics(q[3], qd[3], tau)
    assert len(calls) == 1
    np.testing.assert_allclose(M1 @ qdd + h1, tau, rtol=1e-12, atol=1e-12)


def test_inertia_is_symmetric_positive_definite_and_its_derivative_exact(model, states):
    q, qd = states
    M = model.inertia(q)
    np.testing.assert_allclose(M, M.transpose(0, 2, 1), atol=1e-14 * np.abs(M).max())
    assert np.all(np.linalg.eigvalsh(M)[:, 0] > 0)
    dM = model.inertia_derivative(q)
    for k in range(2):
        e = np.zeros(2)
        e[k] = H
        np.testing.assert_allclose(dM[:, k], (model.inertia(q + e) - model.inertia(q - e)) / (2 * H), atol=1e-7)


def test_mdot_minus_two_c_is_skew_symmetric(model, states):
    q, qd = states
    Mdot = (model.inertia(q + H * qd) - model.inertia(q - H * qd)) / (2 * H)  # along q̇
    S = Mdot - 2 * model.coriolis(q, qd)
    np.testing.assert_allclose(S, -S.transpose(0, 2, 1), atol=1e-7 * max(1.0, np.abs(Mdot).max()))
    assert np.abs(S).max() > 1e-3  # not trivially zero


def test_gravity_is_the_gradient_of_the_potential(model, states):
    q, _ = states
    G = model.gravity(q)
    numeric = np.stack([(model.potential_energy(q + H * e) - model.potential_energy(q - H * e)) / (2 * H)
                        for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(G, numeric, atol=1e-7 * max(1.0, np.abs(G).max()))


def test_bias_is_coriolis_times_velocity_plus_gravity_plus_friction(short, states):
    q, qd = states
    model = random_model(short, seed=1, friction_law="viscous+coulomb", hidden=(5,), hidden_potential=(4,))
    C = model.coriolis(q, qd)
    expected = np.einsum("nij,nj->ni", C, qd) + model.gravity(q) + model.friction(qd)
    np.testing.assert_allclose(model.bias(q, qd), expected, atol=1e-10)
    assert np.all(model.friction(qd) * qd >= 0)  # the torque that overcomes friction: it opposes motion
    np.testing.assert_allclose(model.forward_dynamics(q, qd, model.bias(q, qd)), 0.0, atol=1e-9)


def test_energy_is_conserved_without_torque_and_friction(model):
    """RK4 with a fine step, several starts at once: the energy drifts by ~dt⁴ only."""
    rng = np.random.default_rng(2)
    q, qd = rng.uniform(-1, 1, (6, 2)), rng.uniform(-1.5, 1.5, (6, 2))
    zero = np.zeros_like(q)

    def energy(q, qd):
        return model.kinetic_energy(q, qd) + model.potential_energy(q)

    def f(q, qd):
        return qd, model.forward_dynamics(q, qd, zero)

    E0, dt, drift, kinetic = energy(q, qd), 4e-3, 0.0, 0.0
    for _ in range(400):  # 1.6 s
        k1 = f(q, qd)
        k2 = f(q + dt / 2 * k1[0], qd + dt / 2 * k1[1])
        k3 = f(q + dt / 2 * k2[0], qd + dt / 2 * k2[1])
        k4 = f(q + dt * k3[0], qd + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd = qd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        drift = max(drift, np.abs(energy(q, qd) - E0).max())
        kinetic = max(kinetic, model.kinetic_energy(q, qd).max())
    assert kinetic > 0.1 * np.abs(E0).max()  # the arm did move
    assert drift < 1e-5 * max(kinetic, np.abs(E0).max())  # a wrong C drifts by O(1)


@pytest.fixture(scope="module")
def identified():
    arm = rd.robots.planar2()
    data = episodes(arm, 5, 0)
    model = Lagrangian(hidden=(8,), hidden_potential=(8,), epochs=25, stride=2, discretisation="zoh", seed=1)
    return arm, model.fit(data[:4], validation=data[4:]), episodes(arm, 1, 99)[0]


def test_the_planar_arm_is_recovered_from_a_few_episodes(identified):
    arm, model, held_out = identified
    q = held_out.q[::10]
    M = model.inertia(q)
    error = np.linalg.norm(M - arm.inertia(q), axis=(1, 2)) / np.linalg.norm(arm.inertia(q), axis=(1, 2))
    assert np.median(error) < 0.03
    ours = np.array(quality_indexes(model.predict(held_out), held_out.q[2:])["Qav_deg"])
    naive = np.array(quality_indexes(naive_prediction(held_out), held_out.q[2:])["Qav_deg"])
    assert np.all(ours < 0.5 * naive)
    np.testing.assert_allclose(model.gravity(q), arm.gravity(q), atol=0.05 * np.abs(arm.gravity(q)).max())


def test_save_and_load_give_identical_predictions(short, tmp_path):
    model = random_model(short, scale=0.1, friction_law="viscous+coulomb", target="acceleration", hidden=(4,),
                         hidden_potential=(3,))
    model.save(tmp_path / "lagrangian.npz")
    loaded = load_model(tmp_path / "lagrangian.npz")
    assert type(loaded) is Lagrangian and loaded.get_params() == model.get_params()
    np.testing.assert_array_equal(loaded.predict(short[1]), model.predict(short[1]))
    np.testing.assert_array_equal(loaded.coriolis(short[1].q, short[1].q), model.coriolis(short[1].q, short[1].q))


@pytest.mark.parametrize("setting, value", [("friction_law", "dry"), ("target", "jerk"), ("coulomb_velocity", 0.0),
                                            ("coulomb_velocity", True), ("hidden_potential", (2, -1)),
                                            ("features", None), ("stride", 1.5)])
def test_bad_settings_are_refused_by_name(setting, value, short):
    with pytest.raises(SettingsError, match=setting):
        Lagrangian(**{setting: value}).fit(short)


def test_evaluate_scores_the_model_beside_its_floors(short):
    robot = rd.robots.planar2(viscous=0.2, coulomb=0.1)  # the robot that made `short`
    model = random_model(short, scale=0.05, target="acceleration", hidden=(4,), hidden_potential=(3,))
    data = short[0]
    scores = rd.evaluate(model, data, robot=robot)
    assert scores["model"] == "Lagrangian" and len(scores["Qav_deg"]) == 2
    # each score is the quantity it names, recomputed here from the model and the data (rel
    # 1e-9: the same formulas rounded in another order, ~1e-15 apart)
    q_k = data.q[1:-1]
    cond = np.linalg.cond(model.inertia(q_k))  # 2-norm, of the model's M at the predicted samples
    assert scores["condition_number"]["max"] == pytest.approx(cond.max(), rel=1e-9)
    assert scores["condition_number"]["median"] == pytest.approx(np.median(cond), rel=1e-9)
    assert scores["target_error"]["unit"] == "rad/s²"
    error = model.predict_target(data) - model.true_target(data)
    np.testing.assert_allclose(scores["target_error"]["rms"], np.sqrt(np.mean(error**2, axis=0)), rtol=1e-9)
    naive = np.rad2deg(np.abs(data.q[2:] - 2 * q_k + data.q[:-2]))  # q(k+1) against 2q(k) − q(k−1)
    np.testing.assert_allclose(scores["naive"]["Qav_deg"], naive.mean(axis=0), rtol=1e-9)
    M, M_true = model.inertia(data.q), robot.inertia(data.q)
    frobenius = np.linalg.norm(M - M_true, axis=(1, 2)) / np.linalg.norm(M_true, axis=(1, 2))
    assert scores["inertia"]["data"]["rel_frobenius_error"]["median"] == pytest.approx(np.median(frobenius), rel=1e-9)
    # and what the physics fixes: the robot that made the data is its own dynamics, to the
    # discretisation's O(Tp²) error (0.14 / 0.29 % of the torque here), far inside the
    # untrained model's (85 %) and the naive predictor's error
    assert np.all(np.array(scores["oracle_torque_rel_rms_pct"]) < 1.0)
    assert np.all(np.array(scores["oracle"]["Qav_deg"]) < 0.25 * np.array(scores["naive"]["Qav_deg"]))
