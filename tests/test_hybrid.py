"""The hybrid model: rigid-body model plus a bounded residual network on its torque.

Units: q in rad, q̇ in rad/s, τ in N·m, Tp in s.

The simulated plants are the planar arm with viscous and Coulomb friction, which the
rigid-body model carries exactly, and the same arm with a Stribeck term on top (a test-only
wrapper), which it cannot carry.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn as rd
from robodyn.errors import DataError, SettingsError
from robodyn.lm import LMSettings
from robodyn.models.hybrid import Hybrid
from robodyn.models.mlp import MLP
from robodyn.models.residual import (JointResidualProblem, ResidualProblem, input_scaling, residual,
                                     scaled_inputs)
from robodyn.protocols import torque_error
from robodyn.robots.base import Robot

from planar_episodes import excitation

#: the drive friction of the plants (the rigid-body model has viscous and Coulomb columns)
VISCOUS, COULOMB = [0.3, 0.2], [0.5, 0.3]
#: the Stribeck term the rigid-body model lacks: extra breakaway torque, N·m, and its speed
STRIBECK, STRIBECK_SPEED = np.array([3.0, 1.5]), 0.5


class StribeckArm(Robot):
    """The planar arm with friction ``F = F_arm − f_s exp(−(q̇/v_s)²) tanh(q̇/1e-3)``."""

    def __init__(self, inner):
        self.inner, self.n, self.name = inner, inner.n, inner.name

    @property
    def gravity_vector(self):
        return self.inner.gravity_vector

    def describe(self):
        return self.inner.describe()

    def _inertia(self, q):
        return self.inner._inertia(q)

    def _gravity(self, q):
        return self.inner._gravity(q)

    def _coriolis(self, q, qd):
        return self.inner._coriolis(q, qd)

    def _bias(self, q, qd):
        return self.inner._bias(q, qd)

    def _potential_energy(self, q):
        return self.inner._potential_energy(q)

    def _extra(self, qd):
        return -STRIBECK * np.exp(-((qd / STRIBECK_SPEED) ** 2)) * np.tanh(qd / 1e-3)

    def _friction(self, qd):
        return self.inner._friction(qd) + self._extra(qd)

    def forward_dynamics(self, q, qd, tau):  # the arm's fast path, with the extra friction as a torque
        if type(q) is np.ndarray and q.shape == (2,):
            return self.inner.forward_dynamics(q, qd, tau + self._extra(qd[None])[0])
        return super().forward_dynamics(q, qd, tau)


def _episodes(plant, arm, count, seed):
    rng = np.random.default_rng(seed)
    control = rd.SlidingMode(arm, switching="saturation")
    return [rd.simulate(plant, excitation(rng, period=3.0), control, T=3.0, progress=False) for _ in range(count)]


@pytest.fixture(scope="module")
def arm():
    return rd.robots.planar2(viscous=VISCOUS, coulomb=COULOMB)


@pytest.fixture(scope="module")
def stribeck_logs(arm):
    """Four training and two held-out episodes (other seeds) of the Stribeck plant."""
    plant = StribeckArm(arm)
    return _episodes(plant, arm, 4, 0), rd.join_episodes(_episodes(plant, arm, 2, 100))


@pytest.fixture(scope="module")
def plain_logs(arm):
    """The same from the plant the rigid-body model describes exactly."""
    return _episodes(arm, arm, 4, 0), rd.join_episodes(_episodes(arm, arm, 2, 100))


def _rigid_body():
    return rd.RigidBody(robot="planar2", discretisation="zoh")


@pytest.fixture(scope="module")
def fitted(stribeck_logs):
    train, _ = stribeck_logs
    return Hybrid(rigid_body=_rigid_body()).fit(train), _rigid_body().fit(train)


# -- the network's derivatives ------------------------------------------------------------------
@pytest.mark.parametrize("inputs, hidden", [(6, (5,)), (2, (4, 3))])
def test_residual_jacobian_matches_central_differences(inputs, hidden):
    rng = np.random.default_rng(3)
    net = MLP((inputs, *hidden, 2))
    x = rng.uniform(-1.2, 1.2, (7, inputs))
    bound, sigma = np.array([2.0, 0.5]), np.array([0.7, 0.3])
    problem = ResidualProblem(net, x, rng.standard_normal((7, 2)), bound, sigma, chunk_size=3)
    w = net.initial_weights(rng, output_scale=1.0)
    J = np.concatenate([problem.residuals(w, part, True)[1] for part in problem.parts])
    h = 1e-6
    numeric = np.empty_like(J)
    for p in range(w.size):
        step = np.zeros_like(w)
        step[p] = h
        plus = np.concatenate([problem.residuals(w + step, part, False)[0] for part in problem.parts])
        minus = np.concatenate([problem.residuals(w - step, part, False)[0] for part in problem.parts])
        numeric[..., p] = (plus - minus) / (2 * h)
    assert np.abs(J - numeric).max() <= 1e-7 * max(1.0, np.abs(J).max())


def test_weight_decay_enters_the_gradient_and_the_loss_alike():
    """½ d(loss·count)/dw = Jᵀe + ridge·w: the LM step and the accept test see one function."""
    rng = np.random.default_rng(4)
    net = MLP((3, 4, 1))
    x, target = rng.uniform(-1, 1, (20, 3)), rng.standard_normal((20, 1))
    problem = ResidualProblem(net, x, target, np.array([3.0]), np.array([1.0]), decay=0.1)
    w = net.initial_weights(rng, output_scale=1.0)
    _, Jte, loss = problem.normal_equations(w[None])
    assert loss[0] == pytest.approx(problem.loss(w[None])[0], rel=1e-12)
    h = 1e-6
    gradient = [(problem.loss((w + h * e)[None])[0] - problem.loss((w - h * e)[None])[0]) / (2 * h)
                for e in np.eye(w.size)]
    assert np.allclose(0.5 * np.array(gradient) * problem.count, Jte[0], rtol=1e-6, atol=1e-8)


def test_one_network_per_joint_is_a_batch_of_independent_problems_with_exact_gradients():
    """JointResidualProblem: problem b's loss and Jᵀe depend on w[b] alone, and Jᵀe is half the
    gradient of the summed squares (central differences of the loss)."""
    rng = np.random.default_rng(8)
    net = MLP((1, 4, 1))
    x, target = rng.uniform(-1, 1, (30, 3)), rng.standard_normal((30, 3))
    problem = JointResidualProblem(net, x, target, np.array([2.0, 1.0, 3.0]), np.array([1.0, 0.5, 2.0]),
                                   decay=0.01, chunk_size=7)
    w = np.stack([net.initial_weights(rng, output_scale=1.0) for _ in range(3)])
    JtJ, Jte, loss = problem.normal_equations(w)
    assert JtJ.shape == (3, net.n_params, net.n_params) and np.allclose(loss, problem.loss(w), rtol=1e-12)
    moved = w.copy()
    moved[1] += 0.3
    assert np.array_equal(problem.loss(moved)[[0, 2]], problem.loss(w)[[0, 2]])
    h = 1e-6
    for b in range(3):
        grad = []
        for e in np.eye(net.n_params):
            plus, minus = w.copy(), w.copy()
            plus[b] += h * e
            minus[b] -= h * e
            grad.append((problem.loss(plus)[b] - problem.loss(minus)[b]) / (2 * h))
        count = problem.problems[b].count
        assert np.allclose(0.5 * np.array(grad) * count, Jte[b], rtol=1e-6, atol=1e-8)


def test_the_residual_is_bounded_whatever_the_weights_and_inputs():
    rng = np.random.default_rng(5)
    raw = rng.uniform(-1, 1, (50, 4))
    centre, inverse = input_scaling(raw, 2)
    net = MLP((4, 8, 2))
    w = 50.0 * net.initial_weights(rng, output_scale=1.0)  # large weights: saturated units
    far = scaled_inputs(1e6 * rng.standard_normal((100, 4)), centre, inverse)
    bound = np.array([1.5, 0.2])
    assert np.abs(far).max() <= 1.25
    assert np.all(np.abs(residual(net, w, far, bound)) <= bound)


# -- what it buys on simulated logs -------------------------------------------------------------
def test_the_hybrid_beats_the_rigid_body_model_where_friction_is_unmodelled(stribeck_logs, fitted):
    """Measured (excitation seeds 0 and 5): the hybrid's held-out torque error is 0.48-0.59 of
    the rigid-body model's on both joints (2.7-2.9 % -> 1.4-1.6 %, 5.1-5.9 % -> 2.6-3.2 %);
    0.8 leaves room for other seeds."""
    _, held_out = stribeck_logs
    hybrid, rigid = fitted
    ours = np.array(torque_error(hybrid, held_out)["torque_rel_rms_pct"])
    theirs = np.array(torque_error(rigid, held_out)["torque_rel_rms_pct"])
    assert np.all(ours < 0.8 * theirs), (ours, theirs)
    assert hybrid.val_loss_ < hybrid.val_loss_rigid_body_


def test_with_nothing_unmodelled_the_hybrid_does_no_worse(plain_logs):
    """Measured (seeds 0 and 5): 0.91-1.00 of the rigid-body model's error (early stopping
    starts from r = 0); 1.05 allows for a held-out stretch unlike the validation one."""
    train, held_out = plain_logs
    hybrid = Hybrid(rigid_body=_rigid_body()).fit(train)
    ours = np.array(torque_error(hybrid, held_out)["torque_rel_rms_pct"])
    theirs = np.array(torque_error(_rigid_body().fit(train), held_out)["torque_rel_rms_pct"])
    assert np.all(ours <= 1.05 * theirs), (ours, theirs)


def test_its_inertia_is_the_rigid_body_models(stribeck_logs, fitted):
    _, held_out = stribeck_logs
    hybrid, rigid = fitted
    q = held_out.q[::20]
    assert np.array_equal(hybrid.inertia(q), rigid.inertia(q))
    assert np.all(np.linalg.eigvalsh(hybrid.inertia(q)) > 0)
    qd = np.gradient(held_out.q, held_out.Tp, axis=0)[::20]
    assert np.array_equal(hybrid.friction(qd), rigid.friction(qd))
    assert np.allclose(hybrid.bias(q, qd), rigid.bias(q, qd) + hybrid.residual_torque(q, qd), rtol=0, atol=1e-12)


def test_inverse_dynamics_is_inertia_times_acceleration_plus_bias(fitted):
    hybrid, _ = fitted
    rng = np.random.default_rng(6)
    q, qd, qdd = (rng.uniform(-1, 1, (5, 2)) for _ in range(3))
    expected = np.einsum("kij,kj->ki", hybrid.inertia(q), qdd) + hybrid.bias(q, qd)
    assert np.allclose(hybrid.inverse_dynamics(q, qd, qdd), expected, rtol=1e-13, atol=1e-12)
    assert hybrid.inverse_dynamics(q[0], qd[0], qdd[0]).shape == (2,)


def test_far_outside_the_training_region_the_residual_stays_within_its_bound(fitted):
    hybrid, _ = fitted
    rng = np.random.default_rng(7)
    q, qd = rng.uniform(-50, 50, (200, 2)), rng.uniform(-1e3, 1e3, (200, 2))
    r = hybrid.residual_torque(q, qd)
    assert np.all(np.isfinite(r)) and np.all(np.abs(r) <= hybrid.bound_)


# -- a model kind like the others ---------------------------------------------------------------
def test_a_saved_hybrid_reloads_bit_for_bit(fitted, stribeck_logs, tmp_path):
    hybrid, _ = fitted
    _, held_out = stribeck_logs
    hybrid.save(tmp_path / "h.npz")
    loaded = rd.load_model(tmp_path / "h.npz")
    assert type(loaded) is Hybrid and loaded.get_params().keys() == hybrid.get_params().keys()
    for method in ("predict", "predict_torque"):
        assert np.array_equal(getattr(loaded, method)(held_out), getattr(hybrid, method)(held_out))
    q, qd = held_out.q[:50], np.gradient(held_out.q, held_out.Tp, axis=0)[:50]
    assert np.array_equal(loaded.bias(q, qd), hybrid.bias(q, qd))
    assert np.array_equal(loaded.inertia(q), hybrid.inertia(q))
    loaded.save(tmp_path / "again.npz")
    first, second = np.load(tmp_path / "h.npz"), np.load(tmp_path / "again.npz")
    assert sorted(first.files) == sorted(second.files)
    for name in first.files:
        if name != "meta":
            assert np.array_equal(first[name], second[name]), name
    a, b = json.loads(str(first["meta"])), json.loads(str(second["meta"]))
    assert a["params"] == b["params"] and a["state"]["residual"] == b["state"]["residual"]
    assert a["state"]["rigid_body"]["base"] == b["state"]["rigid_body"]["base"]


def test_a_damaged_hybrid_file_is_refused(fitted, tmp_path):
    hybrid, _ = fitted
    hybrid.save(tmp_path / "h.npz")
    arrays = dict(np.load(tmp_path / "h.npz"))
    arrays["weights"] = arrays["weights"][:-1]
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(rd.ModelFileError, match="weights"):
        rd.load_model(tmp_path / "bad.npz")


def test_effort_joints_restrict_the_residual(stribeck_logs):
    train, held_out = stribeck_logs
    marked = [rd.Dataset(e.t, e.q, e.tau, meta={**e.meta, "effort_joints": [1]}) for e in train]
    hybrid = Hybrid(rigid_body=_rigid_body(), epochs=5).fit(marked)
    assert hybrid.effort_joints_.tolist() == [1] and hybrid.weights_.shape == (1, MLP((1, 16, 1)).n_params)
    r = hybrid.residual_torque(held_out.q, held_out.q)
    assert np.all(r[:, 0] == 0) and np.any(r[:, 1] != 0)
    with pytest.raises(DataError, match="effort_joints"):  # refused where the dataset is made, or at fit
        bad = [rd.Dataset(e.t, e.q, e.tau, meta={**e.meta, "effort_joints": [1, 0]}) for e in train]
        Hybrid(rigid_body=_rigid_body()).fit(bad)


def test_it_works_with_evaluate_and_computed_torque(fitted, stribeck_logs, arm):
    hybrid, _ = fitted
    train, _ = stribeck_logs
    scores = rd.evaluate(hybrid, train[0], robot=StribeckArm(arm), computed_torque=True, closed_loop=True)
    assert scores["model"] == "Hybrid" and scores["spd_fraction"] == 1.0
    assert np.all(np.isfinite(scores["Qav_deg"])) and np.all(np.array(scores["skill"]) < 1)
    assert np.all(np.array(scores["free_run"]["time_to_threshold_s"]) > 0)
    tracking = scores["control"]["model"]
    assert tracking["diverged_at_s"] is None and np.all(np.isfinite(tracking["max_error_deg"]))
    assert scores["inertia"] and "unavailable" not in scores
    assert scores["closed_loop"]["diverged_at_s"] is None
    controller = rd.ComputedTorque(hybrid)
    tau = controller.torque(0.0, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    assert np.allclose(tau, hybrid.bias(np.zeros(2), np.zeros(2)) + hybrid.friction(np.zeros(2))
                       - hybrid.friction(np.zeros(2)), atol=1e-12)


@pytest.mark.parametrize("settings, message", [
    (dict(), "robot=... or rigid_body="),
    (dict(robot="planar2", rigid_body=rd.RigidBody(robot="planar2")), "not both"),
    (dict(robot="planar2", inputs="positions"), "inputs"),
    (dict(robot="planar2", output_bound=0), "output_bound"),
    (dict(robot="planar2", val_fraction=1.0), "val_fraction"),
    (dict(robot="planar2", hidden=()), "hidden"),
])
def test_bad_settings_are_refused_with_the_fix(settings, message, stribeck_logs):
    train, _ = stribeck_logs
    with pytest.raises(SettingsError, match=message):
        Hybrid(**settings).fit(train)


def test_validation_data_and_a_validation_fraction_are_not_both_taken(stribeck_logs):
    train, held_out = stribeck_logs
    with pytest.raises(SettingsError, match="give one of them"):
        Hybrid(robot="planar2", val_fraction=0.2).fit(train, validation=held_out)


def test_it_is_a_kind_of_the_package_and_the_registry():
    from robodyn.models import CLI_NAMES, MODEL_KINDS

    assert rd.Hybrid is Hybrid and MODEL_KINDS["Hybrid"] is Hybrid and CLI_NAMES["hybrid"] == "Hybrid"


def test_epochs_given_twice_disagreeing_are_refused(stribeck_logs):
    train, _ = stribeck_logs
    with pytest.raises(SettingsError, match="disagree"):
        Hybrid(robot="planar2", epochs=3, lm=LMSettings(epochs=4)).fit(train)
