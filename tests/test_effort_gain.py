"""Per-joint effort gains identified with the consistent fit (robodyn.models.rigid_body_gain).

The plant is the two-link URDF arm of test_consistent (with friction), its own URDF the prior:
on efforts in N·m the gains are 1; on efforts scaled by known gains (one sign-flipped) they
are recovered, and the model's torques for the log are in the log's units.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd
from robodyn.models import rigid_body_consistent, rigid_body_gain
from robodyn.models.rigid_body import RigidBody
from robodyn.models.rigid_body_gain import EffortGainWarning
import test_consistent
from test_consistent import PAPER, exact_data

arm = test_consistent.arm  # the fixture, shared with test_consistent

GAINS = np.array([0.02, -0.5])  # the log's effort units per N·m; the elbow's sign is flipped
NOISE = 0.02  # the measured torque's noise, a fraction of each joint's RMS torque


def noisy(data: rd.Dataset, seed: int = 1) -> rd.Dataset:
    rng = np.random.default_rng(seed)
    tau = data.tau + NOISE * np.std(data.tau, axis=0) * rng.standard_normal(data.tau.shape)
    return rd.Dataset(data.t, data.q, tau)


def held_out_error(model, test: rd.Dataset) -> np.ndarray:
    """Relative RMS error of the model's torque for the log against the log's torque input, per joint."""
    tau_hat, tau = model.predict_torque(test), model.torque_input(test)
    return np.linalg.norm(tau_hat - tau, axis=0) / np.linalg.norm(tau, axis=0)


def test_on_efforts_in_newton_metres_the_gains_are_one_and_the_fit_unchanged(arm):
    data = exact_data(arm)
    with warnings.catch_warnings():
        warnings.simplefilter("error", EffortGainWarning)
        with_gain = RigidBody(robot=arm, **PAPER).fit(data)
    without = RigidBody(robot=arm, effort_gain=False, **PAPER).fit(data)
    # exact data and the plant's own URDF: the data and the prior agree, the gains are 1 to rounding
    np.testing.assert_allclose(with_gain.effort_gain_, 1.0, rtol=1e-7)
    scale = np.abs(without.base_parameters_).max()
    np.testing.assert_allclose(with_gain.base_parameters_, without.base_parameters_, atol=1e-7 * scale)
    # noisy: 1 within the noise (the gain's error is far below the noise's share of the torque)
    log = noisy(data)
    with_gain = RigidBody(robot=arm, **PAPER).fit(log)
    without = RigidBody(robot=arm, effort_gain=False, **PAPER).fit(log)
    assert np.all(np.abs(with_gain.effort_gain_ - 1.0) < NOISE)
    np.testing.assert_allclose(with_gain.predict_torque(log), without.predict_torque(log),
                               atol=NOISE * np.std(log.tau, axis=0).max())


def test_known_gains_and_a_flipped_sign_are_recovered_with_one_warning_per_joint(arm):
    data = noisy(exact_data(arm, T=20.0))
    recorded = rd.Dataset(data.t, data.q, data.tau * GAINS)
    cut = int(0.75 * data.N)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = RigidBody(robot=arm, **PAPER).fit(recorded.slice(0, cut))
    said = [str(w.message) for w in caught if issubclass(w.category, EffortGainWarning)]
    assert len(said) == 1 and "identified effort gain of joints shoulder " in said[0]  # one line for both
    assert re.search(r"elbow -[0-9.]+ \(negative: its sign is flipped", said[0]) and "N.m" in said[0]
    np.testing.assert_allclose(model.effort_gain_, GAINS, rtol=0.03)  # a few %, the noise's order
    plain = RigidBody(robot=arm, effort_gain=False, **PAPER).fit(data.slice(0, cut))  # the unscaled fit
    scaled_error = held_out_error(model, recorded.slice(cut, data.N))
    plain_error = held_out_error(plain, data.slice(cut, data.N))
    assert np.all(scaled_error <= plain_error + NOISE)  # relative errors: within the noise's share
    # the physics stays N·m: M(q) of the scaled fit is the unscaled fit's within the noise's share
    q = data.q[:: 50]
    np.testing.assert_allclose(model.inertia(q), plain.inertia(q), atol=5 * NOISE * np.abs(plain.inertia(q)).max())


def test_the_alternation_lowers_its_objective_at_every_step(arm, monkeypatch):
    data = noisy(exact_data(arm))
    recorded = rd.Dataset(data.t, data.q, data.tau * GAINS)
    # start far from the answer (the URDF regression's gains times 3 and 1/3: not a global rescale,
    # which φ would absorb): every step must still go down
    start = rigid_body_gain.initial_gains
    monkeypatch.setattr(rigid_body_consistent, "initial_gains", lambda urdf, w: [3.0, 1 / 3] * start(urdf, w))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EffortGainWarning)
        model = RigidBody(robot=arm, **PAPER).fit(recorded)
    history = np.asarray(model.gain_history_)
    assert len(history) >= 3
    assert np.all(np.diff(history) <= 1e-7 * history[0])  # the solver's tolerance
    assert history[-1] < 0.5 * history[0]
    # (from so bad a start the alternation crawls along the valley of the ratio of the gains within
    # its passes: the URDF regression's start is what makes the gains come out right, test above)


def test_the_models_torque_for_the_log_is_in_the_logs_units_and_its_physics_in_newton_metres(arm):
    data = exact_data(arm)
    recorded = rd.Dataset(data.t, data.q, data.tau * GAINS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EffortGainWarning)
        model = RigidBody(robot=arm, **PAPER).fit(recorded)
    plain = RigidBody(robot=arm, **PAPER).fit(data)
    big = np.abs(recorded.tau).max(axis=0)
    assert np.all(np.abs(model.predict_torque(recorded) - model.torque_input(recorded)).max(axis=0) < 1e-6 * big)
    np.testing.assert_allclose(model.torque_input(recorded), plain.torque_input(data) * GAINS, rtol=1e-12)
    q, qd = data.q[::40], np.gradient(data.q, data.Tp, axis=0)[::40]
    np.testing.assert_allclose(model.bias(q, qd), plain.bias(q, qd), atol=1e-5 * np.abs(plain.bias(q, qd)).max())
    # the one-step prediction divides the log's efforts by the gains: the forward dynamics see N·m
    np.testing.assert_allclose(model.predict(recorded), plain.predict(data), atol=1e-6)


def test_effort_gains_are_saved_and_older_files_load_with_theirs(arm, tmp_path):
    data = exact_data(arm)
    recorded = rd.Dataset(data.t, data.q, data.tau * GAINS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EffortGainWarning)
        model = RigidBody(robot=arm, **PAPER).fit(recorded)
    path = Path(arm.path).parent / "gain_round_trip.npz"  # beside its URDF
    model.save(path)
    loaded = rd.load_model(path)
    np.testing.assert_array_equal(loaded.effort_gain_, model.effort_gain_)
    np.testing.assert_allclose(loaded.predict_torque(recorded), model.predict_torque(recorded), rtol=1e-12)
    arrays, state = model.to_state()
    params = model.get_params()
    old = {k: v for k, v in arrays.items() if k != "effort_gain"}
    none = RigidBody.from_state(params, old, state, n=2, Tp=data.Tp, source=str(path))
    np.testing.assert_array_equal(none.effort_gain_, [1.0, 1.0])  # before effort scales: gains 1
    scaled = RigidBody.from_state(params, {**old, "effort_scale": np.array([2.0, -4.0])}, state, n=2, Tp=data.Tp,
                                  source=str(path))
    np.testing.assert_array_equal(scaled.effort_gain_, [0.5, -0.25])  # N·m per unit: the gain is its inverse


def test_a_given_scale_fixes_the_gain_and_no_effort_gain_switches_it_off(arm):
    data = exact_data(arm)
    recorded = rd.Dataset(data.t, data.q, data.tau * GAINS)
    given = RigidBody(robot=arm, effort_scale=tuple(1.0 / GAINS), **PAPER).fit(recorded)
    np.testing.assert_allclose(given.effort_gain_, GAINS, rtol=1e-12)
    assert not hasattr(given, "gain_history_")  # given, not identified
    off = RigidBody(robot=arm, effort_gain=False, **PAPER)
    with pytest.warns(rd.models.rigid_body_consistent.EffortWarning):  # the old check speaks instead
        off.fit(recorded)
    np.testing.assert_array_equal(off.effort_gain_, [1.0, 1.0])
    with pytest.raises(rd.errors.SettingsError, match="effort_gain"):
        RigidBody(robot=arm, effort_gain="yes").fit(data)


def test_the_command_line_identifies_gains_by_default_and_takes_no_effort_gain(arm, tmp_path, capsys):
    from robodyn import cli

    folder = Path(arm.path).parent
    data = exact_data(arm)
    rd.Dataset(data.t, data.q, data.tau * GAINS).save(folder / "scaled.npz")
    common = ["train", "--model", "rigid-body", "--robot", str(arm.path), "--data", str(folder / "scaled.npz"),
              "--discretisation", "paper"]
    assert cli.main([*common, "--out", str(folder / "gain.npz")]) == 0
    said = capsys.readouterr()
    said = said.out + said.err
    assert said.count("identified effort gain") == 1 and "identified effort gain of joints shoulder " in said  # one line
    np.testing.assert_allclose(rd.load_model(folder / "gain.npz").effort_gain_, GAINS, rtol=1e-6)
    assert cli.main([*common, "--no-effort-gain", "--out", str(folder / "off.npz")]) == 0
    np.testing.assert_array_equal(rd.load_model(folder / "off.npz").effort_gain_, [1.0, 1.0])
    assert cli.main(["train", "--model", "pd-niim", "--data", str(folder / "scaled.npz"), "--no-effort-gain",
                     "--out", str(tmp_path / "bad.npz")]) == 2
    assert not (tmp_path / "bad.npz").exists()


def test_a_gain_the_urdfs_torque_says_little_about_is_held_at_one_unless_plainly_not_newton_metres():
    from robodyn.models.rigid_body_consistent import MIN_SHARE, PLAUSIBLE_GAIN
    from robodyn.models.rigid_body_gain import identifiable

    start = np.array([0.02, 1.3, 0.1, -1.0, 2.0, 5.0])  # the URDF regression's gains
    shares = np.array([0.8, 0.1, 0.1, 0.1, 0.1, 0.9])  # of each effort's RMS the URDF's rigid torque carries
    weights = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])  # the last joint has no recorded effort
    # the joints the URDF's torque explains (shares >= MIN_SHARE) decide: the first is plainly not
    # N·m (0.02), so the log is in other units and every fitted joint's gain is identified
    rule = (MIN_SHARE, PLAUSIBLE_GAIN)
    assert identifiable(start, shares, weights, *rule).tolist() == [True, True, True, True, True, False]
    # a well-explained joint whose regression looks like N·m (1.3) is in the log's units too: freed
    # (held at 1 it was fitted as N·m; efforts as currents lost up to 20 points on the Panda's log)
    both = np.array([0.8, 0.8, 0.1, 0.1, 0.1, 0.9])
    assert identifiable(start, both, weights, *rule).tolist() == [True, True, True, True, True, False]
    # where every well-explained joint looks like N·m, the light joints stay at 1 even where their
    # unreliable regression says otherwise (their gain would trade against their drive terms)
    looks_nm = np.array([1.1, 1.3, 0.1, -1.0, 2.0, 5.0])
    assert identifiable(looks_nm, shares, weights, *rule).tolist() == [False] * 6
    # without the URDF check's shares: the joints plainly not N·m
    assert identifiable(start, None, weights, *rule).tolist() == [True, False, True, True, False, False]


def test_the_one_step_on_a_log_with_some_efforts_divides_them_by_the_gains(arm):
    from robodyn.protocols.partial_effort import partial_prediction

    data = exact_data(arm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EffortGainWarning)
        model = RigidBody(robot=arm, **PAPER).fit(rd.Dataset(data.t, data.q, data.tau * GAINS))
    plain = RigidBody(robot=arm, **PAPER).fit(data)
    only = {"effort_joints": [1]}  # the elbow's effort recorded, the shoulder's not
    recorded = rd.Dataset(data.t, data.q, data.tau * GAINS * [0.0, 1.0], meta=only)
    in_newton = rd.Dataset(data.t, data.q, data.tau * [0.0, 1.0], meta=only)
    np.testing.assert_allclose(partial_prediction(model, recorded)[:, 1], partial_prediction(plain, in_newton)[:, 1],
                               atol=1e-6)


def test_a_log_on_which_the_conic_solvers_first_factorisation_fails_is_still_fitted(arm):  # noqa: F811
    # a noisy log with a halved and a sign-flipped doubled effort: Clarabel's factorisation fails at
    # its default regularisation (cvxpy 1.9, clarabel 0.11) and the retry of consistent._run solves it
    data = exact_data(arm, T=20.0)
    rng = np.random.default_rng(0)
    log = rd.Dataset(data.t, data.q + 1e-4 * rng.standard_normal(data.q.shape),
                     data.tau * [0.5, -2.0] + 0.05 * rng.standard_normal(data.tau.shape),
                     qd=np.gradient(data.q, data.Tp, axis=0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EffortGainWarning)
        model = RigidBody(robot=arm).fit(log)
    assert model.consistent_["method"] != "closed form"  # the SDP ran
    assert np.all(np.linalg.eigvalsh(model.inertia(data.q[::100])) > 0)
    assert np.sign(model.effort_gain_[1]) == -1  # the flipped sign is found


def test_efforts_scaled_to_newton_metres_keep_the_measured_velocity_and_the_meta():
    # (scaled_efforts once built a new Dataset of t, q, tau: a model with a gain then predicted
    # from differences of q where the log had measured its velocity)
    from robodyn.models.rigid_body_consistent import scaled_efforts

    t = np.arange(5) * 0.01
    q = np.zeros((5, 2))
    data = rd.Dataset(t, q, np.ones((5, 2)), meta={"effort_joints": [0]}, qd=np.full((5, 2), 0.3))
    scaled = scaled_efforts(data, np.array([2.0, 1.0]))
    np.testing.assert_array_equal(scaled.tau[:, 0], 2.0)
    np.testing.assert_array_equal(scaled.qd, data.qd)
    assert scaled.meta == data.meta
