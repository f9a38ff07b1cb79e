"""The CLI's error path: only robodyn's own errors are "bad input" (exit 2); anything else
is an internal error (exit 1); output names the file system cannot hold are bad input on
every verb, refused before any work."""

from __future__ import annotations

import numpy as np
import pytest

import robodyn as rd
from robodyn import cli
from robodyn.trajectories import CosineTrajectory


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli_errors")
    robot = rd.robots.planar2()
    trajectory = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    data = rd.simulate(robot, trajectory, rd.SlidingMode(robot, switching="saturation"), T=1.0, progress=False)
    data.save(folder / "data.npz")
    rd.NIIM(epochs=2, progress=False).fit(data).save(folder / "model.npz")
    return folder


@pytest.mark.parametrize("error", [ValueError("a bug deep inside"), KeyError("x"), ZeroDivisionError()])
def test_an_internal_error_exits_1_not_2(files, monkeypatch, capsys, error):
    def broken(*args, **kwargs):
        raise error

    monkeypatch.setattr("robodyn.evaluation.evaluate", broken)
    code = cli.main(["evaluate", "--model", str(files / "model.npz"), "--data", str(files / "data.npz")])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith("robodyn: internal error:") and err.count("\n") == 1 and "Traceback" not in err


def _verbs(files, out: str) -> list[list[str]]:
    model, data = str(files / "model.npz"), str(files / "data.npz")
    return [
        ["simulate", "--preset", "paper-train", "--out", out + ".npz"],
        ["simulate", "--preset", "paper-train", "--out", str(files / "ok.npz"), "--plot", out + ".png"],
        ["train", "--model", "niim", "--data", data, "--out", out + ".npz"],
        ["evaluate", "--model", model, "--data", data, "--json", out + ".json"],
        ["predict", "--model", model, "--data", data, "--out", out + ".csv"],
        ["reproduce", "--out", out],
        ["excite", "--robot", "planar2", "--q-min-deg", "-40", "-80", "--q-max-deg", "40", "80", "--out", out + ".json"],
        ["export", "--model", model, "--out", out + ".urdf"],
    ]


def test_an_output_name_too_long_for_the_file_system_is_bad_input_on_every_verb(files, monkeypatch, capsys):
    def no_work(*args, **kwargs):
        raise AssertionError("work started before the output name was checked")

    for target in ("robodyn.simulation.simulate", "robodyn.models.paper_networks.StructuredModel.fit",
                   "robodyn.reproduction.reproduce._run", "robodyn.identification.optimise_excitation",
                   "robodyn.export.export_urdf"):
        monkeypatch.setattr(target, no_work)
    long_name = str(files / ("x" * 300))
    for argv in _verbs(files, long_name):
        code = cli.main(argv)
        err = capsys.readouterr().err
        assert code == 2, (argv, err)
        assert err.startswith("robodyn: error:") and err.count("\n") == 1, err
        assert "file name" in err and "shorter" in err, err


def test_a_name_just_within_the_limit_is_written_despite_the_longer_temporary_name(files, capsys):
    # 255 bytes is the usual limit; the temporary file beside it must not need more
    out = files / ("p" * 251 + ".csv")
    code = cli.main(["predict", "--model", str(files / "model.npz"), "--data", str(files / "data.npz"),
                     "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert out.is_file() and len(out.name) == 255
    assert not [p for p in files.iterdir() if ".tmp" in p.name]
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert rows.shape == (rd.load_dataset(files / "data.npz").N - 2, 3)
