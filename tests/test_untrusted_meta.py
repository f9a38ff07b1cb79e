"""A data file never makes robodyn open a file the user did not name.

The oracle floor rebuilds the data's robot from ``meta["robot"]``. A URDF named there is
opened only from the command line, only inside the data file's own folder, only as a
regular file under the size cap, and only if its SHA-256 is the one meta records; in every
other case the oracle floor is "not available" with the reason, and the file is never
opened. Opens are watched with a Python audit hook (every ``open()`` of the interpreter).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd
from robodyn import cli
from robodyn.evaluation import MAX_URDF_BYTES, oracle_robot
from robodyn.trajectories import CosineTrajectory

sys.path.insert(0, str(Path(__file__).parent))
from test_robots_urdf import planar2_urdf  # noqa: E402

_WATCH: dict[str, list] = {"opened": [], "on": []}


def _audit(event: str, args) -> None:
    if event == "open" and _WATCH["on"] and isinstance(args[0], (str, bytes, Path)):
        _WATCH["opened"].append(str(args[0]))


sys.addaudithook(_audit)


class watching_opens:
    """Record every file opened inside the block."""

    def __enter__(self) -> list[str]:
        _WATCH["opened"].clear()
        _WATCH["on"].append(True)
        return _WATCH["opened"]

    def __exit__(self, *exc) -> None:
        _WATCH["on"].pop()


ARM = dict(m1=1.0, m2=1.0, l1=1.0, l2=1.0, lc1=0.5, lc2=0.5, I1=1 / 12, I2=1 / 12)


@pytest.fixture()
def folder(tmp_path):
    """A data folder with a URDF arm, a model, and an outside URDF next to it."""
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    urdf = data_dir / "arm.urdf"
    urdf.write_text(planar2_urdf(**ARM))
    outside = tmp_path / "outside.urdf"
    outside.write_text(planar2_urdf(**ARM))
    robot = rd.robots.planar2()
    trajectory = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    data = rd.simulate(robot, trajectory, rd.SlidingMode(robot, switching="saturation"), T=1.0, progress=False)
    rd.NIIM(epochs=2, progress=False).fit(data).save(tmp_path / "model.npz")
    return tmp_path, data_dir, data


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _with_robot(folder, description: dict) -> Path:
    tmp_path, data_dir, data = folder
    path = data_dir / "log.npz"
    rd.Dataset(data.t, data.q, data.tau, {"robot": description}).save(path)
    return path


def _evaluate(folder, data_path: Path, capsys) -> tuple[dict, str, list[str]]:
    tmp_path = folder[0]
    out = tmp_path / "scores.json"
    with watching_opens() as opened:
        code = cli.main(["evaluate", "--model", str(tmp_path / "model.npz"), "--data", str(data_path),
                         "--json", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(out.read_text()), captured.out, list(opened)


def test_a_urdf_inside_the_data_folder_with_its_recorded_hash_gives_the_oracle(folder, capsys):
    urdf = folder[1] / "arm.urdf"
    path = _with_robot(folder, {"name": "urdf", "path": "arm.urdf", "sha256": _sha(urdf)})
    scores, _, opened = _evaluate(folder, path, capsys)
    assert "oracle" in scores and all(np.isfinite(scores["oracle"]["Qav_deg"]))
    assert str(urdf) in opened


@pytest.mark.parametrize("case", ["system file", "dot-dot", "absolute outside", "symlink out", "device",
                                  "wrong hash", "no hash", "missing", "too big", "not a string"])
def test_a_urdf_the_data_name_elsewhere_is_never_opened(folder, capsys, case):
    tmp_path, data_dir, _ = folder
    outside = tmp_path / "outside.urdf"
    good_hash = _sha(outside)
    if case == "system file":
        description = {"name": "urdf", "path": "/etc/passwd", "sha256": _sha(Path("/etc/passwd"))}
        forbidden = "/etc/passwd"
    elif case == "dot-dot":
        description = {"name": "urdf", "path": "../outside.urdf", "sha256": good_hash}
        forbidden = str(outside)
    elif case == "absolute outside":
        description = {"name": "urdf", "path": str(outside), "sha256": good_hash}
        forbidden = str(outside)
    elif case == "symlink out":
        (data_dir / "link.urdf").symlink_to(outside)
        description = {"name": "urdf", "path": "link.urdf", "sha256": good_hash}
        forbidden = str(outside)
    elif case == "device":
        description = {"name": "urdf", "path": "/dev/zero", "sha256": good_hash}
        forbidden = "/dev/zero"
    elif case == "wrong hash":
        description = {"name": "urdf", "path": "arm.urdf", "sha256": "0" * 64}
        forbidden = None  # hashed (read), but never handed to the URDF parser: checked below
    elif case == "no hash":
        description = {"name": "urdf", "path": "arm.urdf"}
        forbidden = str(data_dir / "arm.urdf")
    elif case == "missing":
        description = {"name": "urdf", "path": "nothing-here.urdf", "sha256": good_hash}
        forbidden = str(data_dir / "nothing-here.urdf")
    elif case == "too big":
        big = data_dir / "big.urdf"
        with open(big, "wb") as f:
            f.truncate(MAX_URDF_BYTES + 1)
        description = {"name": "urdf", "path": "big.urdf", "sha256": good_hash}
        forbidden = str(big)
    else:
        description = {"name": "urdf", "path": ["arm.urdf"], "sha256": good_hash}
        forbidden = str(data_dir / "arm.urdf")
    path = _with_robot(folder, description)
    scores, printed, opened = _evaluate(folder, path, capsys)
    assert "oracle" not in scores and scores["oracle_unavailable"]
    assert "oracle floor: not available" in printed and "--robot" in printed
    if forbidden is not None:
        assert forbidden not in opened, opened
    assert not any(name.endswith("outside.urdf") for name in opened)


def test_a_huge_urdf_with_a_matching_hash_is_refused_without_a_crash(folder, capsys):
    tmp_path, data_dir, _ = folder
    joints = "".join(
        f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" '
        f'iyz="0"/></inertial></link><joint name="j{i}" type="revolute"><parent link="l{i - 1}"/>'
        f'<child link="l{i}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(1, 3000))
    many = data_dir / "many.urdf"
    many.write_text(f'<robot name="many"><link name="l0"/>{joints}</robot>')
    path = _with_robot(folder, {"name": "urdf", "path": "many.urdf", "sha256": _sha(many)})
    scores, _, _ = _evaluate(folder, path, capsys)
    assert "oracle" not in scores and "cannot be rebuilt" in scores["oracle_unavailable"]


def test_the_python_api_never_opens_a_urdf_named_in_meta(folder):
    urdf = folder[1] / "arm.urdf"
    meta = {"robot": {"name": "urdf", "path": str(urdf), "sha256": _sha(urdf)}}
    with watching_opens() as opened:
        robot, reason = oracle_robot(meta)
    assert robot is None and "--robot" in reason and str(urdf) not in opened
    # built-in robots are rebuilt without any file
    robot, reason = oracle_robot({"robot": {"name": "planar2"}})
    assert robot is not None and reason == ""


@pytest.mark.parametrize("robot", [["planar2"], {"name": 5}, {"name": "planar2", "m1": "heavy"},
                                   {"name": "planar2", "m1": [1e308] * 3}, {"name": "evil", "path": "/etc/passwd"}])
def test_meta_robots_of_the_wrong_shape_give_no_oracle_and_no_crash(robot):
    found, reason = oracle_robot({"robot": robot})
    assert found is None and reason


def test_data_and_model_files_share_one_policy_for_the_urdf_they_name(tmp_path):
    # one rule, two wordings: the oracle's (a data file) and a rigid-body model file's
    from robodyn.io.named_files import MAX_URDF_BYTES, urdf_named_inside

    inside, outside = tmp_path / "inside", tmp_path / "outside"
    inside.mkdir(), outside.mkdir()
    (outside / "arm.urdf").write_text("<robot/>")
    (inside / "big.urdf").write_bytes(b" " * (MAX_URDF_BYTES + 1))
    (inside / "arm.urdf").write_text("<robot/>")
    digest = hashlib.sha256(b"<robot/>").hexdigest()
    found, reason = urdf_named_inside({"name": "urdf", "path": "arm.urdf", "sha256": digest}, inside)
    assert reason == "" and found["path"] == str((inside / "arm.urdf").resolve())
    for path, sha, words in (("../outside/arm.urdf", digest, "lies outside the model file's folder"),
                             ("big.urdf", hashlib.sha256(b" " * (MAX_URDF_BYTES + 1)).hexdigest(),
                              "is not a regular file under 4 MiB"),
                             ("arm.urdf", "0" * 64, "has changed"), ("gone.urdf", digest, "does not exist")):
        found, reason = urdf_named_inside({"name": "urdf", "path": path, "sha256": sha}, inside,
                                          named_by="the model file names", owner="model file")
        assert found is None and words in reason and "the model file names" in reason, reason
    found, reason = urdf_named_inside({"name": "urdf", "path": "../outside/arm.urdf", "sha256": digest}, inside)
    assert found is None and reason.endswith("the data name lies outside the data file's folder")
