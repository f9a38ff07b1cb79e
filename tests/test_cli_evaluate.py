"""``robodyn evaluate`` beyond one step: every protocol in the text output and the JSON
(standard JSON: non-finite numbers as null), the figure, and the warnings a person must
read before trusting a model."""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.trajectories import CosineTrajectory

PNG = b"\x89PNG\r\n\x1a\n"


def _strict(text: str) -> dict:
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("evaluate")
    robot = rd.robots.planar2()
    controller = rd.SlidingMode(robot, switching="saturation", K=2.0, boundary=0.5)
    train = rd.simulate(robot, CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1),
                                                phi=(0.0, 0.5)), controller, T=4.0, progress=False)
    test = rd.simulate(robot, CosineTrajectory(q_min=(-0.8, -1.2), q_max=(0.9, 1.3), omega=(1.1, 2.5),
                                               phi=(0.3, 1.0)), controller, T=2.0, progress=False)
    test.save(folder / "test.npz")
    rd.IIM(epochs=60, progress=False).fit(train).save(folder / "iim.npz")
    return folder


def test_every_protocol_in_text_json_and_figure(files, capsys):
    out, fig = files / "scores.json", files / "scores.png"
    code = main(["evaluate", "--model", str(files / "iim.npz"), "--data", str(files / "test.npz"),
                 "--closed-loop", "--computed-torque", "--json", str(out), "--plot", str(fig)])
    printed, err = capsys.readouterr()
    assert code == 0, err
    scores = _strict(out.read_text())
    n = 2
    for key in ("Qav_deg", "Qmax_deg", "skill", "torque_rel_rms_pct"):
        assert len(scores[key]) == n, key
    assert set(scores["naive"]) >= {"Qav_deg", "Qmax_deg"} and set(scores["oracle"]) >= {"Qav_deg", "Qmax_deg"}
    np.testing.assert_allclose(scores["skill"], np.divide(scores["Qav_deg"], scores["naive"]["Qav_deg"]), rtol=1e-12)
    assert len(scores["free_run"]["time_to_threshold_s"]) == n
    assert len(scores["closed_loop"]["max_deviation_deg"]) == n
    # the floor of the closed loop: the true robot as the plant reproduces the record
    assert max(scores["closed_loop"]["true_robot"]["max_deviation_deg"]) < 1e-6
    control = scores["control"]
    assert max(control["true_model"]["max_error_deg"]) < max(control["pd_only"]["max_error_deg"])
    assert 0 <= scores["inertia"]["random"]["spd_fraction"] <= 1 and scores["inertia"]["random"]["N"] == 1000
    assert "series" not in scores
    for token in ("skill", "torque error", "free run", "closed loop", "CT, true M, H", "PD only", "M vs true M"):
        assert token in printed, token
    assert fig.read_bytes().startswith(PNG)


def test_an_overflowed_prediction_is_null_in_json_and_said_in_one_line(files, tmp_path, capsys):
    model = rd.load_model(files / "iim.npz")
    # the output neurons of every m̄_ij near the float limit: M̄ τ overflows, the weights are finite
    f, layout = model.network_.f_size, model.network_.f_layout
    for j in range(model.n_):
        model.weights_[:, j * f + layout.out_w.start: j * f + layout.out_b.stop] = 1e307
    broken = tmp_path / "broken.npz"
    model.save(broken)
    out = tmp_path / "s.json"
    code = main(["evaluate", "--model", str(broken), "--data", str(files / "test.npz"), "--no-free-run",
                 "--json", str(out)])
    printed, err = capsys.readouterr()
    assert code == 0, err
    scores = _strict(out.read_text())
    assert None in scores["Qav_deg"] or None in scores["Qmax_deg"]
    assert sum("overflowed" in line for line in printed.splitlines()) == 1
    assert "RuntimeWarning" not in err and err == ""


def test_a_model_that_loses_to_the_naive_predictor_says_so(files, capsys):
    code = main(["evaluate", "--model", str(files / "iim.npz"), "--data", str(files / "test.npz"), "--no-free-run"])
    printed, _ = capsys.readouterr()
    scores_line = [line for line in printed.splitlines() if line.startswith("skill")]
    assert code == 0 and scores_line
    skill = [float(v) for v in scores_line[0].split()[-2:]]
    assert ("loses to the naive predictor" in printed) == any(v >= 1 for v in skill)
