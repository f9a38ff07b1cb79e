"""RigidBody: the rigid-body model by least squares, against the oracles (planar arm, PUMA 560).

Units: SI and radians. Torque errors are relative RMS per joint in %, ``skill`` is Qav over
the naive predictor's Qav per joint, inertia errors are relative Frobenius norms at random
states in the excitation box, maxima over joints and states.

Measured on these fixtures (smooth controller, held-out excitation; the tolerances leave a
margin of 3-10): with "zoh", planar2 base parameters within 4e-5 of max|π_b|, M within
5e-5, bias within 1e-5, torque within 0.005 %, skill 0.0006; PUMA 560 base parameters
within 7e-5 of max|π_b|, M within 6e-5, bias within 1.4e-5, torque within 0.043 %, skill
0.0004. With "paper" (τ(k), backward velocity): M 1.9 % and 1.1 %, torque 1.0 % and 16 %,
skill 0.13 and 0.16.
"""

from __future__ import annotations

import json
import tracemalloc

import numpy as np
import pytest

import robodyn as rd
from conftest import PLANAR_PARAMS
from tolerances import lstsq_rtol
from robodyn.errors import DataError, ModelFileError, NotFittedError, SettingsError
from robodyn.evaluation import naive_prediction, quality_indexes
from robodyn.identification import ExcitationLimits, FourierTrajectory, fourier_basis, paper_box, parameter_vector
from robodyn.models import load_model
from robodyn.models.rigid_body import RankDeficientWarning, RigidBody

PLANAR_BOX = ExcitationLimits(q_min=(-2.5, -2.5), q_max=(1.0, 2.5), qd_max=(3.0, 3.0), qdd_max=(15.0, 15.0))


def random_fourier(limits: ExcitationLimits, seed: int, *, harmonics: int = 5, period: float = 10.0,
                   fill: float = 0.8) -> FourierTrajectory:
    """Seeded normal Fourier coefficients scaled per joint to ``fill`` of its tightest limit."""
    q_min, q_max, qd_max, qdd_max = limits.arrays()
    C = np.random.default_rng(seed).standard_normal((2 * harmonics, limits.n))
    Bq, Bqd, Bqdd = fourier_basis(np.arange(4096) * period / 4096, harmonics, period)
    osc = Bq @ C
    s = fill * np.minimum.reduce([(q_max - q_min) / (osc.max(0) - osc.min(0)),
                                  qd_max / np.abs(Bqd @ C).max(0), qdd_max / np.abs(Bqdd @ C).max(0)])
    return FourierTrajectory.from_coefficients(period, (q_max + q_min) / 2 - s * (osc.max(0) + osc.min(0)) / 2, C * s)


def smooth(robot):
    """The boundary-layer SMC; on the light planar arm a wider layer keeps it from chattering
    (K/φ = 20 N·m·s/rad with M22 ≈ 0.1 kg·m² oscillates at Tp = 10 ms)."""
    if robot.n == 2:
        return rd.SlidingMode(robot, switching="saturation", K=2.0, boundary=0.5)
    return rd.SlidingMode(robot, switching="saturation")


def torque_error_pct(model, data) -> np.ndarray:
    e, tau = model.predict_torque(data) - model.torque_input(data), model.torque_input(data)
    return 100 * np.sqrt(np.mean(e**2, axis=0) / np.mean(tau**2, axis=0))


def skill(model, data) -> np.ndarray:
    ours = quality_indexes(model.predict(data), data.q[2:])["Qav_deg"]
    return np.asarray(ours) / np.asarray(quality_indexes(naive_prediction(data), data.q[2:])["Qav_deg"])


def inertia_error(model, robot, q) -> float:
    M, M_true = model.inertia(q), robot.inertia(q)
    return float((np.linalg.norm(M - M_true, axis=(1, 2)) / np.linalg.norm(M_true, axis=(1, 2))).max())


def random_states(limits: ExcitationLimits, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    q_min, q_max, qd_max, _ = limits.arrays()
    rng = np.random.default_rng(seed)
    return rng.uniform(q_min, q_max, (count, limits.n)), rng.uniform(-qd_max, qd_max, (count, limits.n))


@pytest.fixture(scope="module")
def planar_data():
    robot = rd.robots.planar2(**PLANAR_PARAMS)
    train, test = (rd.simulate(robot, random_fourier(PLANAR_BOX, seed), smooth(robot), T=10) for seed in (1, 2))
    return robot, train, test


@pytest.fixture(scope="module")
def planar_fits(planar_data):
    robot, train, _ = planar_data
    return {d: RigidBody(robot=robot, discretisation=d).fit(train) for d in ("zoh", "paper")}


@pytest.fixture(scope="module")
def puma_data():
    robot = rd.robots.puma560()
    train = rd.simulate(robot, random_fourier(paper_box(), 1), smooth(robot), T=20)
    test = rd.simulate(robot, random_fourier(paper_box(), 2), smooth(robot), T=10)
    return robot, train, test


@pytest.fixture(scope="module")
def puma_fits(puma_data):
    _, train, _ = puma_data
    return {d: RigidBody(robot="puma560", discretisation=d).fit(train) for d in ("zoh", "paper")}


# -- oracle recovery ------------------------------------------------------------------------------
def test_planar_arm_is_recovered_with_the_zoh_discretisation(planar_data, planar_fits):
    robot, _, test = planar_data
    model = planar_fits["zoh"]
    assert model.rank_ == model.n_base_ == 11 and model.condition_number_ < 100
    true_base = model.base_.project(parameter_vector(robot))
    assert np.abs(model.base_parameters_ - true_base).max() < 3e-4 * np.abs(true_base).max()
    q, qd = random_states(PLANAR_BOX, 200)
    assert inertia_error(model, robot, q) < 3e-4
    h, h_true = model.bias(q, qd), robot.bias(q, qd)
    assert np.linalg.norm(h - h_true) < 3e-4 * np.linalg.norm(h_true)
    assert np.all(torque_error_pct(model, test) < 0.03)
    assert np.all(skill(model, test) < 0.005)
    # the full parameters reproduce the base ones, and M is symmetric positive definite
    np.testing.assert_allclose(model.base_.project(model.full_parameters_), model.base_parameters_, atol=1e-12)
    M = model.inertia(q)
    assert np.array_equal(M, M.transpose(0, 2, 1)) and np.linalg.eigvalsh(M).min() > 0
    assert model.inertia(q[0]).shape == (2, 2) and model.bias(q[0], qd[0]).shape == (2,)


def test_puma_is_recovered_with_the_zoh_discretisation(puma_data, puma_fits):
    robot, _, test = puma_data
    model = puma_fits["zoh"]
    assert model.rank_ == model.n_base_ == 52 and len(model.base_names_) == 52
    true_base = model.base_.project(parameter_vector(robot))
    assert np.abs(model.base_parameters_ - true_base).max() < 5e-4 * np.abs(true_base).max()
    q, qd = random_states(paper_box(), 50)
    assert inertia_error(model, robot, q) < 5e-4
    h, h_true = model.bias(q, qd), robot.bias(q, qd)
    assert np.linalg.norm(h - h_true) < 1e-3 * np.linalg.norm(h_true)
    assert np.all(torque_error_pct(model, test) < 0.1)
    assert np.all(skill(model, test) < 0.005)


@pytest.mark.parametrize("which", ["planar", "puma"])
def test_the_papers_discretisation_costs_percent_of_M(which, planar_data, planar_fits, puma_data, puma_fits):
    robot, _, test = planar_data if which == "planar" else puma_data
    fits = planar_fits if which == "planar" else puma_fits
    q = random_states(PLANAR_BOX if which == "planar" else paper_box(), 50)[0]
    zoh, paper = (inertia_error(fits[d], robot, q) for d in ("zoh", "paper"))
    assert 3e-3 < paper < 5e-2 and paper > 50 * zoh  # measured 1.9 % (planar), 1.1 % (PUMA)
    assert skill(fits["paper"], test).max() > 10 * skill(fits["zoh"], test).max()
    assert torque_error_pct(fits["paper"], test).max() > 30 * torque_error_pct(fits["zoh"], test).max()


# -- friction ---------------------------------------------------------------------------------------
def test_planar_friction_is_identified_and_needed():
    robot = rd.robots.planar2(**PLANAR_PARAMS, viscous=(0.3, 0.2), coulomb=(0.5, 0.25))
    train, test = (rd.simulate(robot, random_fourier(PLANAR_BOX, seed), smooth(robot), T=10) for seed in (1, 2))
    model = RigidBody(robot=robot, discretisation="zoh").fit(train)
    found = dict(zip(model.base_names_, model.base_parameters_))
    for name, true in (("joint1.viscous", 0.3), ("joint2.viscous", 0.2), ("joint1.coulomb", 0.5), ("joint2.coulomb", 0.25)):
        assert found[name] == pytest.approx(true, rel=0.06)  # measured within 2.5 %: reversals inside a sample
    assert inertia_error(model, robot, random_states(PLANAR_BOX, 50)[0]) < 3e-3  # measured 7e-4
    frictionless = RigidBody(robot=robot, discretisation="zoh", viscous=False, coulomb=False).fit(train)
    assert np.all(torque_error_pct(frictionless, test) > 8 * torque_error_pct(model, test))
    assert np.all(frictionless.residual_rms_ > 5 * model.residual_rms_)


def test_puma_asymmetric_coulomb_needs_the_offset_column():
    robot = rd.robots.puma560(friction=True)
    train = rd.simulate(robot, random_fourier(paper_box(), 1), smooth(robot), T=20)
    offset = 0.5 * (robot._coulomb_pos + robot._coulomb_neg)  # the part sign(qd) cannot carry
    model = RigidBody(robot="puma560", discretisation="zoh", coulomb_offset=True, min_speed=0.05).fit(train)
    true_base = model.base_.project(np.concatenate([parameter_vector(robot), offset]))
    drive = [i for i, name in enumerate(model.base_names_) if name.split(".")[-1] in ("viscous", "coulomb", "coulomb_offset")]
    assert len(drive) == 18  # measured within 0.01 %
    np.testing.assert_allclose(model.base_parameters_[drive], true_base[drive], rtol=2e-3, atol=2e-3)
    q = random_states(paper_box(), 30)[0]
    assert inertia_error(model, robot, q) < 5e-4
    assert np.all(model.rows_used_ < train.N - 2)
    symmetric = RigidBody(robot="puma560", discretisation="zoh").fit(train)
    assert inertia_error(symmetric, robot, q) > 50 * inertia_error(model, robot, q)  # measured 9 %


# -- weighting and standard deviations ----------------------------------------------------------
def test_weighted_least_squares_helps_joints_with_small_torques(puma_data):
    robot, train, test = puma_data
    scale = np.sqrt(np.mean(train.tau**2, axis=0))  # 0.15 ... 24 N·m
    noise = 0.01 * scale * np.random.default_rng(0).standard_normal(train.tau.shape)
    noisy = rd.Dataset(train.t, train.q, train.tau + noise)
    ols, wls = (RigidBody(robot="puma560", discretisation="zoh", weighting=w).fit(noisy) for w in ("ols", "wls"))
    assert not np.allclose(ols.base_parameters_, wls.base_parameters_)
    # σ_j of the first (OLS) step: the noise (zoh averages 2 samples) on the big joints; on
    # the wrist it also holds the OLS misfit that the big joints' noise leaks into (3.5x)
    sigma = wls.joint_sigma_ / (0.01 * scale / np.sqrt(2))
    assert np.all(np.abs(sigma[:3] - 1) < 0.15) and np.all(sigma > 0.85)
    e_ols, e_wls = torque_error_pct(ols, test), torque_error_pct(wls, test)
    assert e_wls.max() < 0.3 * e_ols.max() and e_wls.mean() < 0.5 * e_ols.mean()  # measured 0.02, 0.03


def test_standard_deviations_shrink_as_one_over_root_n_and_match_the_scatter():
    robot = rd.robots.planar2(**PLANAR_PARAMS)
    data = rd.simulate(robot, random_fourier(PLANAR_BOX, 1, period=2.5), smooth(robot), T=10)
    estimates, stds = {250: [], 1000: []}, {250: [], 1000: []}  # one and four periods
    for seed in range(10):
        tau = data.tau + 0.05 * np.random.default_rng(seed).standard_normal(data.tau.shape)
        for N in estimates:
            model = RigidBody(robot=robot, discretisation="zoh").fit(rd.Dataset(data.t, data.q, tau).slice(0, N))
            estimates[N].append(model.base_parameters_)
            stds[N].append(model.base_std_)
    reported = {N: np.mean(s, axis=0) for N, s in stds.items()}
    assert all(np.all(np.isfinite(s) & (s > 0)) for s in reported.values())
    np.testing.assert_allclose(reported[1000] / reported[250], 0.5, rtol=0.1)  # 4x the data
    scatter = np.std(estimates[1000], axis=0) / reported[1000]
    # the zoh average makes white torque noise correlated over two samples: the reported
    # deviations come out low by about √2; 10 draws scatter by ±25 %
    assert 0.5 < np.median(scatter) < 2.5


def test_data_that_do_not_excite_every_base_parameter_are_reported(tmp_path):
    robot = rd.robots.planar2(**PLANAR_PARAMS)
    t = np.arange(600) * 0.01
    q = np.column_stack([0.8 * np.sin(1.3 * t), np.full_like(t, 0.4)])  # joint 2 never moves
    data = rd.Dataset(t, q, robot.inverse_dynamics(q, np.gradient(q, 0.01, axis=0), np.zeros_like(q)))
    with pytest.warns(RankDeficientWarning, match="excite only"):
        model = RigidBody(robot=robot, discretisation="zoh").fit(data)
    assert model.rank_ < model.n_base_ and np.isinf(model.base_std_).any()
    assert np.all(np.isfinite(model.base_parameters_)) and np.all(np.isfinite(model.predict(data)))
    model.save(tmp_path / "poor.npz")
    assert np.array_equal(load_model(tmp_path / "poor.npz").base_std_, model.base_std_)


# -- files, settings, errors ---------------------------------------------------------------------
def test_save_load_gives_the_same_model_bit_for_bit(planar_data, planar_fits, tmp_path):
    _, train, test = planar_data
    model = planar_fits["zoh"]
    model.save(tmp_path / "rb.npz")
    loaded = load_model(tmp_path / "rb.npz")
    assert type(loaded) is RigidBody and loaded.stored_params() == model.stored_params()  # a Robot given: its description
    q = test.q[::7]
    for method, args in (("predict", (test,)), ("predict_torque", (test,)), ("inertia", (q,)), ("bias", (q, q))):
        assert np.array_equal(getattr(loaded, method)(*args), getattr(model, method)(*args)), method
    for name in ("base_parameters_", "base_std_", "full_parameters_", "residual_rms_", "joint_sigma_"):
        assert np.array_equal(getattr(loaded, name), getattr(model, name)), name
    assert loaded.base_names_ == model.base_names_ and loaded.rank_ == model.rank_
    with np.load(tmp_path / "rb.npz", allow_pickle=False) as archive:
        meta = json.loads(str(archive["meta"]))
    assert meta["kind"] == "RigidBody" and meta["params"]["robot"]["name"] == "planar2"
    # get_params round trip: the same settings fit the same model
    clone = RigidBody(**model.get_params()).fit(train)
    assert np.array_equal(clone.base_parameters_, model.base_parameters_)
    scores = rd.evaluate(loaded, test, robot=planar_data[0], free_run=False)
    assert scores["model"] == "RigidBody" and scores["target_error"]["unit"] == "N·m"


def _damage(source, target, *, arrays=None, state=None, params=None):
    with np.load(source, allow_pickle=False) as archive:
        contents = {k: archive[k] for k in archive.files}
    meta = json.loads(str(contents["meta"]))
    for key, value in (arrays or {}).items():
        contents[key] = value
    meta["state"].update(state or {})
    meta["params"].update(params or {})
    contents["meta"] = np.array(json.dumps(meta))
    np.savez(target, **contents)
    return target


@pytest.mark.parametrize("change, word", [
    (dict(arrays={"base_parameters": np.zeros(3)}), "base_parameters"),
    (dict(arrays={"full_parameters": np.full(26, np.nan)}), "non-finite"),
    (dict(arrays={"base_beta": np.zeros((2, 2))}), "base_beta"),
    (dict(state={"base": {"independent": [0, 1, 99]}}), "independent"),
    (dict(state={"base": {"independent": "all"}}), "independent"),
    (dict(params={"robot": {"name": "puma560"}}), "joints"),
    (dict(params={"robot": {"name": "nonesuch"}}), "robot"),
    (dict(params={"robot": {"name": "urdf", "path": "/etc/passwd", "sha256": "0" * 64}}), "URDF"),
    (dict(params={"weighting": "lasso"}), "weighting"),
])
def test_damaged_model_files_are_refused_in_one_line(planar_fits, tmp_path, change, word):
    good = tmp_path / "good.npz"
    planar_fits["zoh"].save(good)
    with pytest.raises(ModelFileError, match=word) as info:
        load_model(_damage(good, tmp_path / "bad.npz", **change))
    assert "\n" not in str(info.value) and "fix:" in str(info.value)


def test_from_state_checks_arrays_itself(planar_fits):
    model = planar_fits["zoh"]
    arrays, state = model.to_state()
    arrays["base_parameters"] = np.full_like(arrays["base_parameters"], np.nan)
    with pytest.raises(ModelFileError, match="NaN"):
        RigidBody.from_state(model.stored_params(), arrays, state, n=2, Tp=0.01, source="m.npz")


def test_a_urdf_robot_loads_only_beside_its_model_file(tmp_path):
    puma = rd.robots.puma560()
    rd.robots.to_urdf(puma, tmp_path / "arm.urdf")
    robot = rd.robots.from_urdf(tmp_path / "arm.urdf")
    data = rd.simulate(robot, random_fourier(paper_box(), 3), smooth(robot), T=5)
    model = RigidBody(robot=robot, discretisation="zoh", armature=False).fit(data)
    model.save(tmp_path / "urdf_model.npz")
    assert np.array_equal(load_model(tmp_path / "urdf_model.npz").predict(data), model.predict(data))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "urdf_model.npz").rename(elsewhere / "m.npz")
    (tmp_path / "arm.urdf").rename(tmp_path / "moved.urdf")
    with pytest.raises(ModelFileError, match="URDF"):
        load_model(elsewhere / "m.npz")


def test_errors_name_the_fix(planar_data):
    _, train, _ = planar_data
    with pytest.raises(SettingsError, match="needs the robot's kinematics: pass robot="):
        RigidBody().fit(train)
    with pytest.raises(DataError, match="2 joints but the robot puma560 has 6"):
        RigidBody(robot="puma560").fit(train)
    with pytest.raises(NotFittedError, match="not fitted"):
        RigidBody(robot="planar2").predict(train)
    with pytest.raises(NotFittedError):
        RigidBody(robot="planar2").inertia(np.zeros(2))
    with pytest.raises(TypeError, match="load it first"):
        RigidBody(robot="planar2").fit("train.npz")
    for bad in (dict(weighting="lasso"), dict(discretisation="euler"), dict(chunk_size=0), dict(rcond=2.0),
                dict(min_speed=-1.0), dict(coulomb="yes"), dict(robot=3.0), dict(robot="nonesuch")):
        with pytest.raises(SettingsError):
            RigidBody(**{"robot": "planar2", **bad}).fit(train)


def test_the_result_does_not_depend_on_chunks_or_workers(planar_data, planar_fits):
    _, train, _ = planar_data
    one = planar_fits["zoh"]
    chunked = RigidBody(robot=one.robot_, discretisation="zoh", chunk_size=137).fit(train)
    # other chunks sum the same squares in another order: equal to the rounding a least-squares
    # solution of this conditioning allows, norm-wise (a parameter near zero takes the others')
    rtol = lstsq_rtol(one.condition_number_, np.linalg.norm(one.residual_rms_), 
                      np.linalg.norm(np.sqrt(np.mean(train.tau**2, axis=0))))
    assert np.linalg.norm(chunked.base_parameters_ - one.base_parameters_) <= rtol * np.linalg.norm(one.base_parameters_)
    parallel = RigidBody(robot=one.robot_, discretisation="zoh", chunk_size=137, n_jobs=2).fit(train)
    assert np.array_equal(parallel.base_parameters_, chunked.base_parameters_)


def test_it_drives_computed_torque(planar_data, planar_fits):
    robot, _, test = planar_data
    model = planar_fits["zoh"]
    controller = rd.ComputedTorque(model)
    q, qd, q_d, qd_d, qdd_d = (np.array(v) for v in ([0.3, -0.2], [0.5, 1.0], [0.31, -0.18], [0.4, 1.1], [2.0, -3.0]))
    tau = controller.torque(0.0, q, qd, q_d, qd_d, qdd_d)
    qdd_cmd = qdd_d - 2 * controller.zeta * controller.omega_n * (qd - qd_d) - controller.omega_n**2 * (q - q_d)
    # its friction (in bias, at the measured q̇) is fed forward at the reference velocity instead
    expected = model.inertia(q) @ qdd_cmd + model.bias(q, qd) - model.friction(qd) + model.friction(qd_d)
    np.testing.assert_allclose(tau, expected, rtol=1e-12)
    np.testing.assert_allclose(tau, robot.inverse_dynamics(q, qd, qdd_cmd), rtol=1e-3)
    # in closed loop it tracks as computed torque with the true model does (to 1e-6 rad)
    tracked, ideal = (rd.simulate(robot, random_fourier(PLANAR_BOX, 2), c, T=3)
                      for c in (controller, rd.ComputedTorque(robot)))
    assert np.abs(tracked.q - ideal.q).max() < 1e-5


def test_memory_is_bounded_by_the_chunk_not_by_n():
    robot = rd.robots.planar2()
    t = np.arange(100_000) * 0.01
    q, qd, qdd = random_fourier(PLANAR_BOX, 4, period=50.0).evaluate(t)
    data = rd.Dataset(t, q, robot.inverse_dynamics(q, qd, qdd))
    data_bytes = data.t.nbytes + data.q.nbytes + data.tau.nbytes  # 4 MB
    tracemalloc.start()
    try:
        model = RigidBody(robot="planar2", discretisation="zoh", chunk_size=5000).fit(data)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    full_regressor = data.N * 2 * model.base_.p * 8  # 42 MB, never built
    assert peak < 3 * data_bytes and peak < 0.25 * full_regressor, peak  # measured 1.8x the data
    assert model.rank_ == model.n_base_  # (no wall-clock bound: the memory is the point)


# -- the PUMA target ----------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("switching", ["saturation", "sign"])
def test_puma_target_on_trajectories_it_never_saw(switching):
    robot = rd.robots.puma560()
    controller = rd.SlidingMode(robot, switching=switching)
    train = rd.simulate(robot, random_fourier(paper_box(), 1), controller, T=20)
    held_out = {"excitation": rd.simulate(robot, random_fourier(paper_box(), 2), controller, T=10),
                "paper test": rd.simulate(robot, rd.paper.test_trajectory(), controller, T=10)}
    factor = 1.0 if switching == "saturation" else 3.0
    for d in ("zoh", "paper"):
        model = RigidBody(robot="puma560", discretisation=d).fit(train)
        for name, test in held_out.items():
            e, s = torque_error_pct(model, test), skill(model, test)
            m = inertia_error(model, robot, test.q[::20])
            scale = 100 * np.sqrt(np.mean((model.predict_torque(test) - model.torque_input(test)) ** 2, axis=0)
                                  / np.mean(model.torque_input(train) ** 2, axis=0))
            print(f"{switching} {d} {name}: torque % {np.round(e, 4)} (of the training rms "
                  f"{np.round(scale, 4)}), skill {np.round(s, 4)}, M {m:.2e}")
            if d == "paper":
                assert m > 5e-3
                continue
            assert m < 1e-3 * factor and np.all(s < 0.01 * factor)
            if name == "excitation":
                assert np.all(e < 0.1 * factor)
            else:  # the wrist barely needs torque on the paper's line: 8-26 mN·m rms
                assert np.all(scale < 0.1 * factor)
