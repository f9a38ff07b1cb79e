"""The wrong robot is caught (issue 21 item 3): a model on another robot's data, ``--robot``
that is not the data's robot, and the drive options forgotten on ``--robot``; said nothing
where the data record no robot."""

from __future__ import annotations

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.robots.urdf import to_urdf
from robodyn.trajectories import CosineTrajectory


def _run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Short records of puma560, planar2 and of URDFs written by to_urdf, with rigid-body models."""
    folder = tmp_path_factory.mktemp("robots")
    text = to_urdf(rd.robots.puma560())
    (folder / "puma.urdf").write_text(text)
    # the same six joints under other names: another robot with the PUMA's n
    (folder / "other.urdf").write_text(text.replace('name="puma560"', 'name="other6"').replace('"joint', '"j'))
    # the same robot name and joints, one mass changed: an edited URDF
    edited = text.replace("<mass value=", "<mass value=\"1.5\" old=", 1)
    assert edited != text
    (folder / "edited.urdf").write_text(edited)
    sim = ["simulate", "--preset", "paper-test", "--duration", "1", "--controller", "smc-sat"]
    for robot, name, extra in (("puma560", "puma", []),
                               (folder / "other.urdf", "other", []), (folder / "edited.urdf", "edited", []),
                               (folder / "puma.urdf", "drives", ["--armature", "0.5", "--viscous", "0.1,0.2,0.3,0.4,0.5,0.6"])):
        code = main([*sim, "--robot", str(robot), *extra, "--out", str(folder / f"{name}.npz")])
        assert code == 0, name
    planar = rd.robots.planar2()
    controller = rd.SlidingMode(planar, switching="saturation", K=2.0, boundary=0.5)
    reference = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    rd.simulate(planar, reference, controller, T=2.0, progress=False).save(folder / "planar.npz")
    for robot, name in (("puma560", "puma"), ("planar2", "planar"), (folder / "puma.urdf", "drives")):
        code = main(["train", "--model", "rigid-body", "--robot", str(robot), "--data", str(folder / f"{name}.npz"),
                     "--out", str(folder / f"rb_{name}.npz")])
        assert code == 0, name
    return folder


def test_the_data_record_their_robots_identity(files):
    meta = rd.load_dataset(files / "other.npz").meta
    assert meta["robot_identity"] == {"name": "other6", "n": 6, "joint_names": [f"j{i}" for i in range(1, 7)]}


@pytest.mark.parametrize("model, data, ours, theirs", [
    ("rb_puma", "planar", "puma560", "planar2"), ("rb_planar", "puma", "planar2", "puma560"),
    ("rb_puma", "other", "puma560", "'other6'"), ("rb_drives", "other", "'puma560' (puma.urdf)", "'other6'"),
])
@pytest.mark.parametrize("verb", ["evaluate", "predict"])
def test_a_model_on_another_robots_data_is_refused_naming_both(files, tmp_path, capsys, model, data, ours, theirs,
                                                                verb):
    out = ["--out", tmp_path / "p.csv"] if verb == "predict" else ["--no-free-run"]
    code, printed, err = _run(capsys, verb, "--model", files / f"{model}.npz", "--data", files / f"{data}.npz", *out)
    assert code == 2 and err.count("\n") == 1, err
    assert ours in err and theirs in err and "fix:" in err, err
    assert not (tmp_path / "p.csv").exists()


@pytest.mark.parametrize("kind", ["niim", "lagrangian"])
def test_a_neural_model_on_another_robots_data_is_refused(files, tmp_path, capsys, kind):
    # a neural model knows its robot only from the data it was trained on (no --robot): the
    # PUMA's six joints against another robot's six
    model = tmp_path / f"{kind}.npz"
    code, _, err = _run(capsys, "train", "--model", kind, "--data", files / "puma.npz", "--epochs", "1",
                        "--out", model)
    assert code == 0, err
    code, _, err = _run(capsys, "evaluate", "--model", model, "--data", files / "other.npz", "--no-free-run")
    assert code == 2 and err.count("\n") == 1, err
    assert "puma560" in err and "'other6'" in err and "fix:" in err, err
    code, _, err = _run(capsys, "evaluate", "--model", model, "--data", files / "puma.npz", "--no-free-run")
    assert code == 0, err  # its own robot's data


def test_oracle_robot_of_other_joints_is_refused(files, capsys):
    for robot, data in (("puma560", "planar"), (files / "other.urdf", "puma")):
        code, _, err = _run(capsys, "evaluate", "--model", files / "rb_puma.npz", "--data", files / f"{data}.npz",
                            "--robot", robot, "--no-free-run")
        if data == "planar":  # the model's own check comes first: it names both robots too
            assert code == 2 and "planar2" in err and "puma560" in err, err
            continue
        assert code == 2 and err.count("\n") == 1 and "--robot" in err and "recorded by" in err, err


def test_training_on_another_robots_data_is_refused(files, tmp_path, capsys):
    code, _, err = _run(capsys, "train", "--model", "rigid-body", "--robot", "puma560", "--data",
                        files / "other.npz", "--out", tmp_path / "m.npz")
    assert code == 2 and "'other6'" in err and "puma560" in err, err
    assert not (tmp_path / "m.npz").exists()


def test_forgotten_drive_options_are_named_with_the_recorded_values(files, capsys):
    base = ["evaluate", "--model", files / "rb_drives.npz", "--data", files / "drives.npz", "--no-free-run"]
    code, _, err = _run(capsys, *base, "--robot", files / "puma.urdf")
    assert code == 0, err
    warned = [line for line in err.splitlines() if "drive options" in line]
    assert len(warned) == 1, err
    assert "--armature 0.5,0.5,0.5,0.5,0.5,0.5" in warned[0] and "--viscous 0.1,0.2,0.3,0.4,0.5,0.6" in warned[0]
    assert "--coulomb" not in warned[0]
    # with the options given: the oracle is the true model, and nothing is said
    code, printed, err = _run(capsys, *base, "--robot", files / "puma.urdf", "--armature", "0.5",
                              "--viscous", "0.1,0.2,0.3,0.4,0.5,0.6")
    assert code == 0 and "warning" not in err, err


def test_an_edited_urdf_is_a_warning_not_a_refusal(files, capsys):
    code, _, err = _run(capsys, "evaluate", "--model", files / "rb_drives.npz", "--data", files / "edited.npz",
                        "--no-free-run")
    assert code == 0, err
    assert sum("SHA-256" in line and "warning" in line for line in err.splitlines()) == 1, err


def test_data_that_record_no_robot_are_said_nothing_of(files, tmp_path, capsys):
    data = rd.load_dataset(files / "other.npz")
    bare = tmp_path / "bare.npz"
    rd.Dataset(t=data.t, q=data.q, tau=data.tau).save(bare)
    code, _, err = _run(capsys, "evaluate", "--model", files / "rb_puma.npz", "--data", bare, "--no-free-run")
    assert code == 0 and "robot" not in err, err
    np.testing.assert_equal(rd.load_dataset(bare).meta.get("robot"), None)
