"""Estimator settings: one source of truth, every setting survives a save, the continuous
interface a controller uses, and the errors the API gives for wrong arguments.

Units: q in rad, q̇ in rad/s, τ in N·m.
"""

from __future__ import annotations

import dataclasses
import io
import json
import zipfile

import numpy as np
import pytest

import robodyn as rd
from robodyn.errors import ModelFileError, NotFittedError, SettingsError
from robodyn.trajectories import CosineTrajectory


@pytest.fixture(scope="module")
def planar_train():
    robot = rd.robots.planar2()
    controller = rd.SlidingMode(robot, switching="saturation", K=2.0, boundary=0.5)
    trajectory = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    return robot, rd.simulate(robot, trajectory, controller, T=3.0, progress=False)


CUSTOM_LM = rd.LMSettings(epochs=7, mu=0.05, mu_dec=0.2, mu_inc=7.0, mu_max=1e8, min_grad=1e-9,
                          goal=1e-12, max_fail=3)


@pytest.mark.parametrize("cls", [rd.NIIM, rd.IIM])
def test_lm_settings_are_trained_with_and_every_setting_round_trips(planar_train, cls, tmp_path):
    _, train = planar_train
    model = cls(hidden=(3,), activation="tanh", seed=5, lm=CUSTOM_LM, scaling=False, chunk_size=77,
                discretisation="zoh", progress=False).fit(train)
    # the epoch limit given in LMSettings is the one trained with (it was replaced by 1000)
    assert model.n_iter_.tolist() == [7, 7]
    assert model.loss_history_.shape == (2, 8)
    path = tmp_path / "model.npz"
    model.save(path)
    loaded = rd.load_model(path)
    assert type(loaded) is cls
    saved, again = model.get_params(), loaded.get_params()
    for name in ("hidden", "activation", "epochs", "seed", "lm", "scaling", "chunk_size", "discretisation"):
        assert again[name] == saved[name], name
    assert isinstance(again["lm"], rd.LMSettings) and dataclasses.asdict(again["lm"]) == dataclasses.asdict(CUSTOM_LM)
    assert loaded.lm_settings() == model.lm_settings()
    np.testing.assert_array_equal(loaded.predict(train), model.predict(train))


def test_epochs_given_once_is_honoured_and_twice_must_agree(planar_train):
    _, train = planar_train
    assert rd.NIIM(epochs=4, progress=False).fit(train).n_iter_.tolist() == [4, 4]
    assert rd.NIIM(progress=False).lm_settings().epochs == 1000  # the paper's default
    with pytest.raises(SettingsError, match="disagree"):
        rd.NIIM(epochs=4, lm=rd.LMSettings(epochs=9)).fit(train)
    assert rd.NIIM(epochs=9, lm=rd.LMSettings(epochs=9)).lm_settings().epochs == 9


@pytest.mark.parametrize("bad, match", [
    (dict(hidden=()), "hidden"), (dict(hidden=(0,)), "hidden"), (dict(hidden=(2000,)), "hidden"),
    (dict(activation="relu"), "activation"), (dict(epochs=-1), "epochs"), (dict(epochs=2.5), "epochs"),
    (dict(seed=-3), "seed"), (dict(chunk_size=0), "chunk_size"), (dict(discretisation="foh"), "discretisation"),
    (dict(lm={"epochs": 3}), "LMSettings"), (dict(n_jobs=0), "n_jobs"),
])
def test_bad_settings_are_refused_by_name_before_training(planar_train, bad, match):
    _, train = planar_train
    with pytest.raises(SettingsError, match=match):
        rd.NIIM(progress=False, **bad).fit(train)


def test_training_that_cannot_fit_in_memory_is_refused_before_any_work(planar_train):
    _, train = planar_train
    with pytest.raises(SettingsError, match="GiB"):
        rd.NIIM(hidden=(1000, 1000), progress=False).fit(train)


def test_api_misuse_names_the_type_and_the_fix(planar_train, tmp_path):
    _, train = planar_train
    with pytest.raises(TypeError, match="rd.load_dataset"):
        rd.NIIM().fit("train.npz")
    with pytest.raises(TypeError, match="Dataset"):
        rd.NIIM().fit(np.zeros((10, 4)))
    model = rd.NIIM(epochs=2, progress=False).fit(train)
    with pytest.raises(TypeError, match="rd.load_model"):
        rd.evaluate("niim.npz", train)
    with pytest.raises(TypeError, match="rd.load_dataset"):
        rd.evaluate(model, tmp_path / "test.npz")
    with pytest.raises(NotFittedError, match="not fitted"):
        rd.IIM().inertia(np.zeros(2))


@pytest.mark.parametrize("cls", [rd.NIIM, rd.IIM])
def test_continuous_interface_is_consistent_with_the_discrete_model(planar_train, cls):
    _, train = planar_train
    model = cls(epochs=30, progress=False).fit(train)
    rng = np.random.default_rng(2)
    q, qd = rng.uniform(-1, 1, (5, 2)), rng.uniform(-1, 1, (5, 2))
    M, H = model.inertia(q), model.bias(q, qd)
    assert M.shape == (5, 2, 2) and H.shape == (5, 2)
    q_prev = q - model.Tp_ * qd  # the backward difference the networks were trained on
    if cls is rd.NIIM:
        np.testing.assert_allclose(H, model.discrete_bias(q, q_prev), rtol=1e-13, atol=1e-13)
    else:
        # γ = M̄ τ + P  ⇔  τ = M γ + H with M = M̄⁻¹ and H = −M̄⁻¹ P
        P = model.discrete_bias(q, q_prev)
        np.testing.assert_allclose(H, -np.linalg.solve(model.inverse_inertia(q), P[..., None])[..., 0],
                                   rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(model.bias(q[0], qd[0]), H[0], rtol=1e-13)
    np.testing.assert_allclose(model.inertia(q[0]), M[0], rtol=1e-13)


@pytest.mark.parametrize("cls", [rd.NIIM, rd.IIM])
def test_computed_torque_drives_with_a_fitted_models_M_and_H(planar_train, cls):
    _, train = planar_train
    model = cls(epochs=30, progress=False).fit(train)
    controller = rd.ComputedTorque(model, omega_n=15.0, zeta=0.9)
    q, qd = np.array([0.2, -0.3]), np.array([0.5, 0.1])
    q_d, qd_d, qdd_d = np.array([0.25, -0.2]), np.array([0.4, 0.0]), np.array([1.0, -2.0])
    tau = controller.torque(0.0, q, qd, q_d, qd_d, qdd_d)
    qdd_cmd = qdd_d - 2 * 0.9 * 15.0 * (qd - qd_d) - 15.0**2 * (q - q_d)
    expected = model.inertia(q) @ qdd_cmd + model.bias(q, qd)  # a velocity read as a velocity
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)
    # the velocity matters: reading it as an angle (the old defect) gives another torque
    wrong = model.inertia(q) @ qdd_cmd + model.bias(q, q - model.Tp_ * qd)
    assert np.max(np.abs(tau - wrong)) > 1e-6


def _rewrite_meta(path, change):
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    meta = json.loads(np.load(io.BytesIO(members["meta.npy"]), allow_pickle=False)[()])
    change(meta)
    buffer = io.BytesIO()
    np.save(buffer, np.array(json.dumps(meta)))
    members["meta.npy"] = buffer.getvalue()
    with zipfile.ZipFile(path, "w") as archive:
        for name, raw in members.items():
            archive.writestr(name, raw)


def test_a_version_1_model_file_still_loads(planar_train, tmp_path):
    _, train = planar_train
    model = rd.IIM(epochs=5, seed=3, progress=False).fit(train)
    path = tmp_path / "v1.npz"
    model.save(path)

    def as_version_1(meta):
        state = meta.pop("state")
        meta.update(format_version=1, architecture=state["architecture"], scaling=state["scaling"],
                    training={**state["training"], "seed": 3},
                    hyperparameters={"epochs": 5, "seed": 3, "scaling": True})
        meta.pop("params")

    _rewrite_meta(path, as_version_1)
    loaded = rd.load_model(path)
    assert loaded.seed == 3 and loaded.epochs == 5 and loaded.hidden == (2,)
    np.testing.assert_array_equal(loaded.predict(train), model.predict(train))


@pytest.mark.parametrize("change, match", [
    (lambda m: m["params"].update(hidden=[3]), "weights"),
    (lambda m: m["params"].update(bogus=1), "unknown setting"),
    (lambda m: m["params"].update(activation="relu"), "activation"),
    (lambda m: m.update(Tp="nan"), "Tp"),
    (lambda m: m.update(n=[2]), "meta.n"),
    (lambda m: m.update(kind="NoSuchKind"), "unknown model kind"),
])
def test_model_files_whose_settings_do_not_fit_are_refused(planar_train, tmp_path, change, match):
    _, train = planar_train
    path = tmp_path / "m.npz"
    rd.NIIM(epochs=2, progress=False).fit(train).save(path)
    _rewrite_meta(path, change)
    with pytest.raises(ModelFileError, match=match):
        rd.load_model(path)


def test_get_and_set_params_follow_scikit_learn(planar_train):
    robot, data = planar_train
    niim = rd.NIIM(epochs=3)
    assert niim.set_params(epochs=5, seed=2) is niim and (niim.epochs, niim.seed) == (5, 2)
    assert niim.get_params(deep=True) == niim.get_params(deep=False)  # nothing nested
    with pytest.raises(SettingsError, match="has no setting 'epoch'.*fix: use one of"):
        niim.set_params(epoch=5)
    # a nested estimator's settings, by name__setting, both ways
    hybrid = rd.Hybrid(rigid_body=rd.RigidBody(robot="planar2"), epochs=2)
    deep = hybrid.get_params(deep=True)
    assert deep["rigid_body__weighting"] == hybrid.rigid_body.weighting
    assert not any("__" in key for key in hybrid.get_params(deep=False))
    hybrid.set_params(rigid_body__weighting="wls", hidden=(4,))
    assert hybrid.rigid_body.weighting == "wls" and hybrid.hidden == (4,)
    with pytest.raises(SettingsError, match="'hidden__x' sets a setting of hidden, which is not an estimator"):
        hybrid.set_params(hidden__x=1)
    # __init__ stores each setting as given (no logic there): a Robot, a list of scales
    scales = [1.0, 1.0]
    given = rd.RigidBody(robot=robot, effort_scale=scales)
    assert given.robot is robot and given.effort_scale is scales
    assert given.stored_params()["robot"] == robot.describe()  # a model file keeps its description
    model = rd.RigidBody(robot=robot, discretisation="zoh").set_params(weighting="wls")
    assert model._make_robot(SettingsError, "<test>") is robot and model.weighting == "wls"
    fitted = model.fit(data)
    again = rd.RigidBody(**fitted.get_params(deep=False)).fit(data)  # a clone fits the same
    np.testing.assert_array_equal(again.base_parameters_, fitted.base_parameters_)
    # set values are checked where __init__'s are: at fit
    with pytest.raises(SettingsError, match="weighting"):
        rd.RigidBody(robot="planar2").set_params(weighting="nope").fit(data)
