"""Protocols beyond one-step prediction (robodyn.protocols), checked with the true robot as a
'perfect model' and with deliberately wrong models.

Units: SI and radians inside; the protocols report errors in degrees, times in s.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn as rd
from robodyn import protocols as P
from robodyn.errors import RobodynError
from robodyn.identification.fourier import FourierTrajectory
from robodyn.io.meta import dumps_json


class TrueModel:
    """The robot itself behind an identified model's interface (friction inside bias)."""

    kind = "true"

    def __init__(self, robot, Tp=0.01, discretisation="zoh"):
        self.robot, self.n_, self.Tp_, self.discretisation = robot, robot.n, Tp, discretisation

    def inertia(self, q):
        return self.robot.inertia(q)

    def bias(self, q, qd):
        return self.robot.bias(q, qd)


class WrongInertia(TrueModel):
    """The true bias with M transformed by ``change(M)`` (applied to each (n, n) matrix)."""

    def __init__(self, robot, change):
        super().__init__(robot)
        self.change = change

    def inertia(self, q):
        M = np.asarray(self.robot.inertia(q))
        return self.change(M) if M.ndim == 2 else np.stack([self.change(m) for m in M])


def _indefinite(M):
    out = M.copy()
    out[0, 0] -= np.trace(M)  # a negative diagonal entry: not positive definite
    return out


def _singular(M):
    out = M.copy()
    out[0, :] = out[:, 0] = 0.0
    return out


PLANAR_REF = rd.CosineTrajectory.from_degrees((-30.0, 10.0), (60.0, 100.0), 18.0, 0.0)


@pytest.fixture(scope="module")
def puma_sat(puma):
    return rd.simulate(puma, rd.paper.test_trajectory(), rd.SlidingMode(puma, switching="saturation"))


@pytest.fixture(scope="module")
def planar_friction():
    return rd.robots.planar2(viscous=(0.3, 0.2), coulomb=(0.2, 0.1))


@pytest.fixture(scope="module")
def planar_sat(planar_friction):
    robot = planar_friction
    return rd.simulate(robot, PLANAR_REF, rd.SlidingMode(robot, switching="saturation"), T=5.0)


# ------------------------------------------------------------------------------ ModelPlant

def test_model_plant_is_the_robot_for_the_true_model(planar_friction, puma):
    rng = np.random.default_rng(1)
    for robot in (planar_friction, puma):
        plant = P.ModelPlant(TrueModel(robot))
        q, qd, tau = (rng.normal(size=(5, robot.n)) for _ in range(3))
        np.testing.assert_allclose(plant.forward_dynamics(q, qd, tau), robot.forward_dynamics(q, qd, tau),
                                   rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(plant.forward_dynamics(q[0], qd[0], tau[0]),
                                   robot.forward_dynamics(q[0], qd[0], tau[0]), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(plant.forward_dynamics(q[0].tolist(), qd[0], tau[0]),
                                   robot.forward_dynamics(q[0], qd[0], tau[0]), rtol=1e-9, atol=1e-9)
        assert plant.n == robot.n and plant.describe() == {"name": "identified", "kind": "true"}


def test_model_plant_gives_nan_where_M_is_singular(puma):
    plant = P.ModelPlant(WrongInertia(puma, _singular))
    q = np.zeros((3, 6))
    assert np.all(np.isnan(plant.forward_dynamics(q[0], q[0], q[0])))
    assert np.all(np.isnan(plant.forward_dynamics(q, q, q)))
    with pytest.raises(RobodynError, match="inertia"):
        P.ModelPlant(object())


# ------------------------------------------------------------------------------ one-step

def test_skill_is_the_ratio_to_the_naive_qav():
    out = P.skill({"Qav_deg": [0.5, None, 2.0]}, {"Qav_deg": [1.0, 1.0, 0.0]})
    assert out["skill"][0] == 0.5 and np.isnan(out["skill"][1]) and out["skill"][2] == np.inf
    assert P.skill([1.0, 3.0], [2.0, 1.0])["skill"] == [0.5, 3.0]


@pytest.mark.parametrize("which, ratio", [("planar", 10), ("planar_friction", 3), ("puma", 10)])
def test_true_model_torque_error_tiny_with_zoh_larger_with_paper(which, ratio, request):
    # measured (smooth SMC): zoh <= 0.0006 %, paper 0.16-0.35 % (PUMA and frictionless planar);
    # with Coulomb friction, whose sign flips inside a sample, zoh 0.015-0.036 %, paper ~0.2 %
    robot = request.getfixturevalue({"planar": "planar", "planar_friction": "planar_friction", "puma": "puma"}[which])
    if which == "puma":
        data = request.getfixturevalue("puma_sat")
    elif which == "planar":
        data = rd.simulate(robot, PLANAR_REF, rd.SlidingMode(robot, switching="saturation"), T=5.0)
    else:
        data = request.getfixturevalue("planar_sat")
    zoh = np.array(P.torque_error(TrueModel(robot, discretisation="zoh"), data)["torque_rel_rms_pct"])
    paper_result = P.torque_error(TrueModel(robot, discretisation="paper"), data, keep_series=True)
    paper = np.array(paper_result["torque_rel_rms_pct"])
    assert np.all(zoh < 0.1) and np.all(paper > ratio * zoh) and np.all(paper > 0.1)
    series = paper_result["series"]
    assert series["tau_hat"].shape == series["tau"].shape == (data.N - 2, data.n)
    assert P.torque_error(TrueModel(robot, discretisation="paper"), data, discretisation="zoh",
                          chunk=7)["torque_rel_rms_pct"] == pytest.approx(zoh.tolist(), rel=1e-9)


# ------------------------------------------------------------------------------ multi-step

def test_closed_loop_with_the_true_model_reproduces_the_record(puma):
    reference = rd.paper.test_trajectory()
    data = rd.simulate(puma, reference, rd.SlidingMode(puma, switching="saturation"), T=3.0)
    rebuilt, why = P.reference_from_meta(data.meta, n=6)
    controller, why_c = P.controller_from_meta(data.meta, puma)
    assert why == why_c == ""
    out = P.closed_loop(TrueModel(puma), data, rebuilt, controller, robot=puma, keep_series=True)
    assert out["diverged_at_s"] is None and "reference" in out["qd0_estimate"]
    assert max(out["max_deviation_deg"]) < 1e-3  # measured ~5e-12 deg
    assert max(out["true_robot"]["max_deviation_deg"]) < 1e-6
    assert out["series"]["error_deg"].shape == (data.N, 6)
    # from the difference estimate of q̇(0) the smooth loop stays within the same bound
    estimated = P.closed_loop(TrueModel(puma), data, rebuilt, controller, qd0=P.initial_velocity(data.q, data.Tp))
    assert max(estimated["max_deviation_deg"]) < 1e-3
    json.loads(dumps_json({k: v for k, v in out.items() if k != "series"}))


def test_closed_loop_reads_the_reference_at_the_records_own_times(puma):
    """A slice of a record starts later on its reference: the true robot replayed on it
    deviates ~0, as on the whole record (63°/116° when the reference was read from t = 0)."""
    data = rd.simulate(puma, rd.paper.test_trajectory(), rd.SlidingMode(puma, switching="saturation"), T=3.0)
    reference, _ = P.reference_from_meta(data.meta, n=6)
    controller, _ = P.controller_from_meta(data.meta, puma)
    part = data.slice(150, None)
    assert part.t[0] == pytest.approx(150 * data.Tp)
    out = P.closed_loop(TrueModel(puma), part, reference, controller, robot=puma)
    assert out["diverged_at_s"] is None  # q(0) is off the reference: q̇(0) by the difference
    assert max(out["max_deviation_deg"]) < 1e-3
    assert max(out["true_robot"]["max_deviation_deg"]) < 1e-3
    floor = P.closed_loop_floor(puma, part, reference, controller)
    assert max(floor["max_deviation_deg"]) < 1e-3


def test_closed_loop_with_friction_planar(planar_sat, planar_friction):
    controller, why = P.controller_from_meta(planar_sat.meta, planar_friction)
    reference, _ = P.reference_from_meta(planar_sat.meta)
    out = P.closed_loop(TrueModel(planar_friction), planar_sat, reference, controller)
    assert why == "" and max(out["max_deviation_deg"]) < 1e-3


def test_free_run_of_the_true_puma_falls_under_gravity(puma_sat, puma):
    free = P.free_run(TrueModel(puma), puma_sat, keep_series=True)
    # finding 5: the unactuated PUMA falls; the O(Tp²) error of the estimated q̇(0) grows
    # to 1° within the 10 s record (measured 7-10 s) although it is < 1e-3° after 1 s
    assert min(free["time_to_threshold_s"]) < 9.0 and not all(free["held"])
    assert free["series"]["error_deg"][:101].max() < 1e-3
    assert "q(2)" in free["qd0_estimate"]


def test_free_run_of_a_planar_arm_without_gravity_holds(planar_zero_g):
    data = rd.simulate(planar_zero_g, PLANAR_REF, rd.SlidingMode(planar_zero_g, switching="saturation"), T=10.0)
    free = P.free_run(TrueModel(planar_zero_g), data)
    assert all(free["held"]) and free["time_to_threshold_s"] == [pytest.approx(9.99)] * 2
    assert max(free["max_error_deg"]) < 1e-3 and free["diverged_at_s"] is None
    assert max(free["Qav_deg"]) < 1e-3


def test_computed_torque_with_the_true_model_beats_pd_tenfold(puma):
    out = P.computed_torque_tracking(puma, TrueModel(puma), rd.paper.test_trajectory(), duration=3.0, Tp=0.01)
    model, true, pd = (np.array(out[k]["max_error_deg"]) for k in ("model", "true_model", "pd_only"))
    np.testing.assert_allclose(model, true, rtol=1e-6, atol=1e-9)
    assert pd.max() > 10 * model.max()          # measured: 1.3° against 0.004° over 10 s
    assert np.all(pd[1:3] > 10 * model[1:3])    # the joints gravity loads
    assert all(out[k]["diverged_at_s"] is None for k in ("model", "true_model", "pd_only"))


def test_singular_model_reports_divergence_instead_of_raising(planar, puma):
    data = rd.simulate(planar, PLANAR_REF, rd.SlidingMode(planar, switching="saturation"), T=1.0)
    model = WrongInertia(planar, _singular)
    free = P.free_run(model, data)
    assert free["diverged_at_s"] == pytest.approx(0.01) and not any(free["held"])
    reference, _ = P.reference_from_meta(data.meta)
    controller, _ = P.controller_from_meta(data.meta, planar)
    loop = P.closed_loop(model, data, reference, controller, robot=planar)
    assert loop["diverged_at_s"] is not None and loop["true_robot"]["diverged_at_s"] is None
    out = P.computed_torque_tracking(planar, model, PLANAR_REF, duration=1.0, Tp=0.01)
    assert set(out) >= {"model", "true_model", "pd_only"}
    json.loads(dumps_json(out))


# ------------------------------------------------------------------------------ inertia

def test_inertia_errors_of_true_scaled_and_indefinite_models(puma_sat, puma):
    true = P.inertia_errors(TrueModel(puma), puma, puma_sat, n_random=200)
    for part in ("data", "random"):
        assert true[part]["spd_fraction"] == 1.0 and true[part]["rel_frobenius_error"]["max"] == 0.0
        assert true[part]["condition_number"]["max"] > 1.0
    scaled = P.inertia_errors(WrongInertia(puma, lambda M: 1.1 * M), puma, puma_sat, n_random=200)
    for part in ("data", "random"):
        assert scaled[part]["rel_frobenius_error"]["median"] == pytest.approx(0.1, rel=1e-12)
        assert scaled[part]["rel_frobenius_error"]["max"] == pytest.approx(0.1, rel=1e-12)
        assert scaled[part]["row_rel_error_median"] == pytest.approx([0.1] * 6, rel=1e-12)
        assert scaled[part]["condition_number"]["median"] == pytest.approx(
            true[part]["condition_number"]["median"], rel=1e-9)
    indefinite = P.inertia_errors(WrongInertia(puma, _indefinite), puma, puma_sat, n_random=50)
    assert indefinite["data"]["spd_fraction"] == indefinite["random"]["spd_fraction"] == 0.0
    assert indefinite["data"]["symmetric_fraction"] == 1.0
    skew = np.zeros((6, 6))
    skew[0, 1], skew[1, 0] = 0.01, -0.01
    asymmetric = P.inertia_errors(WrongInertia(puma, lambda M: M + skew), puma, puma_sat, n_random=0,
                                  max_samples=100)
    assert asymmetric["data"]["N"] == 100 and "random" not in asymmetric
    assert asymmetric["data"]["symmetric_fraction"] == 0.0 and asymmetric["data"]["positive_definite_fraction"] == 1.0
    json.loads(dumps_json(true))


# ------------------------------------------------------------------------------ from meta

@pytest.mark.parametrize("switching", ["sign", "saturation"])
def test_reference_and_controller_round_trip(planar, switching):
    original = rd.SlidingMode(planar, switching=switching, lam=(7.0, 9.0), K=(1.5, 0.5), boundary=(0.1, 0.2))
    data = rd.simulate(planar, PLANAR_REF, original, T=0.5)
    meta = json.loads(json.dumps(data.meta))  # as a file would give it back
    reference, why = P.reference_from_meta(meta, n=2)
    assert why == ""
    for a, b in zip(reference.evaluate(data.t), PLANAR_REF.evaluate(data.t)):
        np.testing.assert_array_equal(a, b)
    controller, why = P.controller_from_meta(meta, planar)
    assert why == "" and isinstance(controller, rd.SlidingMode)
    rng = np.random.default_rng(0)
    for k in (0, 10, 40):
        state = rng.normal(size=2), rng.normal(size=2)
        ref = [x[k] for x in PLANAR_REF.evaluate(data.t)]
        np.testing.assert_array_equal(controller.torque(data.t[k], *state, *ref), original.torque(data.t[k], *state, *ref))


def test_fourier_and_computed_torque_round_trip(planar):
    fourier = FourierTrajectory(period=4.0, q0=(0.3, -0.2), a=((0.2, 0.1), (0.05, -0.1)), b=((0.0, 0.1), (0.1, 0.0)))
    data = rd.simulate(planar, fourier, rd.ComputedTorque(planar, omega_n=15.0, zeta=0.8), T=0.3)
    meta = json.loads(json.dumps(data.meta))
    reference, why = P.reference_from_meta(meta, n=2)
    assert why == "" and reference == fourier
    controller, why = P.controller_from_meta(meta, planar)
    assert why == "" and (controller.omega_n, controller.zeta) == (15.0, 0.8)
    assert P.reference_from_meta({"trajectory": "paper-test"})[0] == rd.paper.test_trajectory()
    assert isinstance(P.controller_from_meta({"controller": "smc-sat"}, planar)[0], rd.SlidingMode)
    _, note = P.controller_from_meta(meta, rd.robots.planar2(m2=3.0))
    assert note.startswith("note:")


_SMC = {"kind": "sliding_mode", "switching": "saturation", "lam": [10.0, 10.0], "K": [1.0, 1.0],
        "boundary": [0.05, 0.05]}
_COS = {"kind": "cosine", "q_min": [0.0, 0.0], "q_max": [1.0, 1.0], "omega": [0.3, 0.3], "phi": [0.0, 0.0]}
_FOU = {"kind": "fourier", "period": 2.0, "q0": [0.0, 0.0], "a": [[0.1, 0.1]], "b": [[0.0, 0.0]]}

HOSTILE_TRAJECTORIES = [
    None, [], "text", 5, {}, {"trajectory": None}, {"trajectory": 5}, {"trajectory": []},
    {"trajectory": "nonsense" * 10**5}, {"trajectory": {"kind": 5}}, {"trajectory": {"kind": "spline"}},
    {"trajectory": {"kind": "cosine"}}, {"trajectory": {**_COS, "q_min": "0.0"}},
    {"trajectory": {**_COS, "q_min": ["0", "0"]}}, {"trajectory": {**_COS, "q_min": [True, 0.0]}},
    {"trajectory": {**_COS, "q_min": [0.0] * 10**6}}, {"trajectory": {**_COS, "phi": [0.0]}},
    {"trajectory": {**_COS, "omega": [float("nan"), 0.3]}}, {"trajectory": {**_COS, "q_max": [-1.0, 1.0]}},
    {"trajectory": {**_COS, "q_min": [0.0, 0.0, 0.0], "q_max": [1.0] * 3, "omega": [1.0] * 3, "phi": [0.0] * 3}},
    {"trajectory": {**_COS, "name": {"x": 1}}}, {"trajectory": {**_FOU, "period": "2"}},
    {"trajectory": {**_FOU, "period": -1.0}}, {"trajectory": {**_FOU, "a": [0.1, 0.1]}},
    {"trajectory": {**_FOU, "a": [[0.1]]}}, {"trajectory": {**_FOU, "a": [[0.1, 0.1]] * 101, "b": [[0.0, 0.0]] * 101}},
    {"trajectory": {**_FOU, "b": [[0.0, 0.0], [0.0, 0.0]]}}, {"trajectory": {**_FOU, "q0": {"0": 1}}},
]


@pytest.mark.parametrize("meta", HOSTILE_TRAJECTORIES, ids=range(len(HOSTILE_TRAJECTORIES)))
def test_hostile_trajectory_meta_gives_none_with_a_reason(meta):
    reference, reason = P.reference_from_meta(meta, n=2)
    assert reference is None and isinstance(reason, str) and 0 < len(reason) <= 300


HOSTILE_CONTROLLERS = [
    None, {"controller": 3}, {"controller": "smc-turbo"}, {"controller": {}}, {"controller": {"kind": None}},
    {"controller": {"kind": "pid"}}, {"controller": {**_SMC, "switching": "chatter"}},
    {"controller": {**_SMC, "lam": "10"}}, {"controller": {**_SMC, "lam": [10.0]}},
    {"controller": {**_SMC, "K": [1.0] * 10**6}}, {"controller": {**_SMC, "K": ["1", "1"]}},
    {"controller": {**_SMC, "lam": [0.0, 10.0]}}, {"controller": {**_SMC, "boundary": [-1.0, 0.05]}},
    {"controller": {**_SMC, "boundary": None}}, {"controller": {**_SMC, "lam": [float("inf"), 1.0]}},
    {"controller": {"kind": "computed_torque", "omega_n": "20", "zeta": 1.0}},
    {"controller": {"kind": "computed_torque", "omega_n": -20.0, "zeta": 1.0}},
    {"controller": {"kind": "computed_torque", "omega_n": 20.0}},
]


@pytest.mark.parametrize("meta", HOSTILE_CONTROLLERS, ids=range(len(HOSTILE_CONTROLLERS)))
def test_hostile_controller_meta_gives_none_with_a_reason(meta, planar):
    controller, reason = P.controller_from_meta(meta, planar)
    assert controller is None and isinstance(reason, str) and 0 < len(reason) <= 300


def test_controller_needs_a_robot():
    controller, reason = P.controller_from_meta({"controller": _SMC}, None)
    assert controller is None and "robot" in reason


# ------------------------------------------------------------------------------ a trained model

@pytest.fixture(scope="module")
def niim_and_data(puma):
    train = rd.simulate(puma, rd.paper.train_trajectory(), rd.SlidingMode(puma, switching="saturation"), T=2.0)
    return rd.NIIM(epochs=50, progress=False).fit(train), train


def test_a_trained_niim_goes_through_every_protocol(niim_and_data, puma):
    model, data = niim_and_data
    scores = rd.evaluate(model, data, robot=puma)
    results = {
        "skill": P.skill(scores, scores["naive"]),
        "torque": P.torque_error(model, data),
        "free_run": P.free_run(model, data),
        "inertia": P.inertia_errors(model, puma, data, n_random=100),
    }
    reference, _ = P.reference_from_meta(data.meta, n=6)
    controller, _ = P.controller_from_meta(data.meta, puma)
    results["closed_loop"] = P.closed_loop(model, data, reference, controller, robot=puma)
    results["control"] = P.computed_torque_tracking(puma, model, reference, duration=1.0, Tp=data.Tp)
    parsed = json.loads(dumps_json(results))
    assert len(parsed["skill"]["skill"]) == len(parsed["torque"]["torque_rel_rms_pct"]) == 6
    assert len(parsed["free_run"]["time_to_threshold_s"]) == len(parsed["closed_loop"]["max_deviation_deg"]) == 6
    assert len(parsed["control"]["model"]["max_error_deg"]) == 6 and 0 <= parsed["inertia"]["data"]["spd_fraction"] <= 1
    short_t = rd.Dataset(t=2 * data.t, q=data.q, tau=data.tau)
    with pytest.raises(rd.DataError, match="sampling time"):
        P.torque_error(model, short_t)
    with pytest.raises(rd.DataError, match="sampling time"):
        P.free_run(model, short_t)


def test_initial_velocity_is_exact_for_a_quadratic_and_replay_holds_each_sample():
    Tp, v, a = 0.01, np.array([0.3, -1.0]), np.array([2.0, 5.0])
    t = np.arange(5) * Tp
    q = np.outer(t, v) + 0.5 * np.outer(t**2, a)
    np.testing.assert_allclose(P.initial_velocity(q, Tp), v, rtol=1e-12)
    replay = P.ReplayTorque(np.arange(6.0).reshape(3, 2), Tp)
    assert replay.torque(0.02 - 1e-12, None, None, None, None, None).tolist() == [4.0, 5.0]
    assert replay.torque(1.0, None, None, None, None, None).tolist() == [4.0, 5.0]


@pytest.mark.slow
@pytest.mark.parametrize("switching", ["saturation", "sign"])
def test_puma_figures_on_the_paper_test_trajectory(puma, switching):
    """The figures quoted for the PUMA 560 on the paper's test trajectory (10 s)."""
    reference = rd.paper.test_trajectory()
    data = rd.simulate(puma, reference, rd.SlidingMode(puma, switching=switching))
    paper = np.array(P.torque_error(TrueModel(puma, discretisation="paper"), data)["torque_rel_rms_pct"])
    zoh = np.array(P.torque_error(TrueModel(puma, discretisation="zoh"), data)["torque_rel_rms_pct"])
    assert np.all(paper > 10 * zoh)
    assert zoh.max() < (0.001 if switching == "saturation" else 1.0)
    free = P.free_run(TrueModel(puma), data)
    assert not all(free["held"])
    exact = P.free_run(TrueModel(puma), data, qd0=reference.evaluate(0.0)[1])
    assert all(exact["held"])  # the exact initial state reproduces the record: the error is the q̇(0) estimate's
    controller, _ = P.controller_from_meta(data.meta, puma)
    loop = P.closed_loop(TrueModel(puma), data, reference, controller, robot=puma)
    assert max(loop["max_deviation_deg"]) < 1e-9
    control = P.computed_torque_tracking(puma, TrueModel(puma), reference, duration=10.0, Tp=0.01)
    assert max(control["pd_only"]["max_error_deg"]) > 100 * max(control["model"]["max_error_deg"])
