"""PDNIIM and PDIIM: inertia positive definite by construction, exact Jacobians, episodes,
files and settings.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, M in kg·m², Tp in s.
"""

from __future__ import annotations

import numpy as np
import pytest
from planar_episodes import episodes, excitation

import robodyn as rd
from robodyn.errors import DataError, ModelFileError, SettingsError
from robodyn.evaluation import naive_prediction, quality_indexes
from robodyn.identification import FourierTrajectory
from robodyn.models import load_model, model_class
from robodyn.models.cholesky import PDIIM, PDNIIM
from robodyn.models.episodes import episode_signals
from robodyn.models.spd import CholeskyField, quadratic_cotangent

H = 1e-6
#: the planar arm's box for excitation, rad, rad/s, rad/s²
@pytest.fixture(scope="module")
def arm():
    return rd.robots.planar2()


@pytest.fixture(scope="module")
def short(arm):
    return episodes(arm, 2, 11, T=0.2)


def _perturbed(cls, data, seed=0, scale=0.5, **settings):
    """A model of ``cls`` 'fitted' without epochs, with random weights."""
    model = cls(epochs=0, **settings).fit(data)
    model.weights_ = model.weights_ + scale * np.random.default_rng(seed).standard_normal(model.weights_.size)
    return model


def _check_jacobian(model, signals):
    w = model.weights_
    r, J = model._residual(w, signals, True)
    assert J.shape == (*r.shape, w.size)
    numeric = np.stack([(model._residual(w + H * e, signals, False)[0] - model._residual(w - H * e, signals, False)[0])
                        / (2 * H) for e in np.eye(w.size)], axis=-1)
    np.testing.assert_allclose(J, numeric, atol=1e-7 * max(1.0, np.abs(J).max()))


@pytest.mark.parametrize("cls", [PDNIIM, PDIIM])
@pytest.mark.parametrize("features, discretisation", [("trig", "paper"), ("raw", "zoh")])
def test_full_residual_jacobian_matches_central_differences(cls, features, discretisation, short):
    model = _perturbed(cls, short, hidden=(4, 3), hidden_bias=(3,), features=features,
                       discretisation=discretisation)
    _check_jacobian(model, episode_signals(short, discretisation))


def test_weight_decay_normal_equations_are_the_penalised_loss_derivatives(short):
    """JᵀJ and Jᵀe of the coupled problem with weight decay: Jᵀe is half the gradient of
    the sum of squares (K·n·loss), and the network weights alone are decayed."""
    from robodyn.models.physical_networks import CoupledProblem

    model = _perturbed(PDNIIM, short, hidden=(3,), hidden_bias=(3,))
    s = episode_signals(short, model.discretisation)
    mask = np.zeros(model.layout_.n_params, dtype=bool)
    mask[model.layout_["factor"]] = mask[model.layout_["bias"]] = True
    plain, decayed = CoupledProblem(model, s, 7), CoupledProblem(model, s, 7, decay=0.3, mask=mask)
    w = model.weights_[None]
    JtJ, Jte, loss = decayed.normal_equations(w)
    np.testing.assert_allclose(loss, decayed.loss(w), rtol=1e-12)
    np.testing.assert_allclose(loss - plain.loss(w), 0.3 * np.mean(model.weights_[mask] ** 2), rtol=1e-10)
    numeric = np.array([(decayed.loss(w + H * e) - decayed.loss(w - H * e))[0] / (2 * H) for e in np.eye(w.size)])
    np.testing.assert_allclose(Jte[0], 0.5 * decayed.count * numeric, rtol=1e-6, atol=1e-7)
    extra = np.diag(JtJ[0] - plain.normal_equations(w)[0][0])
    np.testing.assert_allclose(extra[mask], 0.3 * decayed.count / mask.sum())
    assert not extra[~mask].any()


@pytest.mark.parametrize("cls", [PDNIIM, PDIIM])
def test_inertia_and_bias_equal_inertia_and_bias(cls, short):
    model = _perturbed(cls, short, hidden=(3,), hidden_bias=(3,))
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-2, 2, (6, 2)), rng.uniform(-1, 1, (6, 2))
    M, h = model.inertia_and_bias(q, qd)
    np.testing.assert_array_equal(M, model.inertia(q))
    np.testing.assert_array_equal(h, model.bias(q, qd))
    M1, h1 = model.inertia_and_bias(q[2], qd[2])
    np.testing.assert_array_equal(M1, model.inertia(q[2]))
    np.testing.assert_array_equal(h1, model.bias(q[2], qd[2]))


def test_quadratic_cotangent_is_the_derivative_of_L_Lt_x():
    rng = np.random.default_rng(2)
    L, x = np.tril(rng.standard_normal((3, 4, 4))), rng.standard_normal((3, 4))
    G = quadratic_cotangent(L, x)
    for p in range(4):
        for q in range(4):
            E = np.zeros((4, 4))
            E[p, q] = H
            f = lambda A: np.einsum("nij,nj->ni", A @ A.transpose(0, 2, 1), x)  # noqa: E731
            np.testing.assert_allclose((f(L + E) - f(L - E)) / (2 * H), G[:, :, p, q], atol=1e-8)


def test_cholesky_field_is_symmetric_positive_definite_for_any_entries():
    field = CholeskyField(6)
    rng = np.random.default_rng(4)
    sigma = rng.uniform(0.1, 3.0, 6)
    for scale in (0.01, 1.0, 30.0):  # large entries drive softplus far into both tails
        ell = scale * rng.standard_normal((500, field.n_entries))
        fac = field.factor(ell, sigma)
        D, _ = field.diagonal_part(scale * rng.standard_normal(6), sigma)
        M = field.matrix(fac.L, D)
        np.testing.assert_array_equal(M, M.transpose(0, 2, 1))
        assert np.all(np.linalg.eigvalsh(M)[:, 0] > 0)
        assert np.all(np.linalg.cholesky(M))  is not None


@pytest.mark.parametrize("cls", [PDNIIM, PDIIM])
def test_inertia_is_spd_at_random_configurations_for_random_weights(cls, short):
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, (2000, 2))
    for seed in range(4):
        model = _perturbed(cls, short, seed=seed, scale=3.0, hidden=(8,), hidden_bias=(4,))
        M = model.inertia(q)
        np.testing.assert_allclose(M, M.transpose(0, 2, 1), atol=1e-12 * np.abs(M).max())
        assert np.all(np.linalg.eigvalsh(M)[:, 0] > 0)
        assert model.inertia(q[0]).shape == (2, 2)
        np.testing.assert_allclose(model.inverse_inertia(q[:5]) @ M[:5], np.broadcast_to(np.eye(2), (5, 2, 2)),
                                   atol=1e-9)


def test_episodes_never_form_gamma_across_the_seam(arm):
    """Two episodes far apart: stacked as one record, γ at the seam would be huge."""
    control = rd.SlidingMode(arm, switching="saturation")
    rest = rd.robots.planar2()
    a = rd.simulate(rest, excitation(np.random.default_rng(1)), control, T=0.5, progress=False)
    far = FourierTrajectory(period=3.0, q0=(1.0, -1.5), a=np.zeros((1, 2)), b=np.zeros((1, 2)))
    b = rd.simulate(rest, far, control, T=0.5, progress=False)
    joined = rd.Dataset(np.arange(a.N + b.N) * a.Tp, np.vstack([a.q, b.q]), np.vstack([a.tau, b.tau]))
    assert np.abs(joined.gamma()).max() > 1e3  # what a naive concatenation would fit
    s = episode_signals([a, b], "zoh")
    np.testing.assert_array_equal(s.gamma, np.vstack([a.gamma(), b.gamma()]))
    np.testing.assert_array_equal(s.episode, np.r_[np.zeros(a.N - 2), np.ones(b.N - 2)])
    assert np.abs(s.gamma).max() < 50 and np.abs(s.qd).max() < 10
    # and a fit on the two episodes sees no seam: its loss is that of the true-model floor scale
    model = PDNIIM(hidden=(8,), hidden_bias=(8,), epochs=5, discretisation="zoh").fit([a, b])
    assert model.n_episodes_ == 2 and model.n_samples_ == a.N + b.N - 4 and model.loss_ < 0.1


def test_every_keeps_rows_within_each_episode(short):
    s = episode_signals(short, "paper")
    t = s.every(3)
    first = short[0].N - 2
    np.testing.assert_array_equal(t.gamma[: -(-first // 3)], s.gamma[:first:3])
    np.testing.assert_array_equal(t.gamma[-(-first // 3):], s.gamma[first::3])


@pytest.fixture(scope="module")
def identified(arm):
    """A PDNIIM fitted on four 3 s episodes of the planar arm, validated on a fifth."""
    data = episodes(arm, 5, 0)
    model = PDNIIM(hidden=(12,), hidden_bias=(12,), epochs=40, stride=2, discretisation="zoh", seed=1)
    return model.fit(data[:4], validation=data[4:]), episodes(arm, 1, 99)[0]


def test_pdniim_recovers_the_planar_arm_from_a_few_episodes(arm, identified):
    model, held_out = identified
    q = held_out.q[::10]
    error = np.linalg.norm(model.inertia(q) - arm.inertia(q), axis=(1, 2)) / np.linalg.norm(arm.inertia(q), axis=(1, 2))
    assert np.median(error) < 0.05
    ours = quality_indexes(model.predict(held_out), held_out.q[2:])["Qav_deg"]
    naive = quality_indexes(naive_prediction(held_out), held_out.q[2:])["Qav_deg"]
    assert np.all(np.array(ours) < np.array(naive))


def test_validation_by_episode_keeps_the_best_validation_weights(arm):
    """Validated on an arm whose forearm is 20 % heavier, the validation loss falls, then
    rises as the fit settles on the training arm (best at epoch 6 of 31 here): the model
    must keep the weights of the best validation epoch, i.e. those a fit stopped at that
    epoch ends with (LM's path does not depend on the validation set: bit for bit, same build),
    and stop lm.max_fail epochs after it."""
    train = episodes(arm, 4, 0)
    heavier = episodes(rd.robots.planar2(m2=1.2 * arm.m2), 1, 7)
    settings = dict(hidden=(12,), hidden_bias=(12,), stride=2, discretisation="zoh", seed=1)
    model = PDNIIM(epochs=40, **settings).fit(train, validation=heavier)
    history = model.val_loss_history_
    best = int(np.nanargmin(history))
    max_fail = model.lm_settings().max_fail
    assert model.stop_reason_ == "max_fail" and model.n_iter_ == best + max_fail
    assert 0 < best < model.n_iter_ and history[model.n_iter_] > history[best]  # restoring matters
    at_best = PDNIIM(epochs=best, **settings).fit(train)
    np.testing.assert_array_equal(model.weights_, at_best.weights_)
    assert model.loss_ == model.loss_history_[best] == at_best.loss_
    last = PDNIIM(epochs=model.n_iter_, **settings).fit(train)
    assert not np.array_equal(model.weights_, last.weights_)  # ... and are not the last epoch's


@pytest.mark.parametrize("cls", [PDNIIM, PDIIM])
def test_save_and_load_give_identical_predictions(cls, short, tmp_path):
    model = _perturbed(cls, short, scale=0.1, hidden=(5,), hidden_bias=(4,), discretisation="zoh")
    path = tmp_path / f"{cls.kind}.npz"
    model.save(path)
    loaded = load_model(path)
    assert type(loaded) is cls and loaded.get_params() == {**model.get_params(), "progress": None}
    for a, b in ((loaded.predict(short[0]), model.predict(short[0])),
                 (loaded.inertia(short[0].q), model.inertia(short[0].q)),
                 (loaded.bias(short[0].q, short[0].q), model.bias(short[0].q, short[0].q))):
        np.testing.assert_array_equal(a, b)
    assert model_class(cls.kind.lower()) is cls


def test_a_damaged_model_file_is_refused(short, tmp_path):
    model = _perturbed(PDNIIM, short, hidden=(3,), hidden_bias=(3,))
    arrays, state = model.to_state()
    with pytest.raises(ModelFileError, match="weights"):
        PDNIIM.from_state(model.stored_params(), {**arrays, "weights": arrays["weights"][:-1]}, state,
                          n=2, Tp=model.Tp_, source="m.npz")
    with pytest.raises(ModelFileError, match="scale_sigma"):
        PDNIIM.from_state(model.stored_params(), {k: v for k, v in arrays.items() if k != "scale_sigma"}, state,
                          n=2, Tp=model.Tp_, source="m.npz")


@pytest.mark.parametrize("setting, value", [("hidden", (0,)), ("hidden_bias", ()), ("activation", "relu"),
                                            ("features", "polar"), ("discretisation", "euler"), ("stride", 0),
                                            ("epochs", -1), ("seed", -2), ("chunk_size", 0), ("lm", "fast"),
                                            ("weight_decay", -1e-3), ("weight_decay", float("nan"))])
def test_bad_settings_are_refused_by_name(setting, value, short):
    with pytest.raises(SettingsError, match=setting):
        PDNIIM(**{setting: value}).fit(short)


def test_epochs_given_twice_must_agree(short):
    with pytest.raises(SettingsError, match="epochs"):
        PDIIM(epochs=3, lm=rd.LMSettings(epochs=4)).fit(short)


def test_episodes_of_another_robot_or_sampling_time_are_refused(short):
    other = rd.Dataset(np.arange(5) * 0.02, np.zeros((5, 2)), np.zeros((5, 2)))
    three = rd.Dataset(np.arange(5) * 0.01, np.zeros((5, 3)), np.zeros((5, 3)))
    with pytest.raises(DataError, match=r"dataset\[1\].*Tp"):
        PDNIIM(epochs=0).fit([short[0], other])
    with pytest.raises(DataError, match="validation.*joints"):
        PDNIIM(epochs=0).fit(short, validation=[three])
    with pytest.raises(DataError, match="empty"):
        PDNIIM(epochs=0).fit([])
    with pytest.raises(TypeError, match="Dataset"):
        PDNIIM(epochs=0).fit([short[0], "episode.npz"])


def test_an_unfitted_model_says_how_to_fit_it():
    with pytest.raises(rd.NotFittedError, match="fit"):
        PDNIIM().inertia(np.zeros(2))
