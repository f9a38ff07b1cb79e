"""Tests of the ``robodyn`` command line (robodyn.cli), run in-process, plus one real process.

Units: files in SI and radians; the evaluate JSON in degrees (Qav_deg, Qmax_deg).

The contract (DESIGN.md): exit 0 on success; 2 on bad input or usage, with exactly one line
on stderr starting 'robodyn: error:' and no traceback, and no output file changed.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

import robodyn as rd
from robodyn import paper, robots
from robodyn.cli import main
from robodyn.data import Dataset, load_dataset
from robodyn.trajectories import CosineTrajectory

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SENTINEL = b"precious bytes \x00\x01 that a failed command must not touch\n"
EPOCHS = "2"


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    """A workspace: a paper-train dataset (+ figure), NIIM and IIM models, odd datasets."""
    d = tmp_path_factory.mktemp("cli")
    paths = {k: d / v for k, v in {
        "data": "X.npz", "fig": "fig.png", "niim": "niim.npz", "iim": "iim.npz",
        "planar": "planar.npz", "tp2": "tp2.npz", "nan": "nan.npz", "nan_csv": "nan.csv",
        "jitter": "jitter.npz", "random": "random.npz",
    }.items()}
    codes = {
        "simulate": main(["simulate", "--preset", "paper-train", "--out", str(paths["data"]),
                          "--plot", str(paths["fig"])]),
        "niim": main(["train", "--model", "niim", "--data", str(paths["data"]), "--epochs", EPOCHS,
                      "--out", str(paths["niim"])]),
        "iim": main(["train", "--model", "iim", "--data", str(paths["data"]), "--epochs", EPOCHS,
                     "--seed", "3", "--out", str(paths["iim"])]),
    }
    data = load_dataset(paths["data"])
    # A 2-joint dataset (n mismatch for the 6-joint models) and one at another Tp.
    planar = robots.planar2()
    traj = CosineTrajectory(q_min=(-0.5, 0.2), q_max=(0.7, 1.4), omega=(1.3, 2.1), phi=(0.0, 0.5))
    rd.simulate(planar, traj, rd.SlidingMode(planar), Tp=0.01, T=0.5).save(paths["planar"])
    Dataset(data.t * 2.0, data.q, data.tau, data.meta).save(paths["tp2"])
    # Files that fail validation, written with numpy directly (Dataset refuses to hold them).
    q_nan = np.array(data.q)
    q_nan[17, 3] = np.nan
    np.savez(paths["nan"], t=data.t, q=q_nan, tau=data.tau)
    with open(paths["nan_csv"], "w") as f:
        f.write("t," + ",".join(f"q{j}" for j in range(1, 7)) + "," + ",".join(f"tau{j}" for j in range(1, 7)) + "\n")
        for k in range(5):
            row = [k * 0.01] + list(data.q[k]) + list(data.tau[k])
            f.write(",".join("nan" if (k == 2 and j == 4) else repr(v) for j, v in enumerate(row)) + "\n")
    t_jitter = np.array(data.t)
    t_jitter[500] += 0.003
    np.savez(paths["jitter"], t=t_jitter, q=data.q, tau=data.tau)
    paths["random"].write_bytes(np.random.default_rng(0).bytes(4096))
    return {"dir": d, "codes": codes, **paths}


def fresh_sentinel(path: Path) -> Path:
    path.write_bytes(SENTINEL)
    return path


def assert_png(path: Path) -> tuple[int, int]:
    with open(path, "rb") as f:
        assert f.read(8) == PNG_SIGNATURE
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    return image.shape[:2]


# --------------------------------------------------------------------------- successes


def test_simulate_writes_npz_and_png(ws, puma):
    assert ws["codes"]["simulate"] == 0
    data = load_dataset(ws["data"])
    assert (data.N, data.n, data.Tp) == (1000, 6, pytest.approx(0.01, rel=1e-12))
    assert data.meta["preset"] == "paper-train" and data.meta["controller_name"] == "smc-sign"
    assert data.meta["trajectory"]["name"] == "paper-train" and data.meta["robot"]["name"] == "puma560"
    # The CLI is a thin layer: the same numbers as the Python API.
    api = rd.simulate(puma, paper.train_trajectory(), rd.SlidingMode(puma), Tp=paper.TP, T=paper.DURATION)
    np.testing.assert_array_equal(data.q, api.q)
    np.testing.assert_array_equal(data.tau, api.tau)
    height, width = assert_png(ws["fig"])
    # 6 rows of panels at 110 dpi; 3 columns (q, tracking error q − q_d, τ): 15 in wide
    assert (height, width) == (round((1.9 * 6 + 0.8) * 110), 15 * 110)


def test_simulate_csv_smc_sat(tmp_path, capsys):
    out = tmp_path / "Y.csv"
    assert main(["simulate", "--preset", "paper-test", "--controller", "smc-sat", "--out", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    with open(out) as f:
        lines = [f.readline() for _ in range(2)]
    assert lines[0].startswith("# meta: ")
    assert lines[1].strip() == "t,q1,q2,q3,q4,q5,q6,tau1,tau2,tau3,tau4,tau5,tau6"
    data = load_dataset(out)
    assert (data.N, data.n) == (1000, 6)
    assert data.meta["controller"]["switching"] == "saturation" and data.meta["preset"] == "paper-test"
    # The boundary layer tracks the test trajectory to hundredths of a degree (sign: ~0.09°).
    error = np.rad2deg(np.abs(data.q - paper.test_trajectory().evaluate(data.t)[0]))
    assert error.max() < 0.02


def test_simulate_with_friction_still_tracks(tmp_path):
    """--friction: the plant has the PUMA's joint friction and the controller compensates it."""
    out = tmp_path / "F.npz"
    argv = ["simulate", "--preset", "paper-train", "--friction", "--controller", "smc-sat", "--out", str(out)]
    assert main(argv) == 0
    data = load_dataset(out)
    assert data.meta["robot"]["friction"] is True
    error = np.rad2deg(np.abs(data.q - paper.train_trajectory().evaluate(data.t)[0]))
    assert error.max() < 0.1, error.max(axis=0)


def test_train_writes_models(ws):
    assert ws["codes"]["niim"] == 0 and ws["codes"]["iim"] == 0
    niim, iim = rd.load_model(ws["niim"]), rd.load_model(ws["iim"])
    assert isinstance(niim, rd.NIIM) and isinstance(iim, rd.IIM)
    for model in (niim, iim):
        assert model.n_ == 6 and model.Tp_ == pytest.approx(0.01, rel=1e-12)
        assert all(reason == "epochs" for reason in model.stop_reason_)
    assert iim.seed == 3


def test_evaluate_json(ws, tmp_path, capsys):
    out = tmp_path / "s.json"
    capsys.readouterr()
    assert main(["evaluate", "--model", str(ws["niim"]), "--data", str(ws["data"]), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Qav" in printed and "naive floor" in printed and "oracle floor" in printed
    scores = json.loads(out.read_text())
    for block in (scores, scores["naive"], scores["oracle"]):
        for key in ("Qav_deg", "Qmax_deg"):
            assert len(block[key]) == 6 and all(isinstance(v, float) and np.isfinite(v) for v in block[key])
            assert np.all(np.asarray(block["Qav_deg"]) <= np.asarray(block["Qmax_deg"]))
    # The numbers are the API's, and the naive floor is γ = 0 worked out here by hand.
    data = load_dataset(ws["data"])
    expected = rd.evaluate(rd.load_model(ws["niim"]), data)
    np.testing.assert_allclose(scores["Qav_deg"], expected["Qav_deg"], rtol=1e-12)
    np.testing.assert_allclose(scores["oracle"]["Qmax_deg"], expected["oracle"]["Qmax_deg"], rtol=1e-12)
    naive_error = np.rad2deg(np.abs(data.q[2:] - (2 * data.q[1:-1] - data.q[:-2])))
    np.testing.assert_allclose(scores["naive"]["Qav_deg"], naive_error.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(scores["naive"]["Qmax_deg"], naive_error.max(axis=0), rtol=1e-12)


@pytest.mark.parametrize("kind", ["niim", "iim"])
def test_predict_csv(ws, tmp_path, kind):
    out = tmp_path / "p.csv"
    assert main(["predict", "--model", str(ws[kind]), "--data", str(ws["data"]), "--out", str(out)]) == 0
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["index", "q1", "q2", "q3", "q4", "q5", "q6"]
    index = np.array([int(r[0]) for r in rows[1:]])
    np.testing.assert_array_equal(index, np.arange(2, 1000))
    values = np.array([[float(v) for v in r[1:]] for r in rows[1:]])
    expected = rd.load_model(ws[kind]).predict(load_dataset(ws["data"]))
    np.testing.assert_array_equal(values, expected)  # %.17g: exact round trip


#: s: only a guard against a hung child, never a speed test. The children below do about 1 s
#: of CPU work; on a machine loaded ten times over that is 10-60 s of wall time.
HANG_GUARD = 600


def test_console_script_runs(ws, tmp_path):
    """One real process through the installed entry point, on a light verb: `predict` does
    ~1 s of CPU work (`evaluate` ~40 s: free runs and floors, covered in process above)."""
    script = Path(sys.executable).with_name("robodyn")
    if not script.exists():
        script = Path(shutil.which("robodyn") or script)
    assert script.exists(), f"console script 'robodyn' not installed beside {sys.executable} nor on PATH"
    out = tmp_path / "p.csv"
    env = {k: v for k, v in os.environ.items() if k != "ROBODYN_DEBUG"}
    proc = subprocess.run([str(script), "predict", "--model", str(ws["iim"]), "--data", str(ws["data"]),
                           "--out", str(out)], capture_output=True, text=True, timeout=HANG_GUARD, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "998 one-step predictions" in proc.stdout and "Traceback" not in proc.stderr
    values = np.loadtxt(out, delimiter=",", skiprows=1)[:, 1:]
    expected = rd.load_model(ws["iim"]).predict(load_dataset(ws["data"]))
    np.testing.assert_array_equal(values, expected)  # the same numbers as in this process


def test_python_dash_m_robodyn_is_the_command():
    ok = subprocess.run([sys.executable, "-m", "robodyn", "--version"], capture_output=True, text=True,
                        timeout=HANG_GUARD)
    assert ok.returncode == 0 and rd.__version__ in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "robodyn", "simulate", "--preset", "nope", "--out", "x.npz"],
                         capture_output=True, text=True, timeout=HANG_GUARD)
    assert bad.returncode == 2 and "nope" in bad.stderr


def test_help_and_version_return_zero(capsys):
    assert main(["--version"]) == 0
    assert rd.__version__ in capsys.readouterr().out
    assert main(["simulate", "--help"]) == 0
    assert "--preset" in capsys.readouterr().out


# ---------------------------------------------------------------------- bad input: exit 2


def run_bad(capsys, argv, *, untouched=(), absent=(), token=None):
    """Run argv; assert exit 2, one 'robodyn: error:' line, and outputs unchanged."""
    for path in untouched:
        fresh_sentinel(path)
    capsys.readouterr()
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 2, (code, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("robodyn: error:"), err
    assert "Traceback" not in err
    if token is not None:
        assert token in lines[0], lines[0]
    for path in untouched:
        assert path.read_bytes() == SENTINEL, f"{path} was changed"
    for path in absent:
        assert not path.exists(), f"{path} was created"
    for path in list(untouched) + list(absent):
        if path.parent.exists():
            assert not [p for p in path.parent.iterdir() if ".tmp" in p.name], "temporary file left behind"
    return lines[0]


def test_unknown_preset(capsys, tmp_path):
    out = tmp_path / "out.npz"
    run_bad(capsys, ["simulate", "--preset", "paper-val", "--out", out], untouched=[out], token="paper-train")


def test_unknown_robot(capsys, tmp_path):
    out, fig = tmp_path / "out.npz", tmp_path / "fig.png"
    run_bad(capsys, ["simulate", "--preset", "paper-train", "--robot", "kuka", "--out", out, "--plot", fig],
            untouched=[out, fig], token="kuka")
    # A robot that needs settings no option passes (a URDF path): bad input, not an internal error.
    run_bad(capsys, ["simulate", "--preset", "paper-train", "--robot", "urdf", "--out", out],
            untouched=[out], token="urdf")
    # A known robot whose joint count does not fit the 6-joint preset.
    run_bad(capsys, ["simulate", "--preset", "paper-train", "--robot", "planar2", "--out", out],
            untouched=[out], token="joints")


def test_unknown_controller_and_bad_options(capsys, tmp_path):
    out = tmp_path / "out.npz"
    run_bad(capsys, ["simulate", "--preset", "paper-train", "--controller", "pid", "--out", out],
            untouched=[out], token="smc-sat")
    run_bad(capsys, ["simulate", "--preset", "paper-train", "--noise-deg", "-1", "--out", out], untouched=[out])
    run_bad(capsys, ["train", "--model", "niim", "--data", "X.npz", "--epochs", "0", "--out", out],
            untouched=[out], token="epochs")
    run_bad(capsys, ["train", "--model", "rnn", "--data", "X.npz", "--out", out], untouched=[out])
    # Non-numbers get the option's own message, not the name of a Python function.
    line = run_bad(capsys, ["simulate", "--preset", "paper-train", "--noise-deg", "abc", "--out", out],
                   untouched=[out], token="non-negative number")
    assert "_" not in line.split("--noise-deg")[1]
    run_bad(capsys, ["train", "--model", "niim", "--data", "X.npz", "--epochs", "1.5", "--out", out],
            untouched=[out], token="integer from 1 to")
    # options that size the work are bounded before anything is allocated
    run_bad(capsys, ["train", "--model", "niim", "--data", "X.npz", "--epochs", "1000000000", "--out", out],
            untouched=[out], token="integer from 1 to 10000000")
    run_bad(capsys, ["train", "--model", "niim", "--data", "X.npz", "--hidden", "1001", "--out", out],
            untouched=[out], token="hidden")
    run_bad(capsys, ["simulate", "--preset", "paper-train"], token="--out")
    run_bad(capsys, [], token="command")


def test_data_file_missing(ws, capsys, tmp_path):
    model_out, json_out = tmp_path / "m.npz", tmp_path / "s.json"
    missing = tmp_path / "missing.npz"
    run_bad(capsys, ["train", "--model", "niim", "--data", missing, "--out", model_out],
            untouched=[model_out], token="missing.npz")
    run_bad(capsys, ["evaluate", "--model", ws["niim"], "--data", missing, "--json", json_out],
            untouched=[json_out], token="missing.npz")
    run_bad(capsys, ["train", "--model", "iim", "--data", ws["data"], "--val", missing, "--out", model_out],
            untouched=[model_out], token="missing.npz")


def test_data_with_nan(ws, capsys, tmp_path):
    model_out, json_out = tmp_path / "m.npz", tmp_path / "s.json"
    line = run_bad(capsys, ["train", "--model", "niim", "--data", ws["nan"], "--out", model_out],
                   untouched=[model_out], token="nan.npz")
    assert "17" in line  # the first bad sample is named
    run_bad(capsys, ["evaluate", "--model", ws["niim"], "--data", ws["nan_csv"], "--json", json_out],
            untouched=[json_out], token="nan.csv")


def test_non_uniform_time(ws, capsys, tmp_path):
    out = tmp_path / "p.csv"
    run_bad(capsys, ["predict", "--model", ws["niim"], "--data", ws["jitter"], "--out", out],
            untouched=[out], token="jitter.npz")


def test_model_file_that_is_not_a_model(ws, capsys, tmp_path):
    json_out, pred_out = tmp_path / "s.json", tmp_path / "p.csv"
    run_bad(capsys, ["evaluate", "--model", ws["random"], "--data", ws["data"], "--json", json_out],
            untouched=[json_out], token="random.npz")
    run_bad(capsys, ["predict", "--model", ws["data"], "--data", ws["data"], "--out", pred_out],
            untouched=[pred_out], token="X.npz")
    run_bad(capsys, ["evaluate", "--model", tmp_path / "nothing.npz", "--data", ws["data"]],
            token="nothing.npz")


def test_model_data_mismatch(ws, capsys, tmp_path):
    json_out, pred_out = tmp_path / "s.json", tmp_path / "p.csv"
    line = run_bad(capsys, ["evaluate", "--model", ws["niim"], "--data", ws["planar"], "--json", json_out],
                   untouched=[json_out])
    assert "2" in line and "6" in line and "joints" in line
    line = run_bad(capsys, ["predict", "--model", ws["iim"], "--data", ws["tp2"], "--out", pred_out],
                   untouched=[pred_out])
    assert "Tp" in line and "0.02" in line


@pytest.fixture
def no_long_work(monkeypatch):
    """Output paths must be checked before simulating or training, not after the work."""
    simulate_module = sys.modules["robodyn.simulation"]  # rd.simulate is the function, not the module

    def refuse(*args, **kwargs):
        raise AssertionError("long work started before the output path was checked")

    monkeypatch.setattr(simulate_module, "simulate", refuse)
    monkeypatch.setattr(rd.NIIM, "fit", refuse)
    monkeypatch.setattr(rd.IIM, "fit", refuse)


@pytest.mark.usefixtures("no_long_work")
def test_output_in_nonexistent_directory(ws, capsys, tmp_path):
    nowhere = tmp_path / "no" / "such" / "dir"
    cases = [
        ["simulate", "--preset", "paper-train", "--out", nowhere / "X.npz"],
        ["simulate", "--preset", "paper-train", "--out", tmp_path / "X.npz", "--plot", nowhere / "f.png"],
        ["train", "--model", "niim", "--data", ws["data"], "--epochs", "1", "--out", nowhere / "m.npz"],
        ["evaluate", "--model", ws["niim"], "--data", ws["data"], "--json", nowhere / "s.json"],
        ["predict", "--model", ws["niim"], "--data", ws["data"], "--out", nowhere / "p.csv"],
    ]
    for argv in cases:
        run_bad(capsys, argv, absent=[nowhere, tmp_path / "X.npz"], token="does not exist")


@pytest.mark.usefixtures("no_long_work")
def test_output_with_wrong_extension(ws, capsys, tmp_path):
    txt, jpg = tmp_path / "X.txt", tmp_path / "fig.jpg"
    run_bad(capsys, ["simulate", "--preset", "paper-train", "--out", txt], untouched=[txt], token=".npz")
    run_bad(capsys, ["simulate", "--preset", "paper-train", "--out", tmp_path / "X.npz", "--plot", jpg],
            untouched=[jpg], absent=[tmp_path / "X.npz"], token=".png")
    run_bad(capsys, ["train", "--model", "niim", "--data", ws["data"], "--out", txt], untouched=[txt], token=".npz")
    npz = tmp_path / "p.npz"
    run_bad(capsys, ["predict", "--model", ws["niim"], "--data", ws["data"], "--out", npz],
            untouched=[npz], token=".csv")


def test_degrees_option_with_npz_is_refused(ws, capsys, tmp_path):
    out = tmp_path / "m.npz"
    run_bad(capsys, ["train", "--model", "niim", "--data", ws["data"], "--degrees", "--out", out],
            untouched=[out], token="degrees")


@pytest.mark.usefixtures("no_long_work")
def test_output_that_would_overwrite_an_input_is_refused(ws, capsys, tmp_path):
    data_copy = tmp_path / "data.npz"
    data_copy.write_bytes(Path(ws["data"]).read_bytes())
    before = data_copy.read_bytes()
    code = main(["train", "--model", "niim", "--data", str(data_copy), "--out", str(data_copy)])
    err = capsys.readouterr().err
    assert code == 2 and "overwrite the input" in err and len(err.splitlines()) == 1
    assert data_copy.read_bytes() == before
    txt = tmp_path / "scores.txt"
    run_bad(capsys, ["evaluate", "--model", ws["niim"], "--data", ws["data"], "--json", txt],
            absent=[txt], token=".json")


def test_reproduce_into_a_file_is_refused(capsys, tmp_path):
    target = tmp_path / "results"
    target.write_text("not a directory")
    code = main(["reproduce", "--out", str(target), "--seeds", "1", "--epochs", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "not a directory" in err and len(err.splitlines()) == 1
    assert target.read_text() == "not a directory"
