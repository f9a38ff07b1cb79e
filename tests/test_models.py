"""NIIM and IIM as estimators: learning, prediction formulas, files, refusals."""

import copy
import json
import warnings

import numpy as np
import pytest

import robodyn as rd
from robodyn.errors import ModelFileError
from robodyn.models import SingularInertiaWarning
from robodyn.trajectories import CosineTrajectory


@pytest.fixture(scope="module")
def planar_data():
    robot = rd.robots.planar2()
    controller = rd.SlidingMode(robot, switching="saturation", K=2.0, boundary=0.5)
    train = rd.simulate(robot, CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1),
                                                phi=(0.0, 0.5)), controller, T=10)
    test = rd.simulate(robot, CosineTrajectory(q_min=(-0.8, -1.2), q_max=(0.9, 1.3), omega=(1.1, 2.5),
                                               phi=(0.3, 1.0)), controller, T=10)
    return robot, train, test


@pytest.fixture(scope="module")
def fitted(planar_data):
    _, train, _ = planar_data
    return {cls.kind: cls(seed=0, epochs=150, progress=False).fit(train) for cls in (rd.NIIM, rd.IIM)}


@pytest.mark.parametrize("kind", ["NIIM", "IIM"])
def test_training_fits_far_below_the_naive_floor(planar_data, fitted, kind):
    _, train, test = planar_data
    model = fitted[kind]
    on_train = rd.evaluate(model, train)
    # a working fit: one-step error two orders below the naive predictor on the training data
    assert np.all(np.asarray(on_train["Qav_deg"]) < 0.05 * np.asarray(on_train["naive"]["Qav_deg"]))
    assert model.n_iter_.tolist() == [150, 150]
    # Levenberg-Marquardt accepts only steps that lower the loss
    history = model.loss_history_[:, :151]
    assert np.all(np.diff(history, axis=1) <= 0)
    assert np.all(history[:, -1] < 1e-2 * history[:, 0])


def test_iim_generalises_to_a_new_trajectory_on_the_planar_arm(planar_data, fitted):
    _, _, test = planar_data
    scores = rd.evaluate(fitted["IIM"], test)
    assert np.all(np.asarray(scores["Qav_deg"]) < 0.6 * np.asarray(scores["naive"]["Qav_deg"]))
    # the oracle (true M, H) is the better floor; the naive one is known and stated
    assert np.all(np.asarray(scores["oracle"]["Qav_deg"]) < np.asarray(scores["naive"]["Qav_deg"]))


def test_niim_prediction_is_eq7(planar_data, fitted):
    _, _, test = planar_data
    model = fitted["NIIM"]
    q, tau, Tp = test.q, test.tau, test.Tp
    M = model.inertia(q[1:-1])
    H = model.discrete_bias(q[1:-1], q[:-2])
    expected = np.array([Tp**2 * np.linalg.solve(M[k], tau[k + 1] - H[k]) for k in range(len(M))])
    expected += 2 * q[1:-1] - q[:-2]
    np.testing.assert_allclose(model.predict(test), expected, rtol=1e-12, atol=1e-14)
    # the network's own output is M γ + H (eq. 2)
    np.testing.assert_allclose(model.predict_target(test),
                               np.einsum("kij,kj->ki", M, test.gamma()) + H, rtol=1e-12, atol=1e-12)


def test_iim_prediction_is_eq13(planar_data, fitted):
    _, _, test = planar_data
    model = fitted["IIM"]
    q, tau, Tp = test.q, test.tau, test.Tp
    Mbar = model.inverse_inertia(q[1:-1])
    P = model.discrete_bias(q[1:-1], q[:-2])
    gamma = np.einsum("kij,kj->ki", Mbar, tau[1:-1]) + P
    np.testing.assert_allclose(model.predict(test), Tp**2 * gamma + 2 * q[1:-1] - q[:-2], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(model.inertia(q[1:-1]) @ Mbar, np.broadcast_to(np.eye(2), Mbar.shape), atol=1e-8)


@pytest.mark.parametrize("kind", ["NIIM", "IIM"])
def test_continuous_form_is_the_discrete_one_at_the_backward_difference(planar_data, fitted, kind):
    """H(q, q̇) from q(k−1) = q − Tp·q̇ (IIM: M = M̄⁻¹, H = −M̄⁻¹ P), and inertia_and_bias
    gives inertia and bias bit for bit from one pass of the networks."""
    _, _, test = planar_data
    model = fitted[kind]
    q, qd = test.q[5:40], (test.q[6:41] - test.q[4:39]) / (2 * test.Tp)
    F, g = model._matrix(q), model.discrete_bias(q, q - model.Tp_ * qd)
    M, H = (F, g) if kind == "NIIM" else (np.linalg.pinv(F), -np.einsum("kij,kj->ki", np.linalg.pinv(F), g))
    both = model.inertia_and_bias(q, qd)
    for got in (both, (model.inertia(q), model.bias(q, qd))):
        np.testing.assert_array_equal(got[0], M)
        np.testing.assert_array_equal(got[1], H)
    one = model.inertia_and_bias(q[3], qd[3])
    np.testing.assert_array_equal(one[0], M[3])
    np.testing.assert_array_equal(one[1], H[3])


def test_same_seed_same_model_other_seed_other_model(planar_data):
    _, train, _ = planar_data
    a = rd.NIIM(seed=3, epochs=5, progress=False).fit(train)
    b = rd.NIIM(seed=3, epochs=5, progress=False).fit(train)
    c = rd.NIIM(seed=4, epochs=5, progress=False).fit(train)
    np.testing.assert_array_equal(a.weights_, b.weights_)
    assert not np.array_equal(a.weights_, c.weights_)


def test_validation_set_early_stopping_is_wired(planar_data):
    _, train, test = planar_data
    model = rd.IIM(seed=0, epochs=300, progress=False).fit(train, validation=test)
    assert set(model.stop_reason_) <= {"max_fail", "epochs", "min_grad", "mu_max", "goal"}
    assert "max_fail" in model.stop_reason_  # the test trajectory differs: validation error rises


def test_save_load_round_trip(planar_data, fitted, tmp_path):
    _, _, test = planar_data
    for kind, model in fitted.items():
        path = tmp_path / f"{kind}.npz"
        model.save(path)
        loaded = rd.load_model(path)
        assert type(loaded) is type(model)
        np.testing.assert_array_equal(loaded.predict(test), model.predict(test))
        with np.load(path, allow_pickle=False) as archive:
            meta = json.loads(str(archive["meta"]))
        assert meta["format_version"] == 2 and meta["kind"] == kind and meta["n"] == 2
        assert meta["params"]["hidden"] == [2] and abs(meta["Tp"] - 0.01) < 1e-12
        assert len(meta["state"]["training"]["stop_reason"]) == 2 and "robodyn_version" in meta


def test_damaged_and_foreign_model_files_are_refused(planar_data, fitted, tmp_path):
    _, train, _ = planar_data
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(ModelFileError, match="garbage.npz"):
        rd.load_model(garbage)
    dataset_file = tmp_path / "data.npz"
    train.save(dataset_file)
    with pytest.raises(ModelFileError, match="format_version"):  # a dataset is no model file
        rd.load_model(dataset_file)
    good = tmp_path / "good.npz"
    fitted["NIIM"].save(good)
    with np.load(good, allow_pickle=False) as archive:
        contents = {k: archive[k] for k in archive.files}
    meta = json.loads(str(contents["meta"]))
    meta["format_version"] = 99
    contents["meta"] = np.array(json.dumps(meta))
    future = tmp_path / "future.npz"
    np.savez(future, **contents)
    with pytest.raises(ModelFileError, match="version 99"):
        rd.load_model(future)
    with pytest.raises(ModelFileError, match="no such model file"):
        rd.load_model(tmp_path / "missing.npz")


def test_data_the_model_cannot_serve_is_refused(planar_data, fitted):
    _, train, _ = planar_data
    model = fitted["NIIM"]
    three = rd.Dataset(t=train.t, q=np.hstack([train.q, train.q[:, :1]]), tau=np.hstack([train.tau, train.tau[:, :1]]))
    with pytest.raises(ValueError, match="3 joints but the model has 2"):
        model.predict(three)
    slow = rd.Dataset(t=2 * train.t, q=train.q, tau=train.tau)
    with pytest.raises(ValueError, match="sampling time"):
        model.predict(slow)
    with pytest.raises(ValueError, match="not fitted"):
        rd.IIM().predict(train)


def test_singular_identified_inertia_is_flagged_not_fatal(planar_data, fitted):
    _, _, test = planar_data
    broken = copy.deepcopy(fitted["NIIM"])
    # zero the output neurons of m_21 and m_22: row 2 of M_NN vanishes everywhere
    f = broken.network_.f_size
    layout = broken.network_.f_layout
    for j in range(2):
        broken.weights_[1, j * f + layout.out_w.start: j * f + layout.out_b.stop] = 0.0
    with pytest.warns(SingularInertiaWarning, match="singular"):
        prediction = broken.predict(test)
    assert np.all(np.isfinite(prediction))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # evaluate reports the warning instead of raising it
        scores = rd.evaluate(broken, test)
    assert scores["warnings"] and scores["condition_number"]["max"] > 1e12


def test_training_result_does_not_depend_on_the_number_of_worker_processes(planar_data):
    _, train, _ = planar_data
    fits = {}
    for workers in (1, 2):
        fits[str(workers)] = rd.NIIM(seed=1, epochs=20, progress=False, n_jobs=workers).fit(
            train, validation=train.slice(0, 500))
    np.testing.assert_array_equal(fits["1"].weights_, fits["2"].weights_)
    np.testing.assert_array_equal(fits["1"].loss_history_, fits["2"].loss_history_)
    assert fits["1"].stop_reason_ == fits["2"].stop_reason_
