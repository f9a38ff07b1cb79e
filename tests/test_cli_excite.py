"""``robodyn excite`` and ``robodyn simulate --trajectory``: the identification path's first
two steps from the command line, and their refusals.

Units: the trajectory file in rad; the box options in degrees (they say so).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.identification import load_trajectory


def run(capsys, argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


BOX = ["--q-min-deg", "-40", "-80", "--q-max-deg", "40", "80"]


@pytest.fixture(scope="module")
def planar_excitation(tmp_path_factory):
    folder = tmp_path_factory.mktemp("excite")
    path = folder / "traj.json"
    code = main(["excite", "--robot", "planar2", *BOX, "--starts", "3", "--time-budget", "10",
                 "--qd-max", "2", "--qdd-max", "10", "--out", str(path)])
    assert code == 0
    return folder, path


def test_excite_writes_a_trajectory_inside_its_limits(planar_excitation):
    _, path = planar_excitation
    doc = json.loads(path.read_text())
    assert doc["kind"] == "fourier" and doc["period"] == 10.0
    assert len(doc["q0"]) == 2 and len(doc["a"]) == 5 and len(doc["a"][0]) == 2
    assert 1 < doc["condition_number"] < 200
    trajectory = load_trajectory(path)
    q, qd, qdd = trajectory.evaluate(np.linspace(0, 10, 20001))
    assert np.all(np.rad2deg(q) >= [-40 - 1e-9, -80 - 1e-9]) and np.all(np.rad2deg(q) <= [40 + 1e-9, 80 + 1e-9])
    assert np.abs(qd).max() <= 2 + 1e-9 and np.abs(qdd).max() <= 10 + 1e-9


def test_simulate_follows_the_excitation(planar_excitation, capsys):
    folder, path = planar_excitation
    out = folder / "exc.npz"
    code, printed, err = run(capsys, ["simulate", "--robot", "planar2", "--trajectory", path, "--controller",
                                      "smc-sat", "--duration", "4", "--out", out])
    assert code == 0, err
    data = rd.load_dataset(out)
    assert data.N == 400 and data.meta["trajectory"]["kind"] == "fourier"
    reference = load_trajectory(path).evaluate(data.t)[0]
    assert np.max(np.abs(np.rad2deg(data.q - reference))) < 0.5  # tracked
    assert "400 samples" in printed


@pytest.mark.parametrize("argv, token", [
    (["excite", "--robot", "planar2", "--out", "x.json"], "--q-min-deg"),                  # no limits in the model
    (["excite", "--robot", "planar2", "--q-min-deg", "0", "0", "--q-max-deg", "10", "-5", "--out", "x.json"],
     "joint 2"),
    (["excite", "--robot", "planar2", "--q-min-deg", "0", "--q-max-deg", "10", "--out", "x.json"], "one value per"),
    (["excite", "--robot", "planar2", *BOX, "--qd-max", "-1", "--out", "x.json"], "--qd-max"),
    (["excite", "--robot", "planar2", *BOX, "--out", "x.txt"], ".json"),
    (["excite", "--robot", "no-such-robot", *BOX, "--out", "x.json"], "no-such-robot"),
    (["simulate", "--trajectory", "missing.json", "--out", "x.npz"], "missing.json"),
    (["simulate", "--preset", "paper-train", "--trajectory", "t.json", "--out", "x.npz"], "not allowed with"),
    (["simulate", "--trajectory", "notjson.json", "--out", "x.npz"], "notjson.json"),
    (["simulate", "--trajectory", "list.json", "--out", "x.npz"], "object"),
    (["simulate", "--trajectory", "wrongkind.json", "--out", "x.npz"], "kind"),
    (["simulate", "--trajectory", "short.json", "--duration", "0", "--out", "x.npz"], "--duration"),
])
def test_bad_excitation_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, argv, token):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notjson.json").write_text("kind: fourier\n")
    (tmp_path / "list.json").write_text("[1, 2, 3]")
    (tmp_path / "wrongkind.json").write_text('{"kind": "spline", "period": 1, "q0": [0], "a": [[0]], "b": [[0]]}')
    (tmp_path / "short.json").write_text('{"kind": "fourier", "period": 1, "q0": [0], "a": [[0]], "b": [[0]]}')
    code, _, err = run(capsys, argv)
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("robodyn: error:") and "Traceback" not in err
    assert token in err, err
    assert not (tmp_path / "x.json").exists() and not (tmp_path / "x.npz").exists()


def test_rigid_body_model_from_the_command_line(planar_excitation, capsys):
    folder, path = planar_excitation
    data = folder / "train.npz"
    code, _, err = run(capsys, ["simulate", "--robot", "planar2", "--trajectory", path, "--controller", "smc-sat",
                                "--duration", "10", "--out", data])
    assert code == 0, err
    model = folder / "rb.npz"
    code, printed, err = run(capsys, ["train", "--model", "rigid-body", "--robot", "planar2", "--data", data,
                                      "--discretisation", "zoh", "--out", model])
    assert code == 0, err
    assert "RigidBody" in printed and "base parameters" in printed
    scores_file = folder / "rb.json"
    code, printed, err = run(capsys, ["evaluate", "--model", model, "--data", data, "--json", scores_file])
    assert code == 0, err
    scores = json.loads(scores_file.read_text())
    assert max(scores["skill"]) < 0.05 and max(scores["torque_rel_rms_pct"]) < 1.0
    assert scores["inertia"]["random"]["rel_frobenius_error"]["median"] < 1e-2


# validation data are scored for a rigid-body model (its training error is printed on them), not refused
@pytest.mark.parametrize("extra, token", [([], "--robot"), (["--robot", "planar2", "--epochs", "5"], "--epochs")])
def test_rigid_body_refusals(planar_excitation, tmp_path, capsys, extra, token):
    folder, _ = planar_excitation
    code, _, err = run(capsys, ["train", "--model", "rigid-body", "--data", folder / "exc.npz", *extra,
                                "--out", tmp_path / "m.npz"])
    assert code == 2 and token in err and err.count("\n") == 1, err
    assert not (tmp_path / "m.npz").exists()


def test_excite_by_default_does_not_depend_on_the_machine_speed(tmp_path, monkeypatch):
    """The default result is decided by the seed and a fixed number of starts: a machine so
    slow that every clock reading is 100 s later than the last still runs every start and
    writes the same file as a fast one (a default time budget used to stop the starts early
    there, and the same command gave another excitation)."""
    import robodyn.identification.excitation as excitation

    argv = ["excite", "--robot", "planar2", *BOX, "--harmonics", "2", "--period", "4", "--seed", "3"]
    assert main([*argv, "--out", str(tmp_path / "fast.json")]) == 0
    ticks = iter(range(0, 10**9, 100))
    monkeypatch.setattr(excitation.time, "perf_counter", lambda: float(next(ticks)))
    assert main([*argv, "--out", str(tmp_path / "slow.json")]) == 0
    fast, slow = (json.loads((tmp_path / name).read_text()) for name in ("fast.json", "slow.json"))
    assert fast["a"] == slow["a"] and fast["b"] == slow["b"] and fast["q0"] == slow["q0"]
    assert fast["condition_number"] == slow["condition_number"]
