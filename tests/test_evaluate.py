"""Quality indexes (eqs. 17-19) and the floors beside them."""

import numpy as np
import pytest

import robodyn as rd
from robodyn.evaluation import (lagged_prediction, naive_prediction, oracle_prediction, quality_indexes,
                              robot_from_meta)
from robodyn.trajectories import CosineTrajectory


def test_quality_indexes_closed_form():
    q_true = np.zeros((4, 2))
    q_pred = np.deg2rad([[1.0, -2.0], [-3.0, 0.0], [0.0, 0.0], [2.0, 2.0]])
    scores = quality_indexes(q_pred, q_true)
    np.testing.assert_allclose(scores["Qav_deg"], [1.5, 1.0], rtol=1e-12)
    np.testing.assert_allclose(scores["Qmax_deg"], [3.0, 2.0], rtol=1e-12)
    with pytest.raises(ValueError, match="equal"):
        quality_indexes(q_pred, q_true[:3])


def _dataset(q, Tp=0.01):
    q = np.asarray(q, dtype=float)
    return rd.Dataset(t=np.arange(len(q)) * Tp, q=q, tau=np.zeros_like(q))


def test_naive_and_lagged_predictions():
    q = np.array([[0.0], [1.0], [3.0], [6.0], [10.0]])
    data = _dataset(q)
    np.testing.assert_array_equal(naive_prediction(data)[:, 0], [2.0, 5.0, 9.0])  # 2q(k) - q(k-1)
    np.testing.assert_array_equal(lagged_prediction(data)[:, 0], [0.0, 1.0, 3.0])  # q(k-1)
    # a constant-acceleration motion: the naive floor errs by exactly Tp²·γ = 1 per step
    scores = quality_indexes(naive_prediction(data), q[2:])
    np.testing.assert_allclose(np.deg2rad(scores["Qav_deg"]), [1.0])


def test_oracle_floor_is_third_order_in_Tp_while_naive_is_second_order():
    # With smooth torque, the discrete model (1) with the true M and H errs only through the
    # held torque (half a sample, docs/paper.md, finding 4) and the backward-difference velocity:
    # both O(Tp³) per step, whereas the naive predictor errs by Tp²·|γ|.
    robot = rd.robots.planar2()
    trajectory = CosineTrajectory(q_min=(-1.0, -1.0), q_max=(1.0, 1.0), omega=(1.0, 1.7), phi=(0.0, 0.0))
    qav = {}
    for Tp in (0.01, 0.005):
        data = rd.simulate(robot, trajectory, rd.ComputedTorque(robot), Tp=Tp, T=5)
        q_true = data.q[2:]
        qav[Tp] = (np.asarray(quality_indexes(oracle_prediction(data, robot), q_true)["Qav_deg"]),
                   np.asarray(quality_indexes(naive_prediction(data), q_true)["Qav_deg"]))
    oracle_ratio = qav[0.01][0] / qav[0.005][0]
    naive_ratio = qav[0.01][1] / qav[0.005][1]
    np.testing.assert_allclose(naive_ratio, 4.0, rtol=0.05)
    assert np.all(oracle_ratio > 6.5)
    assert np.all(qav[0.01][0] < 0.25 * qav[0.01][1])


def test_robot_from_meta_rebuilds_the_simulated_robot():
    robot = rd.robots.planar2(m2=2.5)
    trajectory = CosineTrajectory(q_min=(0.0, 0.0), q_max=(0.5, 0.5), omega=(1.0, 1.0), phi=(0.0, 0.0))
    data = rd.simulate(robot, trajectory, rd.ComputedTorque(robot), T=0.1)
    rebuilt = robot_from_meta(data.meta)
    q = np.array([0.3, -0.2])
    np.testing.assert_allclose(rebuilt.inertia(q), robot.inertia(q), rtol=1e-15)
    assert robot_from_meta({}) is None
    assert robot_from_meta({"robot": {"name": "no-such-robot"}}) is None


def test_the_advice_names_the_joints_that_lose_and_what_a_near_one_skill_means():
    from robodyn.evaluation import advice

    near = advice({"skill": [0.5, 1.02, None, float("nan")]})
    assert len(near) == 1 and "q2 (1.02)" in near[0] and "q3" not in near[0] and "q4" not in near[0]
    assert "torque error larger than the inertial torque" in near[0]
    far = advice({"skill": [0.5, 1.02, float("inf"), 40.0]})
    assert "q3 (inf)" in far[0] and "q4 (40)" in far[0] and "learnt nothing usable" in far[0]
    assert advice({"skill": [0.2, 0.9]}) == []
