"""A robot's own logs through the command line: ``train`` and ``evaluate`` read CSV (with a
column mapping), Parquet and ROS 2 bags written by the real libraries, print the loader's
warnings, and refuse bad logs with one line, exit 2 and nothing written.

Units: t s, q rad (deg where a log says so), τ N·m.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from test_logs import MAPPING, robot_csv, write_bag, write_parquet

import robodyn as rd
from robodyn.identification import FourierTrajectory
from robodyn.models.rigid_body import RigidBody
from robodyn.cli import main


def run(capsys, argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def planar_log():
    """10 s of the two-link arm on a Fourier excitation, as a logger would stamp it."""
    robot = rd.robots.planar2()
    trajectory = FourierTrajectory.from_coefficients(
        5.0, [0.2, -0.3], np.array([[0.3, 0.2], [0.1, -0.2], [0.15, 0.1], [-0.05, 0.1]]))
    data = rd.simulate(robot, trajectory, rd.SlidingMode(robot, switching="saturation"), T=10.0, progress=False)
    return data


def recipe_fit(data):
    """The API's RigidBody with the real-log recipe (robodyn.defaults.LOG_RECIPE) on ``data``:
    what ``robodyn train`` fits from a log given with nothing else."""
    from robodyn import defaults
    from robodyn.signals.filtering import FilterSettings

    recipe = dict(defaults.LOG_RECIPE)
    recipe["filter"] = FilterSettings.parse(recipe["filter"])
    return RigidBody(robot="planar2", discretisation="zoh", **recipe).fit(data)


def fit_from_cli(capsys, tmp_path, data_args):
    model = tmp_path / "rb.npz"
    code, out, err = run(capsys, ["train", "--model", "rigid-body", "--robot", "planar2", "--discretisation", "zoh",
                                  *data_args, "--out", model])
    assert code == 0, err
    return rd.load_model(model), out, err


def test_csv_log_with_a_mapping_and_jitter_trains_and_evaluates(planar_log, tmp_path, capsys):
    rng = np.random.default_rng(0)
    t = planar_log.t + rng.uniform(-1e-5, 1e-5, planar_log.N)  # 10 µs of stamp jitter
    path = tmp_path / "log.csv"
    robot_csv(path, t, planar_log.q, planar_log.tau)
    # by default a log with jittery stamps is resampled onto its own nice grid, and says so
    code, out, err = run(capsys, ["train", "--model", "rigid-body", "--robot", "planar2", "--data", path,
                                  "--columns", MAPPING, "--out", tmp_path / "x.npz"])
    assert code == 0, err
    assert "is not uniform: resampled onto its own grid ('auto'), Tp = 0.01 s" in err
    assert "resampled onto Tp = 0.01 s" in out and rd.load_model(tmp_path / "x.npz").Tp_ == pytest.approx(0.01)
    model, out, _ = fit_from_cli(capsys, tmp_path, ["--data", path, "--columns", MAPPING, "--resample", "0.01"])
    jitter = float(out.split("jitter ")[1].split(" µs")[0])
    assert "resampled onto Tp = 0.01 s" in out and 7 < jitter < 9.5  # steps of stamps ±10 µs: 8.2 µs RMS
    # resampled by spline from stamps 10 µs off: on the clean record the torque is still within 1 %
    scores = rd.evaluate(model, planar_log, robot=rd.robots.planar2(), free_run=False, inertia=False)
    assert max(scores["torque_rel_rms_pct"]) < 1.0, scores["torque_rel_rms_pct"]
    code, out, err = run(capsys, ["evaluate", "--model", tmp_path / "rb.npz", "--data", path, "--columns", MAPPING,
                                  "--resample", "0.01", "--robot", "planar2", "--no-free-run"])
    assert code == 0, err
    assert "torque error (%)" in out and "torque error, true (%)" in out  # the floor beside it


def test_parquet_log_trains_like_its_csv(planar_log, tmp_path, capsys):
    path = tmp_path / "log.parquet"
    write_parquet(path, planar_log.t, planar_log.q, planar_log.tau)
    model, _, _ = fit_from_cli(capsys, tmp_path, ["--data", path, "--columns", MAPPING])
    direct = recipe_fit(planar_log)
    np.testing.assert_allclose(model.base_parameters_, direct.base_parameters_, rtol=1e-9, atol=1e-12)


def test_bag_log_trains_with_its_topic(planar_log, tmp_path, capsys):
    path = tmp_path / "bag"
    write_bag(path, planar_log.t, planar_log.q, planar_log.tau, topic="/arm/joint_states")
    model, _, _ = fit_from_cli(capsys, tmp_path, ["--data", path, "--topic", "/arm/joint_states"])
    direct = recipe_fit(planar_log)
    np.testing.assert_allclose(model.base_parameters_, direct.base_parameters_, rtol=1e-6, atol=1e-9)
    code, _, err = run(capsys, ["train", "--model", "rigid-body", "--robot", "planar2", "--data", path,
                                "--topic", "/nope", "--out", tmp_path / "y.npz"])
    assert code == 2 and "/arm/joint_states" in err and err.count("\n") == 1  # lists the topics found
    assert not (tmp_path / "y.npz").exists()


def test_a_ros2_bag_folder_named_x_bag_trains_from_the_cli(planar_log, tmp_path, capsys):
    path = tmp_path / "x.bag"
    write_bag(path, planar_log.t, planar_log.q, planar_log.tau)
    model, _, _ = fit_from_cli(capsys, tmp_path, ["--data", path])
    direct = recipe_fit(planar_log)
    np.testing.assert_allclose(model.base_parameters_, direct.base_parameters_, rtol=1e-6, atol=1e-9)
    ros1 = tmp_path / "old.bag"
    ros1.write_bytes(b"#ROSBAG V2.0\n" + bytes(64))
    code, _, err = run(capsys, ["train", "--model", "rigid-body", "--robot", "planar2", "--data", ros1,
                                "--out", tmp_path / "y.npz"])
    assert code == 2 and "ROS 1 bags are not read" in err and err.count("\n") == 1
    assert not (tmp_path / "y.npz").exists()


def test_a_log_with_a_gap_becomes_episodes(planar_log, tmp_path, capsys):
    keep = np.ones(planar_log.N, dtype=bool)
    keep[400:410] = False  # 0.1 s missing: split, not bridged
    path = tmp_path / "gap.csv"
    robot_csv(path, planar_log.t[keep], planar_log.q[keep], planar_log.tau[keep])
    model, _, _ = fit_from_cli(capsys, tmp_path, ["--data", path, "--columns", MAPPING])
    assert model.n_samples_ == keep.sum()
    code, out, err = run(capsys, ["evaluate", "--model", tmp_path / "rb.npz", "--data", path, "--columns", MAPPING,
                                  "--robot", "planar2"])
    assert code == 0, err
    assert "within each of 2 episodes" in out


@pytest.mark.parametrize("extra, needle", [
    (["--columns", "t=time,q=pos{i},tau=joint{i}_effort"], "columns found: 'time'"),
    (["--columns", "t=time,q=joint{i}_pos,tau=joint{i}_effort", "--resample", "0.05"], "coarser"),
    (["--columns", "t=time,q=joint{i}_pos,tau=joint{i}_effort", "--resample", "-1"], "--resample"),
    ([], "--columns t=time"),  # a foreign header without a mapping: the message shows the option
])
def test_bad_logs_are_one_line_exit_2_nothing_written(planar_log, tmp_path, capsys, extra, needle):
    path = tmp_path / "log.csv"
    robot_csv(path, planar_log.t, planar_log.q, planar_log.tau)
    code, _, err = run(capsys, ["train", "--model", "rigid-body", "--robot", "planar2", "--data", path, *extra,
                                "--out", tmp_path / "m.npz"])
    assert code == 2 and needle in err and err.count("\n") == 1 and "fix" in err, err
    assert not (tmp_path / "m.npz").exists()


def test_degrees_read_as_radians_is_a_printed_warning(planar_log, tmp_path, capsys):
    path = tmp_path / "deg.csv"
    robot_csv(path, planar_log.t, planar_log.q, planar_log.tau, q_scale=180 / np.pi * 20)  # 20 turns: degrees
    _, _, err = fit_from_cli(capsys, tmp_path, ["--data", path, "--columns", MAPPING])
    assert err.startswith("robodyn: warning:") and "degrees" in err


def test_filter_and_window_column_from_the_command_line(planar_log, tmp_path, capsys):
    path = tmp_path / "log.csv"
    robot_csv(path, planar_log.t, planar_log.q, planar_log.tau)
    model, _, _ = fit_from_cli(capsys, tmp_path, ["--data", path, "--columns", MAPPING, "--filter", "butterworth:8",
                                                  "--coulomb-column", "window", "--weighting", "wls"])
    assert model.filter.kind == "butterworth" and model.filter.cutoff_hz == 8.0
    assert model.coulomb_column == "window" and model.weighting == "wls"


@pytest.mark.parametrize("extra, needle", [
    (["--filter", "median"], "butterworth"),  # names the forms it accepts
    (["--filter", "butterworth:60"], "Nyquist"),  # 60 Hz at 100 Hz sampling
])
def test_bad_filters_are_refused(planar_log, tmp_path, capsys, extra, needle):
    path = tmp_path / "log.csv"
    robot_csv(path, planar_log.t, planar_log.q, planar_log.tau)
    code, _, err = run(capsys, ["train", "--model", "rigid-body", "--robot", "planar2", "--data", path,
                                "--columns", MAPPING, *extra, "--out", tmp_path / "m.npz"])
    assert code == 2 and needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "m.npz").exists()
    code, _, err = run(capsys, ["train", "--model", "niim", "--data", path, "--columns", MAPPING,
                                "--filter", "butterworth", "--out", tmp_path / "m.npz"])
    assert code == 2 and "--filter applies to" in err


def test_several_runs_train_as_one_log_with_a_gap_between_them(planar_log, tmp_path, capsys):
    data, cut = planar_log, 480
    robot_csv(tmp_path / "run1.csv", data.t[:cut], data.q[:cut], data.tau[:cut])
    robot_csv(tmp_path / "run2.csv", data.t[cut:] - data.t[cut], data.q[cut:], data.tau[cut:])  # its own clock
    t = data.t.copy()
    t[cut:] += 1.0  # one file, the runs 1 s apart: a gap, so two episodes
    robot_csv(tmp_path / "both.csv", t, data.q, data.tau)
    runs, out, _ = fit_from_cli(capsys, tmp_path, ["--data", tmp_path / "run1.csv", tmp_path / "run2.csv",
                                                   "--columns", MAPPING])
    assert "read run1.csv: 480 samples" in out and f"read run2.csv: {data.N - cut} samples" in out
    one, _, _ = fit_from_cli(capsys, tmp_path, ["--data", tmp_path / "both.csv", "--columns", MAPPING])
    assert runs.n_episodes_ == one.n_episodes_ == 2 and runs.n_samples_ == one.n_samples_ == data.N
    np.testing.assert_allclose(runs.base_parameters_, one.base_parameters_, rtol=1e-10,
                               atol=1e-12 * np.abs(one.base_parameters_).max())


@pytest.mark.parametrize("files, needle", [
    (["run1.csv", "run1.csv", "--columns", MAPPING], "--data names .*run1.csv twice; fix: give each run once"),
    (["data.npz", "log.parquet"], "--data mixes measured logs and robodyn's dataset files"),
    (["run1.csv", "slow.csv", "--columns", MAPPING],
     r"slow.csv: n = 2 joints at Tp = 0.02 s, but the first --data file .* has n = 2 at Tp = 0.01 s; "
     r"fix: give runs of one robot, on one grid \(--resample 0.01\)"),
])
def test_runs_that_do_not_go_together_are_refused(planar_log, tmp_path, capsys, files, needle):
    data = planar_log
    robot_csv(tmp_path / "run1.csv", data.t, data.q, data.tau)
    robot_csv(tmp_path / "slow.csv", data.t[::2], data.q[::2], data.tau[::2])  # uniform at 20 ms
    write_parquet(tmp_path / "log.parquet", data.t, data.q, data.tau)
    data.save(tmp_path / "data.npz")
    paths = [tmp_path / f if f.endswith((".csv", ".npz", ".parquet")) else f for f in files]
    code, _, err = run(capsys, ["train", "--model", "rigid-body", "--robot", "planar2", "--data", *paths,
                                "--out", tmp_path / "m.npz"])
    assert code == 2 and err.count("\n") == 1 and re.search(needle, err), err
    assert not (tmp_path / "m.npz").exists()
