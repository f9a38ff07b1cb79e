"""What a newcomer reads: the protocol line names the torque the model is fed, and a log
given where a model is expected is called a log (issue 21, item 8)."""

from __future__ import annotations

import pytest

import robodyn as rd
from robodyn.models.rigid_body import RigidBody
from robodyn.reproduction.report import format_scores
from robodyn.errors import ModelFileError
from robodyn.models import load_model
from robodyn.trajectories import CosineTrajectory


@pytest.fixture(scope="module")
def planar_data():
    robot = rd.robots.planar2()
    controller = rd.SlidingMode(robot, switching="saturation", K=2.0, boundary=0.5)
    trajectory = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    return robot, rd.simulate(robot, trajectory, controller, T=1.0, progress=False)


@pytest.mark.parametrize("discretisation, torque", [("paper", "tau(k),"), ("zoh", "(tau(k-1) + tau(k))/2,")])
def test_the_protocol_line_names_the_torque_of_the_models_discretisation(planar_data, discretisation, torque):
    robot, data = planar_data
    model = RigidBody(robot=robot, discretisation=discretisation).fit(data)
    scores = rd.evaluate(model, data, robot=robot, free_run=False)
    assert f"q(k-1), {torque}" in scores["protocol"]
    assert f"protocol: {scores['protocol']}" in format_scores(scores)


@pytest.mark.parametrize("name", ["run.csv", "run.parquet", "run.mcap"])
def test_a_log_given_as_a_model_is_called_a_log_with_the_way_to_a_model(tmp_path, name):
    path = tmp_path / name
    path.write_text("t,q1_position\n0,1\n")
    with pytest.raises(ModelFileError) as caught:
        load_model(path)
    message = str(caught.value)
    assert "is a log" in message and "not a model file" in message and "robodyn train" in message
    assert "must be named .csv" not in message
    assert "\n" not in message
