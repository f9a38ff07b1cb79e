"""The command line on what real logs carry: a TIAGo excerpt (efforts on 5 of 8 joints, measured
velocities, jittery stamps), time windows, decimation, the model's grid, ``predict --torque``,
the training error, the torque error against the measured torque, efforts against gravity.

Units: SI and radians; torque errors in % of each joint's RMS torque.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.cli.output import effort_scale_warnings
from robodyn.data import Dataset
from robodyn.signals.discretisation import torque_input
from robodyn.logs.windows import decimate
from robodyn.protocols import torque_error

DATA = Path(__file__).parent / "data"
TIAGO = DATA / "tiago_subset.csv"
JOINTS = "torso_lift_joint," + ",".join(f"arm_{i}_joint" for i in range(1, 8))
EFFORTS = "torso_lift_joint,arm_1_joint,arm_2_joint,arm_3_joint,arm_4_joint"
COLUMNS = "t=t,q={name}_position,qd={name}_velocity,tau={name}_effort"


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture()
def tiago(tmp_path):
    urdf = tmp_path / "tiago_no_hand.urdf"
    urdf.write_bytes((DATA / "tiago_no_hand.urdf").read_bytes())
    return tmp_path, urdf


def test_tiago_trains_on_a_window_and_scores_only_the_joints_with_effort(tiago, capsys):
    folder, urdf = tiago
    model = folder / "rb.npz"
    code, out, err = run(capsys, "train", "--model", "rigid-body", "--robot", urdf, "--data", TIAGO, "--columns",
                         COLUMNS, "--joints", JOINTS, "--effort-joints", EFFORTS, "--window", "13:16",
                         "--val-window", "16:", "--resample", "auto", "--no-consistent", "--out", model)
    # (plain least squares: fitted on 3 s of a log whose efforts are not N·m and partly flipped,
    # the consistent fit misses arm_3 and arm_4 by more than their torque; docs/real_robots.md)
    assert code == 0, err
    # against the measured torque, and (the real-log recipe filters) against the filtered one
    training = [line for line in out.splitlines() if line.startswith("training torque error (%")]
    validation = [line for line in out.splitlines() if line.startswith("validation torque error (%")]
    assert len(training) == len(validation) == 1
    assert "the real-log recipe sets --filter butterworth" in err
    assert "arm_5_joint not recorded" in training[0] and "torso_lift_joint " in training[0]
    # the efforts of arm_3 and arm_4 are flipped against the URDF's gravity on this log
    assert "joint arm_3_joint: at low speed the measured effort is -" in err and "--effort-scale" in err
    scores = folder / "scores.json"
    code, out, err = run(capsys, "evaluate", "--model", model, "--data", TIAGO, "--columns", COLUMNS,
                         "--effort-joints", EFFORTS, "--window", "16:", "--no-free-run", "--json", scores)
    assert code == 0, err
    assert "resampled onto the model's grid, Tp = 0.01 s" in err  # no --resample: the model's grid
    result = json.loads(scores.read_text())
    pct = result["torque_rel_rms_pct"]
    assert all(v is not None and v > 0 for v in pct[:5]) and pct[5:] == [None, None, None]
    assert "not recorded on q6, q7, q8" in out
    # a joint without effort is not judged either (3 s of training: a joint with one may be)
    judged = [line for line in out.splitlines() if "exceeds the torque itself" in line]
    assert not any(q in line for line in judged for q in ("q6", "q7", "q8")), judged
    pred = folder / "tau.csv"
    code, out, err = run(capsys, "predict", "--torque", "--model", model, "--data", TIAGO, "--columns", COLUMNS,
                         "--effort-joints", EFFORTS, "--window", "16:", "--out", pred)
    assert code == 0, err
    lines = pred.read_text().splitlines()
    assert lines[0] == "t," + ",".join(f"tau_hat{j}" for j in range(1, 9))
    table = np.loadtxt(lines[1:], delimiter=",")
    assert np.all(np.isnan(table[0, 1:])) and np.all(np.isfinite(table[1:-1, 1:]))  # an edge: no γ there
    assert 16.0 <= table[0, 0] < 16.02  # the log's own time, not a count from zero
    # a row per stamp of the log as recorded (jittery), not per sample of robodyn's 10 ms grid
    stamps = np.loadtxt(TIAGO, delimiter=",", skiprows=1, usecols=0)
    inside = stamps[(stamps >= table[0, 0] - 1e-9) & (stamps <= table[-1, 0] + 1e-9)]
    np.testing.assert_allclose(table[:, 0], inside, rtol=0, atol=1e-9)
    assert np.std(np.diff(table[:, 0])) > 1e-4 and "at the log's own stamps" in out


def test_overlapping_or_lone_validation_windows_are_refused(tiago, capsys):
    folder, urdf = tiago
    base = ["train", "--model", "rigid-body", "--robot", urdf, "--data", TIAGO, "--columns", COLUMNS, "--joints",
            JOINTS, "--effort-joints", EFFORTS, "--resample", "auto", "--out", folder / "m.npz"]
    code, _, err = run(capsys, *base, "--window", "13:16", "--val-window", "15:")
    assert code == 2 and "overlap" in err
    code, _, err = run(capsys, *base, "--val-window", "16:")
    assert code == 2 and "give --window for the training part" in err
    code, _, err = run(capsys, *base, "--window", "30:40")
    assert code == 2 and "keeps fewer than" in err and "13" in err
    assert not (folder / "m.npz").exists()


def test_decimation_filters_before_it_keeps_every_kth_sample():
    Tp, K = 1e-3, 10
    t = np.arange(5000) * Tp
    slow = np.sin(2 * np.pi * 2.0 * t)
    fast = 0.5 * np.sin(2 * np.pi * 430.0 * t)  # picked every 10th sample it would alias to 30 Hz
    q = np.column_stack([slow + fast])
    data = Dataset(t, q, q.copy(), {"effort_joints": [0]})
    out = decimate(data, K)
    assert out.Tp == pytest.approx(K * Tp) and out.N == 500
    inner = slice(20, -20)  # away from the edges
    picked_error = np.abs(q[::K, 0] - slow[::K])[inner].max()
    error = np.abs(out.q[:, 0] - slow[::K])[inner].max()
    assert picked_error > 0.4 and error < 0.01 * picked_error  # 430 Hz is 14 octaves... above a 40 Hz cut-off
    assert out.meta["decimation"]["factor"] == K


def test_decimating_a_dense_log_from_the_command_line_for_the_rigid_body_model(tmp_path, capsys):
    robot = rd.robots.planar2()
    t = np.arange(3000) * 1e-3
    q = np.column_stack([0.8 * np.sin(2 * np.pi * 0.7 * t), 0.6 * np.cos(2 * np.pi * 1.1 * t)])
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    tau = robot.inverse_dynamics(q, qd, qdd) + 0.3 * np.sin(2 * np.pi * 450.0 * t)[:, None]  # drive ripple
    Dataset(t, q, tau).save(tmp_path / "dense.npz")
    code, out, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data",
                         tmp_path / "dense.npz", "--decimate", "10", "--out", tmp_path / "m.npz")
    assert code == 0, err
    assert "decimated by 10: Tp 0.001 s -> 0.01 s" in out
    assert rd.load_model(tmp_path / "m.npz").Tp_ == pytest.approx(0.01)
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data",
                       tmp_path / "dense.npz", "--Tp", "0.0025", "--decimate", "2", "--out", tmp_path / "m.npz")
    assert code == 2 and "--decimate and --Tp" in err


def test_the_torque_error_is_against_the_measured_torque_beside_the_filtered_one():
    robot = rd.robots.planar2()
    t = np.arange(1500) * 0.01
    q = np.column_stack([0.8 * np.sin(0.9 * t), 0.6 * np.cos(1.3 * t)])
    qd, qdd = np.gradient(q, t, axis=0), np.gradient(np.gradient(q, t, axis=0), t, axis=0)
    tau = robot.inverse_dynamics(q, qd, qdd)
    noisy = tau + np.random.default_rng(0).normal(0.0, 0.1, tau.shape) * tau.std(axis=0)
    data = Dataset(t, q, noisy)
    model = rd.RigidBody(robot=robot, filter=rd.FilterSettings("butterworth", cutoff_hz=2.0)).fit(data)
    result = torque_error(model, data)
    tau_hat = model.predict_torque(data)
    measured = torque_input(noisy, model.discretisation)  # the model's torque input, unfiltered
    expected = 100 * np.linalg.norm(tau_hat - measured, axis=0) / np.linalg.norm(measured, axis=0)
    np.testing.assert_allclose(result["torque_rel_rms_pct"], expected, rtol=1e-9)
    # the filter removes the noise from its own target: that figure is the lower one, and named so
    assert np.all(np.array(result["filtered_torque_rel_rms_pct"]) < 0.5 * np.array(result["torque_rel_rms_pct"]))


def test_efforts_flipped_or_in_another_unit_are_named_against_gravity():
    robot = rd.robots.planar2()
    t = np.arange(2000) * 0.01
    q = np.column_stack([0.8 * np.sin(0.5 * t), 0.6 * np.cos(0.7 * t)])
    qd = np.gradient(q, t, axis=0)
    tau = robot.inverse_dynamics(q, qd, np.gradient(qd, t, axis=0))
    assert effort_scale_warnings(robot, Dataset(t, q, tau)) == []
    wrong = tau * np.array([-1.0, 1000.0])  # joint 1 flipped, joint 2 in mN·m
    said = effort_scale_warnings(robot, Dataset(t, q, wrong))
    assert len(said) == 2
    slopes = [float(re.search(r"the measured effort is (\S+) x", line).group(1)) for line in said]
    assert said[0].startswith("joint q1:") and "sign is flipped" in said[0]
    assert said[1].startswith("joint q2:") and "not in N·m" in said[1]
    # friction, inertia and the finite differences are what keeps the slopes off the exact scales
    assert slopes[0] == pytest.approx(-1.0, rel=0.05) and slopes[1] == pytest.approx(1000.0, rel=0.05)
    # a joint whose effort is not recorded is not judged
    assert len(effort_scale_warnings(robot, Dataset(t, q, wrong * [1, 0], {"effort_joints": [0]}))) == 1


def test_predict_torque_keeps_each_episodes_own_clock_and_edges(tmp_path, capsys):
    robot = rd.robots.planar2()
    t = np.arange(400) * 0.01
    q = np.column_stack([0.8 * np.sin(0.9 * t), 0.6 * np.cos(1.3 * t)])
    qd = np.gradient(q, t, axis=0)
    tau = robot.inverse_dynamics(q, qd, np.gradient(qd, t, axis=0))
    stamps = 100.0 + np.where(t < 2.0, t, t + 0.5)  # a clock that starts at 100 s, a 0.5 s gap at 2 s
    with open(tmp_path / "log.csv", "w", encoding="utf-8") as f:
        f.write("time,p1,p2,e1,e2\n")
        for k in range(len(t)):
            f.write(",".join(repr(float(v)) for v in (stamps[k], *q[k], *tau[k])) + "\n")
    columns = "t=time,q=p{i},tau=e{i}"
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data", tmp_path / "log.csv",
                       "--columns", columns, "--out", tmp_path / "m.npz")
    assert code == 0, err
    code, out, err = run(capsys, "predict", "--torque", "--model", tmp_path / "m.npz", "--data", tmp_path / "log.csv",
                         "--columns", columns, "--out", tmp_path / "tau.csv")
    assert code == 0, err
    table = np.loadtxt(tmp_path / "tau.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 0], stamps, atol=1e-9)  # every sample, at its own stamp
    missing = np.flatnonzero(np.isnan(table[:, 1:]).any(axis=1))
    assert missing.tolist() == [0, 199, 200, 399]  # the first and last sample of each episode
    np.testing.assert_allclose(table[1:199, 1:], tau[1:199], rtol=0.05, atol=0.05 * np.abs(tau).max())


def _planar_motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q (N, 2) rad of two sines at 0.7 and 1.1 Hz at the times ``t``, and planar2's exact torque (N, 2)."""
    w = 2 * np.pi * np.array([0.7, 1.1])
    q = np.column_stack([0.8 * np.sin(w[0] * t), 0.6 * np.cos(w[1] * t)])
    qd = np.column_stack([0.8 * w[0] * np.cos(w[0] * t), -0.6 * w[1] * np.sin(w[1] * t)])
    qdd = np.column_stack([-0.8 * w[0] ** 2 * np.sin(w[0] * t), -0.6 * w[1] ** 2 * np.cos(w[1] * t)])
    return q, rd.robots.planar2().inverse_dynamics(q, qd, qdd)


def _jittery_planar_log(path: Path, seconds: float = 3.0, seed: int = 0) -> None:
    """A planar2 log at about 1 kHz with jittery stamps (±0.2 ms), its torque exact."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * 1000)) * 1e-3 + rng.uniform(-2e-4, 2e-4, int(seconds * 1000))
    t[0] = 0.0
    q, tau = _planar_motion(t)
    rows = np.column_stack([t, q, tau])
    np.savetxt(path, rows, delimiter=",", header="time,p1,p2,e1,e2", comments="", fmt="%.10g")


LOG_COLUMNS = "t=time,q=p{i},tau=e{i}"


def test_a_model_trained_on_a_decimated_log_evaluates_a_dense_log_decimated_to_its_grid(tmp_path, capsys):
    # the model's grid (10 ms) is coarser than the held-out log's (1 ms): the log is resampled
    # onto its own grid and decimated as the training data were (it was refused before)
    _jittery_planar_log(tmp_path / "train.csv", seed=0)
    _jittery_planar_log(tmp_path / "held.csv", seed=1)
    code, out, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data",
                         tmp_path / "train.csv", "--columns", LOG_COLUMNS, "--decimate", "10",
                         "--out", tmp_path / "m.npz")
    assert code == 0, err
    code, out, err = run(capsys, "evaluate", "--model", tmp_path / "m.npz", "--data", tmp_path / "held.csv",
                         "--columns", LOG_COLUMNS, "--no-free-run", "--json", tmp_path / "s.json")
    assert code == 0, err
    assert "decimated by 10: Tp 0.001 s -> 0.01 s" in out
    pct = json.loads((tmp_path / "s.json").read_text())["torque_rel_rms_pct"]
    assert max(pct) < 5.0  # an exact torque, the planar arm's own model: a few % from the filters


def test_a_measured_log_gets_the_real_log_recipe_and_a_dataset_keeps_the_plain_defaults(tmp_path, capsys):
    from robodyn import defaults

    _jittery_planar_log(tmp_path / "log.csv")
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data",
                       tmp_path / "log.csv", "--columns", LOG_COLUMNS, "--out", tmp_path / "log.npz")
    assert code == 0, err
    assert "is a measured log: the real-log recipe sets --filter butterworth" in err and "--no-offset" in err
    model = rd.load_model(tmp_path / "log.npz")
    assert model.filter.kind == defaults.LOG_RECIPE["filter"]
    assert (model.coulomb_column, model.weighting, model.offset, model.effort_delay, model.acceleration,
            model.velocity, model.stick_slip) == tuple(defaults.LOG_RECIPE[k] for k in (
                "coulomb_column", "weighting", "offset", "effort_delay", "acceleration", "velocity", "stick_slip"))
    assert model.acceleration_ == "position"  # the log has no velocity column: no choice to make
    # an option given wins over the recipe, and the note names only what the recipe set
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data",
                       tmp_path / "log.csv", "--columns", LOG_COLUMNS, "--filter", "none", "--no-offset",
                       "--out", tmp_path / "given.npz")
    assert code == 0, err
    given = rd.load_model(tmp_path / "given.npz")
    assert given.filter.kind == "none" and given.offset is False and given.weighting == "wls"
    assert "--filter butterworth" not in err and "--coulomb-column smooth, --weighting wls" in err
    # robodyn's own dataset (a simulation): the estimator's plain defaults, no note
    t = np.arange(2000) * 1e-3
    q = np.column_stack([0.8 * np.sin(3 * t), 0.6 * np.cos(5 * t)])
    qd, qdd = np.column_stack([2.4 * np.cos(3 * t), -3 * np.sin(5 * t)]), np.column_stack([-9 * q[:, 0], -25 * q[:, 1]])
    Dataset(t, q, rd.robots.planar2().inverse_dynamics(q, qd, qdd)).save(tmp_path / "sim.npz")
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data",
                       tmp_path / "sim.npz", "--out", tmp_path / "sim_model.npz")
    assert code == 0, err
    plain = rd.load_model(tmp_path / "sim_model.npz")
    assert "real-log recipe" not in err
    assert (plain.filter.kind, plain.coulomb_column, plain.weighting, plain.offset, plain.effort_delay,
            plain.acceleration, plain.velocity) == ("none", defaults.RIGID_BODY_COULOMB_COLUMN,
                                                    defaults.RIGID_BODY_WEIGHTING, False, "none", "position", "measured")


def test_a_log_whose_effort_lags_the_motion_gets_its_delay_found_printed_and_in_predict_torque(tmp_path, capsys):
    # planar2 at 1 kHz, its torque exact, joint 2's effort recorded 20 ms late (a sensor's filter)
    lag, t = 20, np.arange(4000) * 1e-3
    q, tau = _planar_motion(t)
    tau[lag:, 1], tau[:lag, 1] = tau[:-lag, 1].copy(), tau[0, 1]
    np.savetxt(tmp_path / "log.csv", np.column_stack([t, q, tau]), delimiter=",", header="time,p1,p2,e1,e2",
               comments="", fmt="%.12g")
    code, out, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data",
                         tmp_path / "log.csv", "--columns", LOG_COLUMNS, "--out", tmp_path / "m.npz")
    assert code == 0, err
    assert "--effort-delay auto" in err and "--effort-delay none" in err  # the recipe's note names it
    assert "effort delay behind the motion (ms): q1 0, q2 20;" in out
    np.testing.assert_allclose(rd.load_model(tmp_path / "m.npz").effort_delay_, [0.0, lag * 1e-3], atol=1e-12)
    code, _, err = run(capsys, "predict", "--model", tmp_path / "m.npz", "--data", tmp_path / "log.csv",
                       "--columns", LOG_COLUMNS, "--torque", "--out", tmp_path / "tau.csv")
    assert code == 0, err
    predicted = np.genfromtxt(tmp_path / "tau.csv", delimiter=",", names=True)
    inside = slice(200, -200)  # the filter's edges and the delay's held start left out
    error = np.abs(predicted["tau_hat2"][inside] - tau[inside, 1]).max() / np.abs(tau[:, 1]).max()
    assert error < 0.02  # the delayed effort, within the 10 Hz filter's share of a smooth torque
    # without the delay the same model misses the recorded effort by the lag's share of its motion
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data",
                       tmp_path / "log.csv", "--columns", LOG_COLUMNS, "--effort-delay", "none",
                       "--out", tmp_path / "none.npz")
    assert code == 0, err
    code, _, err = run(capsys, "predict", "--model", tmp_path / "none.npz", "--data", tmp_path / "log.csv",
                       "--columns", LOG_COLUMNS, "--torque", "--out", tmp_path / "none.csv")
    ignored = np.genfromtxt(tmp_path / "none.csv", delimiter=",", names=True)
    assert np.abs(ignored["tau_hat2"][inside] - tau[inside, 1]).max() / np.abs(tau[:, 1]).max() > 2 * error


def test_torque_at_stamps_is_linear_between_the_grids_samples_and_nan_beside_an_edge():
    from robodyn.cli.output import at_stamps

    t = 10.0 + 0.01 * np.arange(6)
    values = np.column_stack([2.0 * t - 1.0, -t])
    values[[0, -1]] = np.nan  # an episode's edges
    stamps = np.array([9.99, 10.0, 10.004, 10.013, 10.02, 10.0371, 10.046, 10.05, 10.07])
    kept, out = at_stamps(t, values, stamps)
    np.testing.assert_array_equal(kept, stamps[1:-1])  # outside the grid's span: no row
    inner = (kept > 10.01) & (kept < 10.04)
    np.testing.assert_allclose(out[inner], np.column_stack([2.0 * kept - 1.0, -kept])[inner], rtol=1e-12)
    assert np.isnan(out[~inner]).all()  # at or beside an edge sample
    # the same on a clock counting from 1.7e9 s (a ROS 2 bag's Unix time): still interpolated
    start = 1.7e9
    kept_far, out_far = at_stamps(start + (t - 10.0), values, start + (stamps - 10.0))
    np.testing.assert_allclose(kept_far - start, kept - 10.0, atol=1e-6)
    np.testing.assert_allclose(out_far[inner], out[inner], rtol=1e-6)
    assert np.isnan(out_far[~inner]).all()


def _trained_on_a_jittery_log(tmp_path: Path, capsys) -> list:
    """train.csv and held.csv (jittery planar logs), a model of the first; ``predict`` on the second."""
    _jittery_planar_log(tmp_path / "train.csv", seed=0)
    _jittery_planar_log(tmp_path / "held.csv", seed=1)
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data",
                       tmp_path / "train.csv", "--columns", LOG_COLUMNS, "--out", tmp_path / "m.npz")
    assert code == 0, err
    return ["predict", "--model", tmp_path / "m.npz", "--data", tmp_path / "held.csv", "--columns", LOG_COLUMNS,
            "--out", tmp_path / "tau.csv"]


def _torque_error_at_stamps(tmp_path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """held.csv, tau.csv, the log's row of each table row, and the % error per joint there."""
    log = np.loadtxt(tmp_path / "held.csv", delimiter=",", skiprows=1)
    table = np.loadtxt(tmp_path / "tau.csv", delimiter=",", skiprows=1)
    rows = np.searchsorted(log[:, 0], table[:, 0])
    ok = np.isfinite(table[:, 1:]).all(axis=1)
    error = 100 * np.linalg.norm(table[ok, 1:] - log[rows[ok], 3:], axis=0) / np.linalg.norm(log[rows[ok], 3:], axis=0)
    return log, table, rows, error


def test_predict_torque_on_a_jittery_log_gives_the_torque_at_its_own_stamps(tmp_path, capsys):
    code, out, err = run(capsys, *_trained_on_a_jittery_log(tmp_path, capsys), "--torque")
    assert code == 0, err
    log, table, rows, error = _torque_error_at_stamps(tmp_path)
    np.testing.assert_allclose(table[:, 0], log[rows, 0], rtol=0, atol=1e-9)  # every row a stamp of the log
    assert len(table) >= len(log) - 2
    assert np.isfinite(table[:, 1:]).all(axis=1).sum() >= len(log) - 10
    # against the exact torque at those stamps (the log's own column): the filter, the
    # resampling and the interpolation back leave 0.23 / 0.28 % (measured)
    assert np.all(error < 1.0), error


def test_predict_torque_plots_the_torque_against_the_measured_effort(tmp_path, capsys):
    predict = _trained_on_a_jittery_log(tmp_path, capsys)
    # refused before any work: a figure without --torque, a figure not named .png
    for extra, words in ((["--plot", tmp_path / "f.png"], "only --torque predicts"),
                         (["--torque", "--plot", tmp_path / "f.pdf"], "written as .png")):
        code, _, err = run(capsys, *predict, *extra)
        assert code == 2 and words in err and err.count("\n") == 1, err
        assert not (tmp_path / "tau.csv").exists() and not list(tmp_path.glob("f.*"))
    code, out, err = run(capsys, *predict, "--torque", "--plot", tmp_path / "f.png")
    assert code == 0, err
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the errors the figure shows are those of the file against the log's own efforts
    shown = [float(v) for v in re.findall(r"([\d.]+) %", out.split("wrote " + str(tmp_path / "f.png"))[1])]
    np.testing.assert_allclose(shown, _torque_error_at_stamps(tmp_path)[3], rtol=2e-3)  # printed to 3 digits


def test_the_acceleration_from_the_measured_velocity_is_an_option_of_the_rigid_body_kinds(tiago, capsys):
    folder, urdf = tiago
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", urdf, "--data", TIAGO, "--columns",
                       COLUMNS, "--joints", JOINTS, "--effort-joints", EFFORTS, "--no-consistent",
                       "--acceleration", "velocity", "--out", folder / "v.npz")
    assert code == 0, err
    assert rd.load_model(folder / "v.npz").acceleration == "velocity"  # kept in the model file
    code, _, err = run(capsys, "train", "--model", "niim", "--data", TIAGO, "--columns", COLUMNS,
                       "--acceleration", "velocity", "--out", folder / "n.npz")
    assert code == 2 and "--acceleration" in err and err.count("\n") == 1, err
    assert not (folder / "n.npz").exists()


def test_asymmetric_coulomb_friction_is_an_option_of_the_command_line(tmp_path, capsys):
    _jittery_planar_log(tmp_path / "log.csv")
    base = ["train", "--robot", "planar2", "--data", tmp_path / "log.csv", "--columns", LOG_COLUMNS]
    code, _, err = run(capsys, *base, "--model", "rigid-body", "--asymmetric-coulomb", "--no-offset",
                       "--out", tmp_path / "a.npz")
    assert code == 0, err
    model = rd.load_model(tmp_path / "a.npz")
    assert model.coulomb_offset is True and any(name.endswith(".coulomb_offset") for name in model.base_names_)
    # with the recipe's offset the two are one base parameter: fc+ != fc- is offset + coulomb while moving
    code, _, err = run(capsys, *base, "--model", "rigid-body", "--asymmetric-coulomb", "--out", tmp_path / "o.npz")
    assert code == 0, err
    assert any(".coulomb_offset + 1 " in name for name in rd.load_model(tmp_path / "o.npz").base_names_)
    code, _, err = run(capsys, *base, "--model", "rigid-body", "--asymmetric-coulomb", "--no-friction",
                       "--out", tmp_path / "b.npz")
    assert code == 2 and "--asymmetric-coulomb shapes the Coulomb friction column" in err
    code, _, err = run(capsys, "train", "--model", "niim", "--data", tmp_path / "log.csv", "--columns", LOG_COLUMNS,
                       "--asymmetric-coulomb", "--out", tmp_path / "c.npz")
    assert code == 2 and "--asymmetric-coulomb applies to rigid-body, hybrid" in err
    assert not (tmp_path / "b.npz").exists() and not (tmp_path / "c.npz").exists()


def test_stick_slip_prediction_is_the_recipes_and_an_option_of_the_rigid_body_model(tmp_path, capsys):
    _jittery_planar_log(tmp_path / "log.csv")
    base = ["train", "--robot", "planar2", "--data", tmp_path / "log.csv", "--columns", LOG_COLUMNS]
    code, _, err = run(capsys, *base, "--model", "rigid-body", "--out", tmp_path / "r.npz")
    assert code == 0 and "--stick-slip" in err and "--no-stick-slip" in err, err  # named by the recipe's note
    assert rd.load_model(tmp_path / "r.npz").stick_slip is True
    code, _, err = run(capsys, *base, "--model", "rigid-body", "--no-stick-slip", "--out", tmp_path / "n.npz")
    assert code == 0, err
    assert rd.load_model(tmp_path / "n.npz").stick_slip is False
    code, _, err = run(capsys, *base, "--model", "hybrid", "--stick-slip", "--epochs", "2", "--out", tmp_path / "h.npz")
    assert code == 2 and "--stick-slip applies to rigid-body, not to hybrid" in err and err.count("\n") == 1, err
    assert not (tmp_path / "h.npz").exists()


def test_effort_joints_by_name_where_the_columns_are_numbered(tiago, capsys):
    # the same log with its columns numbered (q1.., qd1.., tau1..): --effort-joints still takes the
    # names of the URDF joints --joints lists, and predict takes them from the model
    folder, urdf = tiago
    rows = TIAGO.read_text().splitlines()
    header = rows[0].split(",")
    names = JOINTS.split(",")
    renamed = {f"{j}_{kind}": f"{short}{i + 1}" for i, j in enumerate(names)
               for kind, short in (("position", "q"), ("velocity", "qd"), ("effort", "tau"))}
    (folder / "numbered.csv").write_text("\n".join([",".join(renamed.get(h, h) for h in header), *rows[1:]]) + "\n")
    base = ["--data", folder / "numbered.csv", "--columns", "t=t,q=q{i},qd=qd{i},tau=tau{i}", "--effort-joints", EFFORTS]
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", urdf, "--joints", JOINTS, *base,
                       "--no-consistent", "--out", folder / "m.npz")
    assert code == 0, err
    assert rd.load_model(folder / "m.npz").fitted_joints_.tolist() == [0, 1, 2, 3, 4]
    code, _, err = run(capsys, "predict", "--torque", "--model", folder / "m.npz", *base, "--out", folder / "p.csv")
    assert code == 0, err
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", urdf, "--joints", JOINTS, *base[:-1],
                       "torso_lift_joint,elbow", "--out", folder / "x.npz")
    assert code == 2 and "effort joint 'elbow' is not one of the log's joints" in err and not (folder / "x.npz").exists()


def test_predicted_torque_is_written_in_the_effort_unit_the_mapping_declares(tmp_path, capsys):
    _jittery_planar_log(tmp_path / "log.csv")
    table = np.loadtxt(tmp_path / "log.csv", delimiter=",", skiprows=1)
    table[:, 3:] *= 1000.0  # the same efforts in mN·m
    np.savetxt(tmp_path / "mnm.csv", table, delimiter=",", header="time,p1,p2,e1,e2", comments="", fmt="%.10g")
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", "planar2", "--data", tmp_path / "log.csv",
                       "--columns", LOG_COLUMNS, "--out", tmp_path / "m.npz")
    assert code == 0, err
    written = {}
    for name, columns in (("log", LOG_COLUMNS), ("mnm", LOG_COLUMNS + ":mN.m")):
        code, out, err = run(capsys, "predict", "--torque", "--model", tmp_path / "m.npz", "--data",
                             tmp_path / f"{name}.csv", "--columns", columns, "--out", tmp_path / f"{name}_tau.csv")
        assert code == 0, err
        written[name] = np.genfromtxt(tmp_path / f"{name}_tau.csv", delimiter=",", names=True)
    assert "mN.m as the mapping declares" in out
    for j in (1, 2):
        np.testing.assert_allclose(written["mnm"][f"tau_hat{j}"], 1000.0 * written["log"][f"tau_hat{j}"],
                                   rtol=1e-9, atol=1e-9)


def test_joints_in_another_order_than_the_urdfs_are_refused_with_the_order(tiago, capsys):
    # a log's columns are read in the order --joints gives; the model's q follows the URDF: listing
    # arm_2 before arm_1 fitted each one's data to the other without a word
    folder, urdf = tiago
    names = JOINTS.split(",")
    shuffled = ",".join([names[0], names[2], names[1], *names[3:]])
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", urdf, "--joints", shuffled, "--data", TIAGO,
                       "--columns", COLUMNS, "--effort-joints", EFFORTS, "--out", folder / "m.npz")
    assert code == 2 and f"fix: --joints {JOINTS}" in err and err.count("\n") == 1, err
    assert not (folder / "m.npz").exists()
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", urdf, "--joints", JOINTS, "--data", TIAGO,
                       "--columns", COLUMNS, "--effort-joints", EFFORTS, "--no-consistent", "--out", folder / "m.npz")
    assert code == 0, err
    code, _, err = run(capsys, "predict", "--torque", "--model", folder / "m.npz", "--data", TIAGO, "--columns",
                       COLUMNS, "--joints", shuffled, "--out", folder / "p.csv")
    assert code == 2 and "another order than the robot's q" in err and not (folder / "p.csv").exists()


def test_evaluate_says_what_its_true_rows_are_on_a_measured_log(tiago, capsys):
    folder, urdf = tiago
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", urdf, "--joints", JOINTS, "--data", TIAGO,
                       "--columns", COLUMNS, "--effort-joints", EFFORTS, "--no-consistent", "--out", folder / "m.npz")
    assert code == 0, err
    code, out, err = run(capsys, "evaluate", "--model", folder / "m.npz", "--data", TIAGO, "--robot", urdf, "--joints",
                         JOINTS, "--columns", COLUMNS, "--effort-joints", EFFORTS, "--no-free-run")
    assert code == 0, err
    assert "torque error, true (%)" in out and "these rows are the model of --robot's URDF" in out


def test_a_run_split_by_signal_into_files_is_named_as_such(tiago, capsys):
    """figaroh ships its TIAGo log as one file per signal: given as several runs, the first file
    misses the effort columns that another holds, and the refusal says what that means."""
    folder, urdf = tiago
    rows = TIAGO.read_text().splitlines()
    header = rows[0].split(",")
    parts = {"motion": lambda c: not c.endswith("_effort"), "effort": lambda c: c == "t" or c.endswith("_effort")}
    for name, keep in parts.items():
        cols = [j for j, c in enumerate(header) if keep(c)]
        (folder / f"{name}.csv").write_text("\n".join(",".join(r.split(",")[j] for j in cols) for r in rows) + "\n")
    common = ["--columns", COLUMNS, "--joints", JOINTS, "--effort-joints", EFFORTS, "--out", folder / "m.npz"]
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", urdf, "--data", folder / "motion.csv",
                       folder / "effort.csv", *common)
    assert code == 2 and not (folder / "m.npz").exists()
    assert ("motion.csv has no column 'torso_lift_joint_effort', which " in err
            and "effort.csv holds: several --data files are several runs" in err and "join them by column" in err)
    assert len(err.strip().splitlines()) == 1
    # a column no file holds (a typo) keeps the mapping's own message
    code, _, err = run(capsys, "train", "--model", "rigid-body", "--robot", urdf, "--data", folder / "motion.csv",
                       folder / "effort.csv", *common[:1], COLUMNS.replace("_effort", "_efort"), *common[2:])
    assert code == 2 and "is not in the log" in err and "split by signal" not in err
