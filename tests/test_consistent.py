"""Physically consistent identification: the SDP solver and the rigid-body fit that uses it.

Oracles: a closed-form least-squares case (the data's own parameters come back; an infinite
prior weight returns the prior), the planar arm's own parameters, and a real TIAGo log on
which plain least squares gives negative armature (tests/data, see its NOTICE).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd
from robodyn.identification import parameter_vector
from robodyn.identification.consistent import MARGIN, LeastSquares, is_consistent, solve
from robodyn.identification.pseudo_inertia import from_pseudo_inertia, pseudo_inertia
from robodyn.models.rigid_body import RigidBody

DATA = Path(__file__).parent / "data"
PAPER = {"discretisation": "paper"}  # the discretisation exact_data is exact for
TIAGO_JOINTS = ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 8)]
ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0.4 0 0.01"/><mass value="1.3"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial></link>
  <link name="fore"><inertial><origin xyz="0.35 0 0"/><mass value="0.7"/>
    <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 -1 0"/><limit lower="-3" upper="3" effort="50" velocity="5"/>
    <dynamics damping="0.3" friction="0.2"/></joint>
  <joint name="elbow" type="continuous"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.9 0 0"/><axis xyz="0 -1 0"/><dynamics damping="0.2" friction="0.1"/></joint>
</robot>
"""


def exact_data(robot, T=10.0, Tp=0.01, seed=0, tau_of=None) -> rd.Dataset:
    """Two cosines per joint; τ(k) the inverse dynamics at q(k), the backward difference and γ(k):
    exact for the paper's discretisation (PAPER below)."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(T / Tp)) * Tp
    w = np.array([1.3, 2.9])[:, None] * (1.0 + 0.37 * np.arange(robot.n))
    phase = rng.uniform(0, 2 * np.pi, (2, robot.n))
    q = 0.9 * np.cos(w[0] * t[:, None] + phase[0]) + 0.4 * np.cos(w[1] * t[:, None] + phase[1])
    v, g = (q[1:-1] - q[:-2]) / Tp, (q[2:] - 2 * q[1:-1] + q[:-2]) / Tp**2
    tau = np.zeros_like(q)
    tau[1:-1] = (tau_of or robot.inverse_dynamics)(q[1:-1], v, g)
    return rd.Dataset(t, q, tau)


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    path = tmp_path_factory.mktemp("consistent") / "arm.urdf"
    path.write_text(ARM)
    return rd.robots.from_urdf(path, friction=True)


def _random_bodies(rng, count: int) -> np.ndarray:
    """Strictly consistent standard parameters (count, 10): random positive definite J."""
    U = rng.normal(size=(count, 4, 4))
    return from_pseudo_inertia(U @ U.transpose(0, 2, 1) + 0.5 * np.eye(4))


# -- the solver on a closed-form case -------------------------------------------------------------
def test_the_solver_returns_the_datas_own_parameters_and_the_prior_at_infinite_weight():
    rng = np.random.default_rng(4)
    truth = _random_bodies(rng, 2).ravel()
    prior = _random_bodies(rng, 2).ravel()
    A = rng.normal(size=(60, 20))
    data = LeastSquares.from_matrix(A, A @ truth)
    bounded = np.zeros(20, bool)
    z, _ = solve(data, 0.0, prior, 2, bounded)  # exact data, no prior: the data's own parameters
    np.testing.assert_allclose(z, truth, rtol=0, atol=1e-10 * np.abs(truth).max())
    z, _ = solve(data, 1e12, prior, 2, bounded)  # the prior's weight → ∞: the prior (consistent)
    np.testing.assert_allclose(z, prior, rtol=0, atol=1e-9 * np.abs(prior).max())


def test_an_inconsistent_least_squares_answer_is_made_consistent_by_the_sdp():
    # the data ask for a body with negative mass: the answer is on the cone's boundary (within
    # the margin), and beats the closed-form answer clipped to consistency
    rng = np.random.default_rng(5)
    truth = from_pseudo_inertia(np.diag([0.3, 0.2, 0.1, -0.5]))  # m = −0.5 kg: impossible
    A = rng.normal(size=(40, 10))
    data = LeastSquares.from_matrix(A, A @ truth)
    z, method = solve(data, 1e-9, from_pseudo_inertia(np.diag([0.3, 0.2, 0.1, 1.0])), 1, np.zeros(10, bool))
    assert method != "closed form" and is_consistent(z, 1, np.zeros(10, bool), 0.5 * MARGIN)
    assert np.linalg.eigvalsh(pseudo_inertia(z)).min() == pytest.approx(MARGIN, rel=1e-2, abs=1e-7)
    w, V = np.linalg.eigh(pseudo_inertia(truth))
    clipped = from_pseudo_inertia((V * np.maximum(w, MARGIN)) @ V.T)
    assert data.value(z) < data.value(clipped)


# -- the rigid-body fit ------------------------------------------------------------------------
def test_the_planar_arm_gets_its_own_base_parameters_back():
    robot = rd.robots.planar2()
    model = RigidBody(robot="planar2", consistent=True, **PAPER).fit(exact_data(robot))
    truth = model.base_.project(parameter_vector(robot))
    # its links are thin rods (on the cone's boundary): the margin ε = 1e-6 (scaled) moves it
    size = np.abs(truth).max()
    np.testing.assert_allclose(model.base_parameters_, truth, rtol=0, atol=1e-5 * size)
    assert model.consistent_ is not None and model.consistent_["prior"] == "neutral"


def test_the_prior_weight_moves_the_fit_from_the_data_to_the_urdf(arm):
    # data of a copy 1.5x heavier than the URDF says: a small weight fits the data, a huge one
    # returns the URDF's own parameters. The efforts are N·m (effort_gain=False): with gains
    # identified, a uniformly heavier robot is the URDF's with gains 1.5 (the one scale the data
    # cannot tell from an effort unit, which the prior pins)
    data = exact_data(arm, tau_of=lambda q, v, g: 1.5 * arm.inverse_dynamics(q, v, g))
    urdf = parameter_vector(arm)
    small = RigidBody(robot=arm, prior_weight=1e-9, effort_gain=False, **PAPER).fit(data)
    # the cone is active here (the prior holds the unexcited parts at 1x): the interior-point
    # answer is good to about √(its gap tolerance 1e-9) ≈ 3e-5 of the parameters' scale
    np.testing.assert_allclose(small.base_parameters_, 1.5 * small.base_.project(urdf), rtol=0,
                               atol=3e-5 * np.abs(urdf).max())
    huge = RigidBody(robot=arm, prior_weight=1e12, effort_gain=False, **PAPER).fit(data)
    np.testing.assert_allclose(huge.full_parameters_, urdf, rtol=0, atol=1e-6 * np.abs(urdf).max())
    # with gains on by default, a robot 1.5x heavier is not taken for efforts in other units:
    # 1.5 lies inside the plausible range, so the gains stay 1 and the fit is the plain one
    gained = RigidBody(robot=arm, prior_weight=1e-9, **PAPER).fit(data)
    np.testing.assert_array_equal(gained.effort_gain_, 1.0)
    np.testing.assert_allclose(gained.base_parameters_, small.base_parameters_, rtol=1e-9, atol=1e-12)


def test_the_consistent_fit_is_the_default_for_a_urdf_and_is_recorded(arm):
    data = exact_data(arm)
    folder = Path(arm.path).parent  # a model file names a URDF beside it only
    model = RigidBody(robot=arm, **PAPER).fit(data)
    assert model.consistent_ is not None and model.consistent_["prior"] == "robot"
    assert RigidBody(robot="planar2").fit(exact_data(rd.robots.planar2())).consistent_ is None
    model.save(folder / "m.npz")
    again = rd.load_model(folder / "m.npz")
    assert again.consistent_ == model.consistent_
    np.testing.assert_array_equal(again.base_parameters_, model.base_parameters_)


def tiago_subset():
    from robodyn.logs import load_log

    mapping = {"t": "t", "q": [f"{j}_position" for j in TIAGO_JOINTS], "tau": [f"{j}_effort" for j in TIAGO_JOINTS]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = load_log(DATA / "tiago_subset.csv", mapping=mapping, resample="auto")[0]
        robot = rd.robots.from_urdf(DATA / "tiago_no_hand.urdf", joints=TIAGO_JOINTS)
    return robot, rd.Dataset(data.t, data.q, data.tau, meta={**data.meta, "effort_joints": [0, 1, 2, 3, 4]})


@pytest.mark.filterwarnings("ignore::robodyn.models.rigid_body.RankDeficientWarning")
def test_on_a_real_log_least_squares_gives_negative_armature_and_the_consistent_fit_does_not():
    robot, data = tiago_subset()
    rng = np.random.default_rng(8)
    grid = rng.uniform(-np.pi, np.pi, (300, robot.n))
    plain = RigidBody(robot=robot, consistent=False).fit(data)
    armature = [v for name, v in zip(plain.base_names_, plain.base_parameters_) if name.endswith("armature")]
    assert min(armature) < -0.01  # kg·m²: the unconstrained answer is not a robot
    assert np.mean(np.linalg.eigvalsh(plain.inertia(grid))[:, 0] > 0) < 0.5
    model = RigidBody(robot=robot).fit(data)
    drive = model.full_parameters_[10 * robot.n:]  # armature, viscous, Coulomb per joint
    assert np.all(drive >= 0)
    J = pseudo_inertia(model.full_parameters_[: 10 * robot.n].reshape(robot.n, 10))
    assert np.all(np.linalg.eigvalsh(J)[:, 0] > 0)
    M = model.inertia(grid)  # SPD by construction, at every state
    np.testing.assert_allclose(M, M.transpose(0, 2, 1), atol=1e-12 * np.abs(M).max())
    assert np.all(np.linalg.eigvalsh(M)[:, 0] > 0)


@pytest.mark.filterwarnings("ignore::robodyn.models.rigid_body.RankDeficientWarning")
def test_joints_without_effort_are_not_fitted():
    # joint 2's τ column is garbage, marked as not recorded: the fit does not depend on it
    robot = rd.robots.planar2()
    data = exact_data(robot)
    fits = []
    for garbage in (0.0, 123.0):
        tau = data.tau.copy()
        tau[:, 1] = garbage
        marked = rd.Dataset(data.t, data.q, tau, meta={"effort_joints": [0]})
        fits.append(RigidBody(robot="planar2", rcond=1e-9, **PAPER).fit(marked))
    np.testing.assert_array_equal(fits[0].base_parameters_, fits[1].base_parameters_)
    np.testing.assert_array_equal(fits[0].fitted_joints_, [0])
    assert fits[0].rows_used_[1] == 0


def test_a_torque_offset_per_joint_is_identified():
    robot = rd.robots.planar2()
    offset = np.array([0.7, -0.4])  # N·m
    data = exact_data(robot, tau_of=lambda q, v, g: robot.inverse_dynamics(q, v, g) + offset)
    model = RigidBody(robot="planar2", offset=True, **PAPER).fit(data)
    found = [v for name, v in zip(model.base_names_, model.base_parameters_) if name.endswith(".offset")]
    np.testing.assert_allclose(found, offset, rtol=1e-8)
    assert np.abs(model.predict_torque(data) - model.torque_input(data)).max() < 1e-8 * np.abs(data.tau).max()


def test_given_effort_scales_and_signs_make_the_efforts_torques():
    robot = rd.robots.planar2()
    data = exact_data(robot)
    gains = np.array([2.0, -0.5])  # N·m per effort unit: joint 2's sign is flipped
    recorded = rd.Dataset(data.t, data.q, data.tau / gains)
    plain = RigidBody(robot="planar2", **PAPER).fit(data)
    scaled = RigidBody(robot="planar2", effort_scale=tuple(gains), **PAPER).fit(recorded)
    np.testing.assert_allclose(scaled.base_parameters_, plain.base_parameters_, rtol=1e-9,
                               atol=1e-9 * np.abs(plain.base_parameters_).max())
    np.testing.assert_allclose(scaled.effort_gain_, 1.0 / gains, rtol=1e-12)  # the gain a given scale fixes
    # the model's torque for the log is in the log's units (gain × N·m), its torque input as recorded
    np.testing.assert_allclose(scaled.torque_input(recorded), plain.torque_input(data) / gains, rtol=1e-12)
    np.testing.assert_allclose(scaled.predict_torque(recorded), plain.predict_torque(data) / gains, rtol=1e-8,
                               atol=1e-9 * np.abs(data.tau).max())


def test_the_command_line_switches_the_consistent_fit_and_refuses_bad_scales(arm, tmp_path, capsys):
    from robodyn import cli

    folder = Path(arm.path).parent
    exact_data(arm).save(folder / "arm.npz")
    common = ["train", "--model", "rigid-body", "--robot", str(arm.path), "--data", str(folder / "arm.npz"),
              "--discretisation", "paper"]
    assert cli.main([*common, "--out", str(folder / "on.npz")]) == 0  # the default with a URDF
    assert rd.load_model(folder / "on.npz").consistent_["prior"] == "robot"
    assert "physically consistent (prior robot" in capsys.readouterr().out
    assert cli.main([*common, "--no-consistent", "--offset", "--out", str(folder / "off.npz")]) == 0
    off = rd.load_model(folder / "off.npz")
    assert off.consistent_ is None and off.offset
    for bad in (["--effort-scale", "1,0"], ["--effort-scale", "1,2,3"], ["--consistent", "--no-consistent"],
                ["--prior-weight", "-1"], ["--no-consistent", "--prior-weight", "0.1"]):
        assert cli.main([*common, *bad, "--out", str(tmp_path / "bad.npz")]) == 2, bad
        assert not (tmp_path / "bad.npz").exists()
    capsys.readouterr()


def test_a_flipped_or_scaled_effort_is_reported_against_the_urdfs_torque(arm):
    from robodyn.models.rigid_body_consistent import EffortWarning

    data = exact_data(arm)
    recorded = rd.Dataset(data.t, data.q, data.tau * [1.0, -1.0])  # the elbow's effort sign-flipped
    off = {"effort_gain": False, **PAPER}  # (with gains identified, the gains' warning speaks instead)
    with pytest.warns(EffortWarning, match="elbow.*sign is probably flipped"):
        model = RigidBody(robot=arm, **off).fit(recorded)
    np.testing.assert_allclose(model.urdf_effort_gain_, [1.0, -1.0], rtol=1e-8)
    with pytest.warns(EffortWarning, match="shoulder.*not in N.m"):
        RigidBody(robot=arm, **off).fit(rd.Dataset(data.t, data.q, data.tau * [0.01, 1.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", EffortWarning)
        RigidBody(robot=arm, **off).fit(data)  # efforts in N·m: no warning


def test_the_export_trusts_a_models_own_set_only_when_it_is_consistent_and_matches(arm):
    import copy

    from robodyn.export import physical_parameters

    model = RigidBody(robot=arm, **PAPER).fit(exact_data(arm))
    assert physical_parameters(model).prior == "fit"
    forged = copy.deepcopy(model)  # as a hostile model file could claim it
    forged.full_parameters_ = model.full_parameters_.copy()
    forged.full_parameters_[0] = -1.0  # a body of negative mass
    params = physical_parameters(forged)
    assert params.prior == "robot" and np.all(params.min_eigenvalues() > 0)
