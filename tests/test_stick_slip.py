"""Stick–slip one-step prediction (``RigidBody(stick_slip=True)``, robodyn.models.stick_slip).

The implicit step is checked against its optimality conditions (on any PD M) and a closed
form (one joint). The physics: a joint at rest with a torque the friction holds stays exactly
where it is; one with a torque it cannot hold slides with the full Coulomb torque against its
new velocity; where the friction's sign does not change across the step, the prediction is
the explicit law's to rounding. The friction log of test_smooth_coulomb (planar arm,
fc = 0.8 / 0.5 N·m) provides the identified model.

Units: q rad, v rad/s, τ and Coulomb bounds N·m, M kg·m², Tp s.
"""

from __future__ import annotations

import numpy as np
import pytest

import robodyn as rd
from robodyn.data import Dataset
from robodyn.errors import SettingsError
from robodyn.evaluation import evaluate
from robodyn.models.rigid_body import RigidBody
from robodyn.models.stick_slip import coulomb_step
from robodyn.protocols import partial_prediction
from test_smooth_coulomb import TP, _log


def _random_pd(rng, K: int, m: int) -> np.ndarray:
    """K random SPD matrices with eigenvalues in [0.2, 3] (kg·m²)."""
    Q = np.linalg.qr(rng.normal(size=(K, m, m)))[0]
    return np.einsum("kij,kj,klj->kil", Q, rng.uniform(0.2, 3.0, (K, m)), Q)


def test_one_joint_is_the_soft_threshold():
    v_free, m, Tp = np.array([[0.3], [-0.3], [0.01], [-0.02], [0.0]]), 2.0, 0.01
    plus, minus = np.array([4.0]), np.array([6.0])  # Tp·fc/m: 0.02 against positive, 0.03 against negative motion
    M = np.full((5, 1, 1), m)
    v = coulomb_step(M, v_free, Tp, plus, minus)[:, 0]
    np.testing.assert_allclose(v, [0.28, -0.27, 0.0, 0.0, 0.0], rtol=0, atol=1e-15)


def test_the_step_meets_its_optimality_conditions_on_coupled_joints():
    rng = np.random.default_rng(3)
    K, m, Tp = 400, 5, 0.01
    M = _random_pd(rng, K, m)
    v_free = rng.normal(0.0, 0.05, (K, m))
    plus, minus = rng.uniform(0.5, 5.0, m), rng.uniform(0.5, 5.0, m)
    v = coulomb_step(M, v_free, Tp, plus, minus)
    f = np.einsum("kij,kj->ki", M, v_free - v) / Tp  # the Coulomb torque the step applied, N·m
    tol = 1e-8 * np.max(np.abs(plus) + np.abs(minus))
    up, down, still = v > 0, v < 0, v == 0
    assert up.any() and down.any() and still.any()  # every case occurs
    np.testing.assert_allclose(f[up], np.broadcast_to(plus, f.shape)[up], rtol=0, atol=tol)
    np.testing.assert_allclose(f[down], -np.broadcast_to(minus, f.shape)[down], rtol=0, atol=tol)
    assert np.all(f[still] <= np.broadcast_to(plus, f.shape)[still] + tol)
    assert np.all(f[still] >= -np.broadcast_to(minus, f.shape)[still] - tol)


def test_without_friction_the_step_is_the_free_one():
    rng = np.random.default_rng(4)
    M, v_free = _random_pd(rng, 50, 3), rng.normal(size=(50, 3))
    np.testing.assert_array_equal(coulomb_step(M, v_free, 0.01, np.zeros(3), np.zeros(3)), v_free)


@pytest.fixture(scope="module")
def model():
    return RigidBody(robot="planar2", discretisation="zoh", coulomb_column="smooth", stick_slip=True).fit(_log(0))


def _at_rest(model, extra: np.ndarray, N: int = 50) -> Dataset:
    """N samples standing exactly still at q0 with τ = the model's torque at rest + ``extra``."""
    q0 = np.array([0.3, -0.6])
    q = np.tile(q0, (N, 1))
    tau = np.tile(model.bias(q0, np.zeros(2)) + extra, (N, 1))
    return Dataset(np.arange(N) * TP, q, tau, {})


def test_a_torque_the_friction_holds_moves_nothing(model):
    plus, minus = model.coulomb_bounds()
    assert np.all(plus > 0.3) and np.all(minus > 0.3)  # identified (0.8 / 0.5 in the data)
    rest = _at_rest(model, 0.6 * np.array([plus[0], -minus[1]]))
    np.testing.assert_array_equal(model.predict(rest), rest.q[2:])
    # the law at the present velocity (0 here: no Coulomb torque) lets the torque accelerate it
    model.stick_slip = False
    try:
        moved = np.abs(model.predict(rest) - rest.q[2:]).max()
    finally:
        model.stick_slip = True
    assert moved > 1e-7


def test_a_torque_above_the_friction_slides_against_the_full_coulomb_torque(model):
    plus, minus = model.coulomb_bounds()
    extra = np.array([1.5 * plus[0], 0.0])  # joint 1 breaks away; joint 2 is held
    rest = _at_rest(model, extra)
    q_next = model.predict(rest)
    v = (q_next - rest.q[1:-1]) / TP
    assert np.all(v[:, 0] > 0) and np.all(v[:, 1] == 0)
    # the step's momentum balance at the velocity the step ends with: M (v⁺ − 0) = Tp (τ − h − f),
    # f₁ = fc⁺ (joint 1 slides forward), h the torque without Coulomb at the step's mean velocity ("zoh")
    q_k = rest.q[1:-1]
    M = model.inertia(q_k)
    h = model.bias_without_coulomb(q_k, 0.5 * v)
    balance = np.einsum("kij,kj->ki", M, v) / TP - (rest.tau[1:-1] - h)
    np.testing.assert_allclose(balance[:, 0], -plus[0], rtol=1e-6)
    assert np.all(np.abs(balance[:, 1]) <= minus[1] + 1e-9)


def test_where_the_friction_keeps_its_sign_the_prediction_is_the_laws():
    data = _log(0)
    law = RigidBody(robot="planar2", discretisation="paper", coulomb_column="sign").fit(data)
    explicit = law.predict(data)
    law.stick_slip = True
    implicit = law.predict(data)
    q = data.q
    backward, ahead = (q[1:-1] - q[:-2]) / TP, (explicit - q[1:-1]) / TP
    kept = np.all((np.sign(backward) == np.sign(ahead)) & (backward != 0), axis=1)
    assert kept.mean() > 0.5
    np.testing.assert_allclose(implicit[kept], explicit[kept], rtol=0, atol=1e-12)
    assert np.abs(implicit[~kept] - explicit[~kept]).max() > 1e-9  # where it flips, it differs


def test_effort_rows_only_are_held_too(model):
    plus, _ = model.coulomb_bounds()
    rest = _at_rest(model, np.array([0.5 * plus[0], 0.0]))
    tau = rest.tau.copy()
    tau[:, 1] = 0.0
    part = Dataset(rest.t, rest.q, tau, {"effort_joints": [0]})
    predicted = partial_prediction(model, part)
    np.testing.assert_array_equal(predicted[:, 0], rest.q[2:, 0])
    assert np.all(np.isnan(predicted[:, 1]))
    scores = evaluate(model, part, free_run=False, inertia=False)
    assert scores["Qav_deg"][0] == 0.0


def test_the_setting_is_kept_in_the_model_file_and_checked(model, tmp_path):
    path = tmp_path / "rb.npz"
    model.save(path)
    loaded = rd.load_model(path)
    assert loaded.stick_slip is True
    data = _log(1)
    np.testing.assert_array_equal(loaded.predict(data), model.predict(data))
    with pytest.raises(SettingsError, match="stick_slip must be True or False"):
        RigidBody(robot="planar2", stick_slip="yes").fit(data)
    with pytest.raises(SettingsError, match="no stick_slip"):
        rd.Hybrid(rigid_body=RigidBody(robot="planar2", stick_slip=True)).fit(data)


def test_the_samples_are_taken_a_chunk_at_a_time_with_the_same_result(model):
    from robodyn.models.stick_slip import stick_slip_gamma

    data = _log(1)
    q, Tp = data.q, data.Tp
    q_k, backward, tau = q[1:-1], (q[1:-1] - q[:-2]) / Tp, 0.5 * (data.tau[1:-1] + data.tau[:-2])
    whole = stick_slip_gamma(model, q_k, backward, backward, tau, Tp)
    np.testing.assert_array_equal(stick_slip_gamma(model, q_k, backward, backward, tau, Tp, chunk=777), whole)
