"""Datasets of several episodes: joining, splitting, files, fits and evaluation that never
form q̇ or γ across a seam, and the command line that makes and trains on them.

Units: t s, q rad, τ N·m.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.data import Dataset, join_episodes
from robodyn.errors import DataError
from robodyn.identification import (ExcitationLimits, episode_excitations, load_trajectories, load_trajectory, paper_box,
                                    save_episodes)
from robodyn.models.problem import discrete_signals
from robodyn.models.rigid_body import RigidBody


def run(capsys, argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def record(N: int, n: int = 2, offset: float = 0.0, seed: int = 0, **meta) -> Dataset:
    rng = np.random.default_rng(seed)
    t = 0.01 * np.arange(N)
    q = offset + np.cumsum(rng.normal(0, 1e-3, (N, n)), axis=0)
    return Dataset(t, q, rng.normal(0, 1, (N, n)), meta)


def test_join_and_split_give_back_the_episodes_and_their_meta():
    a, b, c = record(5, seed=1, seed_=1), record(7, offset=3.0, seed=2, seed_=2), record(6, seed=3, seed_=3)
    joined = join_episodes([a, b, c])
    assert joined.episode_starts == (0, 5, 12) and joined.N == 18
    assert np.allclose(np.diff(joined.t), 0.01)  # one uniform grid: the file formats hold it
    parts = joined.episodes()
    for original, part in zip((a, b, c), parts):
        assert np.array_equal(original.q, part.q) and np.array_equal(original.tau, part.tau)
        assert part.meta["seed_"] == original.meta["seed_"]
    assert "seed_" not in joined.meta  # differs between episodes: kept per episode only
    assert joined.meta["T"] == pytest.approx(0.18)


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_episode_boundaries_survive_the_files(tmp_path, suffix):
    joined = join_episodes([record(5), record(9, offset=1.0)])
    joined.save(tmp_path / f"d{suffix}")
    loaded = rd.load_dataset(tmp_path / f"d{suffix}")
    assert loaded.episode_starts == (0, 5)
    assert np.array_equal(loaded.episodes()[1].q, joined.episodes()[1].q)


def test_a_slice_keeps_the_episodes_it_touches_and_refuses_a_stub():
    joined = join_episodes([record(5), record(7, offset=1.0), record(6, offset=2.0)])
    assert joined.slice(5, 12).episode_starts == (0,)
    assert joined.slice(1, 12).episode_starts == (0, 4)
    assert joined.slice(6, None).episode_starts == (0, 6)
    with pytest.raises(DataError, match="fewer than 3 samples of an episode"):
        joined.slice(3, 12)


@pytest.mark.parametrize("starts", [[1, 4], [0, 4, 3], [0, 9], [0, 2], "x", [0, True]])
def test_bad_episode_starts_are_refused_by_name(starts):
    with pytest.raises(DataError, match="meta\\['episodes'\\]"):
        record(10, episodes=starts).episodes()


def test_no_gamma_across_the_seam():
    """Two records 3 rad apart: γ at a seam would be ~3/Tp² = 3e4 rad/s²."""
    joined = join_episodes([record(50), record(50, offset=3.0)])
    s = discrete_signals(joined)
    assert len(s.gamma) == 96 and np.abs(s.gamma).max() < 100
    stacked = np.vstack([e.gamma() for e in joined.episodes()])
    assert np.array_equal(s.gamma, stacked)


@pytest.fixture(scope="module")
def planar_episodes():
    robot = rd.robots.planar2()
    box = ExcitationLimits(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), qd_max=(2.0, 2.0),
                                             qdd_max=(10.0, 10.0))
    controller = rd.SlidingMode(robot, switching="saturation")
    trajectories = episode_excitations(box, 4, 1.0, seed=3)
    return robot, [rd.simulate(robot, tr, controller, T=1.0, progress=False) for tr in trajectories]


def test_niim_on_a_list_equals_niim_on_the_joined_dataset(planar_episodes):
    _, episodes = planar_episodes
    a = rd.NIIM(epochs=3, seed=1, progress=False).fit(episodes)
    b = rd.NIIM(epochs=3, seed=1, progress=False).fit(join_episodes(episodes))
    assert np.array_equal(a.weights_, b.weights_)


def test_evaluate_pools_the_episodes_by_samples(planar_episodes):
    robot, episodes = planar_episodes
    model = RigidBody(robot=robot, discretisation="zoh").fit(episodes[0])
    pooled = rd.evaluate(model, join_episodes(episodes), robot=robot)
    each = [rd.evaluate(model, e, robot=robot, free_run=False) for e in episodes]
    weights = np.array([e["N"] for e in each], dtype=float)
    expected = weights @ np.array([e["Qav_deg"] for e in each]) / weights.sum()
    assert np.allclose(pooled["Qav_deg"], expected) and pooled["N"] == weights.sum()
    assert np.allclose(pooled["Qmax_deg"], np.max([e["Qmax_deg"] for e in each], axis=0))
    assert "multi_step" in pooled["unavailable"] and len(pooled["episodes"]) == 4


def test_episode_excitations_stay_in_the_box_and_are_seeded_per_episode():
    box = paper_box()
    first = episode_excitations(box, 6, 2.0, seed=5)
    again = episode_excitations(box, 3, 2.0, seed=5)
    for a, b in zip(first, again):
        assert np.array_equal(a.coefficients(), b.coefficients())
    t = np.linspace(0.0, 2.0, 4001)
    for trajectory in first:
        assert box.slack(trajectory, t) >= 0.0
    centres = np.array([tr.evaluate(t)[0].mean(axis=0) for tr in episode_excitations(box, 40, 2.0)])
    q_min, q_max, _, _ = box.arrays()
    # the centres spread over the box: every joint's visit more than half of its range
    assert np.all(centres.max(axis=0) - centres.min(axis=0) > 0.5 * (q_max - q_min))


def test_episode_set_file_round_trip_and_refusals(tmp_path):
    trajectories = episode_excitations(paper_box(), 3, 2.0, seed=1)
    path = tmp_path / "set.json"
    save_episodes(trajectories, path, seed=1)
    loaded = load_trajectories(path)
    assert [t.period for t in loaded] == [2.0] * 3
    assert np.array_equal(loaded[2].coefficients(), trajectories[2].coefficients())
    with pytest.raises(DataError, match="load_trajectories"):
        load_trajectory(path)  # one trajectory expected: the message names the reader of sets
    doc = json.loads(path.read_text())
    for broken, match in (({**doc, "episodes": {}}, "episodes"), ({**doc, "episodes": [1]}, "episodes\\[0\\]"),
                          ({**doc, "episodes": [doc["episodes"][0], {**doc["episodes"][1], "q0": [0.0]}]},
                           "episodes\\[1\\]")):
        path.write_text(json.dumps(broken))
        with pytest.raises(DataError, match=match):
            load_trajectories(path)


def test_cli_excite_simulate_train_evaluate_on_episodes(tmp_path, capsys):
    box = ["--q-min-deg", "-40", "-80", "--q-max-deg", "40", "80"]
    code, out, err = run(capsys, ["excite", "--robot", "planar2", *box, "--episodes", "6", "--period", "1",
                                  "--out", tmp_path / "set.json"])
    assert code == 0, err
    assert "6 random episodes" in out and json.loads((tmp_path / "set.json").read_text())["count"] == 6
    code, out, err = run(capsys, ["simulate", "--robot", "planar2", "--trajectory", tmp_path / "set.json",
                                  "--controller", "smc-sat", "--out", tmp_path / "train.npz"])
    assert code == 0, err
    data = rd.load_dataset(tmp_path / "train.npz")
    assert data.episode_starts == (0, 100, 200, 300, 400, 500)
    code, out, err = run(capsys, ["train", "--model", "lagrangian", "--data", tmp_path / "train.npz",
                                  "--val-episodes", "5:", "--epochs", "3", "--hidden", "4", "--hidden-bias", "4",
                                  "--target", "acceleration", "--out", tmp_path / "lag.npz"])
    assert code == 0, err
    model = rd.load_model(tmp_path / "lag.npz")
    assert model.kind == "Lagrangian" and model.n_episodes_ == 5 and model.hidden == (4,)
    assert model.hidden_potential == (4,) and model.target == "acceleration"
    code, out, err = run(capsys, ["evaluate", "--model", tmp_path / "lag.npz", "--data", tmp_path / "train.npz"])
    assert code == 0, err
    assert "within each of 6 episodes" in out


@pytest.mark.parametrize("argv, match", [
    (["--model", "niim", "--stride", "2"], "--stride applies to"),
    (["--model", "pd-iim", "--target", "acceleration"], "--target applies to lagrangian"),
    (["--model", "pd-niim", "--friction-law", "viscous"], "--friction-law applies to lagrangian"),
    (["--model", "lagrangian", "--val", "x.npz", "--val-fraction", "0.2"], "--val and --val-fraction"),
    (["--model", "lagrangian", "--weighting", "wls"], "apply to rigid-body"),
])
def test_train_refuses_options_of_other_kinds(tmp_path, capsys, argv, match):
    join_episodes([record(20), record(20)]).save(tmp_path / "d.npz")
    code, out, err = run(capsys, ["train", *argv, "--data", tmp_path / "d.npz", "--out", tmp_path / "m.npz"])
    assert code == 2 and match in err and err.count("\n") == 1 and "fix:" in err
    assert not (tmp_path / "m.npz").exists()


def test_train_warns_when_the_model_is_no_use_and_not_when_it_is(planar_episodes, tmp_path, capsys):
    _, episodes = planar_episodes
    join_episodes(episodes).save(tmp_path / "d.npz")
    code, _, err = run(capsys, ["train", "--model", "niim", "--epochs", "1", "--data", tmp_path / "d.npz",
                                "--out", tmp_path / "niim.npz"])
    assert code == 0 and "robodyn: warning: on the training data, the model loses to the naive predictor" in err
    code, _, err = run(capsys, ["train", "--model", "rigid-body", "--robot", "planar2", "--discretisation", "zoh",
                                "--data", tmp_path / "d.npz", "--out", tmp_path / "rb.npz"])
    assert code == 0 and "warning" not in err, err


def test_predict_numbers_the_samples_of_every_episode(planar_episodes, tmp_path, capsys):
    _, episodes = planar_episodes
    joined = join_episodes(episodes)
    joined.save(tmp_path / "d.npz")
    model = rd.NIIM(epochs=2, progress=False).fit(episodes)
    expected = np.concatenate([model.predict(e) for e in episodes])
    assert np.array_equal(model.predict(joined), expected)  # per episode, no row across a seam
    model.save(tmp_path / "niim.npz")
    code, out, err = run(capsys, ["predict", "--model", tmp_path / "niim.npz", "--data", tmp_path / "d.npz",
                                  "--out", tmp_path / "p.csv"])
    assert code == 0, err
    table = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    index = table[:, 0].astype(int)
    assert len(index) == joined.N - 2 * len(episodes) and 100 not in index and 101 not in index
    assert np.allclose(table[:, 1:], expected)


@pytest.mark.parametrize("meta, needle", [
    ({"episodes": [0, 10**30]}, "meta['episodes']"),
    ({"episodes": [0, 5], "episode_meta": [1, 2]}, "episode_meta"),
    ({"episodes": [0, 9]}, "meta['episodes']"),
    ({"episode_meta": [{}]}, "without meta['episodes']"),
])
def test_hostile_episode_meta_in_a_file_is_one_line_naming_it(tmp_path, capsys, meta, needle):
    record(10, **meta).to_npz(tmp_path / "d.npz")
    code, _, err = run(capsys, ["train", "--model", "niim", "--epochs", "1", "--data", tmp_path / "d.npz",
                                "--out", tmp_path / "m.npz"])
    assert code == 2 and needle in err and str(tmp_path / "d.npz") in err and err.count("\n") == 1, err
    assert not (tmp_path / "m.npz").exists()


@pytest.mark.parametrize("argv, needle", [
    (["train", "--model", "rigid-body", "--robot", "planar2", "--seed", "3"], "--seed set the networks"),
    (["train", "--model", "lagrangian", "--joints", "a,b"], "--joints selects"),
    (["train", "--model", "rigid-body", "--robot", "planar2", "--filter", "butterworth:1e-6"], "edge extension"),
    (["evaluate", "--model", "MODEL", "--armature", "0.1"], "--armature shape the robot of --robot"),
    (["evaluate", "--model", "MODEL", "--closed-loop"], "follow one record"),
])
def test_options_that_would_be_ignored_are_refused(planar_episodes, tmp_path, capsys, argv, needle):
    _, episodes = planar_episodes
    join_episodes(episodes).save(tmp_path / "d.npz")
    RigidBody(robot="planar2").fit(episodes).save(tmp_path / "rb.npz")
    argv = [str(tmp_path / "rb.npz") if a == "MODEL" else a for a in argv]
    out = [] if argv[0] == "evaluate" else ["--out", tmp_path / "m.npz"]
    code, _, err = run(capsys, [*argv, "--data", tmp_path / "d.npz", *out])
    assert code == 2 and needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "m.npz").exists()


def test_excite_refuses_options_of_the_other_mode(tmp_path, capsys):
    code, _, err = run(capsys, ["excite", "--robot", "planar2", "--episodes", "3", "--starts", "4",
                                "--q-min-deg", "-40", "-80", "--q-max-deg", "40", "80", "--out", tmp_path / "s.json"])
    assert code == 2 and "--starts" in err
    code, _, err = run(capsys, ["excite", "--robot", "planar2", "--intensity-min", "0.5",
                                "--q-min-deg", "-40", "-80", "--q-max-deg", "40", "80", "--out", tmp_path / "s.json"])
    assert code == 2 and "--intensity-min applies to --episodes" in err
    assert not (tmp_path / "s.json").exists()


def test_pooled_torque_error_is_the_error_over_all_samples(planar_episodes):
    """Σ‖e‖²/Σ‖τ‖² over every episode's rows, also where one episode's error is exactly zero."""
    robot, episodes = planar_episodes
    model = RigidBody(robot=robot, discretisation="zoh").fit(episodes[0])
    pooled = rd.evaluate(model, join_episodes(episodes), robot=robot, inertia=False)
    from robodyn.protocols import torque_error

    parts = [torque_error(model, e, keep_series=True)["series"] for e in episodes]
    e2 = sum(((p["tau_hat"] - p["tau"]) ** 2).sum(axis=0) for p in parts)
    t2 = sum((p["tau"] ** 2).sum(axis=0) for p in parts)
    np.testing.assert_allclose(pooled["torque_rel_rms_pct"], 100 * np.sqrt(e2 / t2), rtol=1e-10)
