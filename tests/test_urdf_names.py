"""A model file names its URDF relative to itself (with the hash): a folder holding both
moves as a whole, old files (an absolute path) still load beside their URDF, and train
copies a URDF from elsewhere beside the model without overwriting a different file."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from test_robots_urdf import ARM, planar2_urdf

import robodyn as rd
from robodyn.cli import main
from robodyn.errors import ModelFileError
from robodyn.identification import FourierTrajectory
from robodyn.models import load_model
from robodyn.models.rigid_body import RigidBody


def meta_of(path):
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["meta"]))


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """A URDF arm in its own folder and 6 s of it, as a data file in another folder."""
    root = tmp_path_factory.mktemp("urdf_names")
    (root / "robot").mkdir()
    urdf = root / "robot" / "arm.urdf"
    urdf.write_text(planar2_urdf(**ARM))
    robot = rd.robots.from_urdf(urdf)
    trajectory = FourierTrajectory.from_coefficients(
        3.0, [0.2, -0.3], np.array([[0.3, 0.2], [0.1, -0.2], [0.15, 0.1], [-0.05, 0.1]]))
    data = rd.simulate(robot, trajectory, rd.SlidingMode(robot, switching="saturation"), T=6.0, progress=False)
    (root / "data").mkdir()
    data.save(root / "data" / "log.npz")
    return urdf, robot, data, root / "data" / "log.npz"


def fitted(robot, data):
    return RigidBody(robot=robot, discretisation="zoh").fit(data)


def test_a_folder_with_the_model_and_its_urdf_moves_as_a_whole(log, tmp_path):
    urdf, robot, data, _ = log
    folder = tmp_path / "A"
    folder.mkdir()
    shutil.copy(urdf, folder / "arm.urdf")
    model = fitted(rd.robots.from_urdf(folder / "arm.urdf"), data)
    model.save(folder / "rb.npz")
    meta = meta_of(folder / "rb.npz")
    assert meta["params"]["robot"]["path"] == "arm.urdf" == meta["state"]["robot"]["path"]
    assert meta["params"]["robot"]["sha256"] == robot.describe()["sha256"]
    folder.rename(tmp_path / "B")
    loaded = load_model(tmp_path / "B" / "rb.npz")
    np.testing.assert_array_equal(loaded.predict(data), model.predict(data))
    # saved again from its new folder, it names the URDF there, relative again
    loaded.save(tmp_path / "B" / "again.npz")
    assert meta_of(tmp_path / "B" / "again.npz")["params"]["robot"]["path"] == "arm.urdf"
    # a changed URDF beside it is still refused
    (tmp_path / "B" / "arm.urdf").write_text(planar2_urdf(**{**ARM, "m2": 4.0}))
    with pytest.raises(ModelFileError, match="changed"):
        load_model(tmp_path / "B" / "rb.npz")


def test_a_model_file_written_with_an_absolute_path_loads_beside_its_urdf(log, tmp_path, monkeypatch):
    """The contract: files written before (the URDF's absolute path) load after, the URDF
    unchanged beside them, wherever the folder went."""
    urdf, _, data, _ = log
    folder = tmp_path / "old"
    folder.mkdir()
    shutil.copy(urdf, folder / "arm.urdf")
    model = fitted(rd.robots.from_urdf(folder / "arm.urdf"), data)
    monkeypatch.setattr("robodyn.models.base.relative_urdf_names", lambda value, path: value)  # where save looks it up
    model.save(folder / "rb.npz")  # as robodyn wrote it before
    monkeypatch.undo()
    assert meta_of(folder / "rb.npz")["params"]["robot"]["path"] == str((folder / "arm.urdf").resolve())
    np.testing.assert_array_equal(load_model(folder / "rb.npz").predict(data), model.predict(data))
    folder.rename(tmp_path / "moved")  # the absolute path now names nothing
    np.testing.assert_array_equal(load_model(tmp_path / "moved" / "rb.npz").predict(data), model.predict(data))
    shutil.copytree(tmp_path / "moved", tmp_path / "copy")  # or names a file outside this folder
    (tmp_path / "moved" / "arm.urdf").write_text(planar2_urdf(**{**ARM, "m2": 4.0}))
    np.testing.assert_array_equal(load_model(tmp_path / "copy" / "rb.npz").predict(data), model.predict(data))
    (tmp_path / "copy" / "arm.urdf").unlink()
    with pytest.raises(ModelFileError, match="keep the URDF, unchanged, beside the model file") as info:
        load_model(tmp_path / "copy" / "rb.npz")
    assert "'arm.urdf'" in str(info.value)  # the message names the file it looked for


def test_saving_where_the_urdf_is_not_is_refused(log, tmp_path):
    urdf, robot, data, _ = log
    with pytest.raises(ModelFileError, match=r"not in the model file's folder.*fix: save the model in"):
        fitted(robot, data).save(tmp_path / "m.npz")
    assert not (tmp_path / "m.npz").exists()


def test_train_copies_the_urdf_beside_a_model_written_elsewhere(log, tmp_path, capsys):
    urdf, _, data, data_file = log
    out = tmp_path / "elsewhere" / "m.npz"
    out.parent.mkdir()
    argv = ["train", "--model", "rigid-body", "--robot", urdf, "--discretisation", "zoh", "--data", data_file,
            "--out", out]
    assert main([str(a) for a in argv]) == 0
    printed = capsys.readouterr().out
    assert "copied" in printed and (out.parent / "arm.urdf").read_bytes() == urdf.read_bytes()
    assert meta_of(out)["params"]["robot"]["path"] == "arm.urdf"
    assert load_model(out).n_ == 2
    assert main([str(a) for a in argv]) == 0  # the copy already there (same bytes) is kept


def test_train_never_overwrites_a_different_urdf_of_the_same_name(log, tmp_path, capsys):
    urdf, _, _, data_file = log
    out = tmp_path / "m.npz"
    other = planar2_urdf(**{**ARM, "m1": 5.0})
    (tmp_path / "arm.urdf").write_text(other)
    code = main([str(a) for a in ["train", "--model", "rigid-body", "--robot", urdf, "--data", data_file,
                                  "--out", out]])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "exists and differs" in err and "fix:" in err
    assert (tmp_path / "arm.urdf").read_text() == other and not out.exists()
