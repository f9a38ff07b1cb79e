"""``robodyn train --model hybrid`` and the verbs that take its model file.

Units: files in SI and radians.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main

from planar_episodes import excitation


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """One 3 s episode of the planar arm with friction, and a held-out one, as .npz."""
    folder = tmp_path_factory.mktemp("hybrid_cli")
    arm = rd.robots.planar2(viscous=[0.3, 0.2], coulomb=[0.5, 0.3])
    rng = np.random.default_rng(0)
    control = rd.SlidingMode(arm, switching="saturation")
    for name in ("train.npz", "test.npz"):
        rd.simulate(arm, excitation(rng, period=3.0), control, T=3.0, progress=False).save(folder / name)
    return folder


def test_train_evaluate_predict_a_hybrid(log, capsys):
    model, scores, pred = log / "h.npz", log / "scores.json", log / "pred.csv"
    code = main(["train", "--model", "hybrid", "--robot", "planar2", "--data", str(log / "train.npz"),
                 "--hidden", "8", "--epochs", "10", "--seed", "1", "--discretisation", "zoh", "--out", str(model)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "Hybrid" in out and "rigid-body alone" in out
    loaded = rd.load_model(model)
    assert loaded.hidden == (8,) and loaded.seed == 1 and loaded.epochs == 10 and loaded.inputs == "joint"
    assert loaded.rigid_body.discretisation == "zoh" and loaded.n_iter_ <= 10
    assert main(["evaluate", "--model", str(model), "--data", str(log / "test.npz"), "--json", str(scores)]) == 0
    result = json.loads(scores.read_text())
    assert result["model"] == "Hybrid" and np.all(np.isfinite(result["torque_rel_rms_pct"]))
    assert main(["predict", "--model", str(model), "--data", str(log / "test.npz"), "--out", str(pred)]) == 0
    assert pred.read_text().splitlines()[0] == "index,q1,q2"


@pytest.mark.parametrize("argv, token", [
    (["--model", "hybrid"], "--robot"),
    (["--model", "rigid-body", "--robot", "planar2", "--residual-inputs", "state"], "--residual-inputs"),
    (["--model", "rigid-body", "--robot", "planar2", "--hidden", "4"], "--hidden"),
])
def test_bad_hybrid_options_exit_2_with_one_line(log, capsys, argv, token):
    out = log / "never.npz"
    code = main(["train", *argv, "--data", str(log / "train.npz"), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1 and token in err and not out.exists()


def test_a_hybrid_of_a_urdf_robot_names_its_urdf_beside_the_model_file(log, tmp_path, capsys):
    """The URDF of the rigid-body part is copied beside the model and named relative to it,
    as a rigid-body model's is, so the folder loads anywhere."""
    from test_robots_urdf import ARM, planar2_urdf

    (tmp_path / "robot").mkdir()
    (tmp_path / "models").mkdir()
    urdf = tmp_path / "robot" / "arm.urdf"
    urdf.write_text(planar2_urdf(**ARM))
    model = tmp_path / "models" / "h.npz"
    code = main(["train", "--model", "hybrid", "--robot", str(urdf), "--data", str(log / "train.npz"),
                 "--epochs", "3", "--out", str(model)])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "models" / "arm.urdf").read_bytes() == urdf.read_bytes()
    meta = json.loads(str(np.load(model)["meta"]))
    assert meta["params"]["rigid_body"]["RigidBody"]["robot"]["path"] == "arm.urdf"
    assert meta["state"]["rigid_body"]["robot"]["path"] == "arm.urdf"
    moved = tmp_path / "elsewhere"
    (tmp_path / "models").rename(moved)
    assert rd.load_model(moved / "h.npz").kind == "Hybrid"
