"""One-step prediction on a record whose efforts are recorded on some joints only (issue 19
item 4): the effort joints' rows are predicted with the other joints' acceleration from the
past, the other joints are not recorded (null), and nothing from the future is used."""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.evaluation import evaluate
from robodyn.protocols import partial_prediction
from robodyn.trajectories import CosineTrajectory


@pytest.fixture(scope="module")
def records():
    robot = rd.robots.planar2()
    controller = rd.SlidingMode(robot, switching="saturation", K=2.0, boundary=0.5)
    reference = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    full = rd.simulate(robot, reference, controller, T=4.0, progress=False)
    tau = full.tau.copy()
    tau[:, 1] = 0.0  # joint 2's effort not recorded
    hidden = rd.Dataset(t=full.t, q=full.q, tau=tau, meta={**full.meta, "effort_joints": [0]})
    return robot, full, hidden


def _lag_bound_deg(robot, data) -> float:
    """Mean over k of Tp² |(M_EE⁻¹ M_EU)(γ_U(k) − γ_U(k−1))|, degrees: what taking the unrecorded
    joint's acceleration one sample late moves the predicted q_E by (γ_U(0) taken as 0)."""
    q, Tp = data.q, data.Tp
    gamma = (q[2:] - 2 * q[1:-1] + q[:-2]) / Tp**2
    past = np.vstack([np.zeros((1, 2)), gamma[:-1]])
    M = robot.inertia(q[1:-1])
    shift = Tp**2 * M[:, 0, 1] / M[:, 0, 0] * (gamma[:, 1] - past[:, 1])
    return float(np.rad2deg(np.abs(shift)).mean())


def test_effort_joints_stay_at_the_full_records_error_within_the_lag(records):
    robot, full, hidden = records
    model = rd.RigidBody(robot=robot, discretisation="zoh").fit(full)
    whole, part = (evaluate(model, d, free_run=False, inertia=False) for d in (full, hidden))
    bound = _lag_bound_deg(robot, hidden)
    # the effort joint: the full record's error plus at most what the one-sample lag of γ_U explains
    assert np.isfinite(part["Qav_deg"][0])
    assert part["Qav_deg"][0] <= whole["Qav_deg"][0] + 1.1 * bound
    assert part["oracle"]["Qav_deg"][0] <= whole["oracle"]["Qav_deg"][0] + 1.1 * bound
    assert part["skill"][0] < 0.1  # far below the naive predictor (zeros fed to joint 2: skill 7.6)
    # the unrecorded joint: not predicted, not scored
    for scores in (part, part["oracle"]):
        assert np.isnan(scores["Qav_deg"][1]) and np.isnan(scores["Qmax_deg"][1])
    assert np.isnan(part["skill"][1]) and part["one_step_recorded"] == [True, False]
    assert not any("overflowed" in w for w in part["warnings"])


@pytest.mark.parametrize("kind", [rd.NIIM, rd.IIM])
def test_the_papers_discrete_forms_predict_the_effort_rows(records, kind):
    robot, full, hidden = records
    model = kind(epochs=30, progress=False, discretisation="zoh", seed=0).fit(full)
    whole, part = (evaluate(model, d, free_run=False, inertia=False) for d in (full, hidden))
    assert np.isfinite(part["Qav_deg"][0]) and np.isnan(part["Qav_deg"][1])
    assert part["skill"][0] < 1.0  # beats the naive predictor, as on the full record
    assert whole["skill"][0] < 1.0


def test_no_future_sample_is_used(records):
    robot, _, hidden = records
    model = rd.RigidBody(robot=robot, discretisation="zoh").fit(records[1])
    k = 200  # the prediction of q(k+1): row k−1
    base = partial_prediction(model, hidden)[k - 1]
    changed = hidden.q.copy()
    changed[k + 1:] += 0.3  # every joint's future, q(k+1) on
    other = rd.Dataset(t=hidden.t, q=changed, tau=hidden.tau, meta=hidden.meta)
    np.testing.assert_array_equal(partial_prediction(model, other)[k - 1], base)


def test_evaluate_writes_null_and_says_not_recorded(records, tmp_path, capsys):
    robot, full, hidden = records
    rd.RigidBody(robot=robot, discretisation="zoh").fit(full).save(tmp_path / "rb.npz")
    hidden.save(tmp_path / "hidden.npz")
    code = main(["evaluate", "--model", str(tmp_path / "rb.npz"), "--data", str(tmp_path / "hidden.npz"),
                 "--no-free-run", "--json", str(tmp_path / "s.json")])
    printed, err = capsys.readouterr()
    assert code == 0, err
    scores = json.loads((tmp_path / "s.json").read_text())
    assert scores["Qav_deg"][1] is None and scores["Qmax_deg"][1] is None and scores["skill"][1] is None
    assert scores["oracle"]["Qav_deg"][1] is None and scores["Qav_deg"][0] is not None
    assert "one step: not recorded on q2" in printed


def test_predict_writes_nan_for_the_unrecorded_joint(records, tmp_path, capsys):
    robot, full, hidden = records
    rd.RigidBody(robot=robot, discretisation="zoh").fit(full).save(tmp_path / "rb.npz")
    hidden.save(tmp_path / "hidden.npz")
    code = main(["predict", "--model", str(tmp_path / "rb.npz"), "--data", str(tmp_path / "hidden.npz"),
                 "--out", str(tmp_path / "p.csv")])
    assert code == 0, capsys.readouterr().err
    table = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    assert np.all(np.isnan(table[:, 2])) and np.all(np.isfinite(table[:, 1]))
    np.testing.assert_allclose(table[:, 1], partial_prediction(rd.load_model(tmp_path / "rb.npz"), hidden)[:, 0],
                               rtol=0, atol=1e-12)
