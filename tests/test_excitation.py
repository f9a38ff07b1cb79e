"""Fourier excitation: closed forms, finite differences, trajectory files read as untrusted,
limits, the exact gradient of the objective, and the optimiser's guarantees.

Units: SI and radians (s, rad, rad/s, rad/s²).
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from robodyn import paper, robots
from robodyn.errors import DataError, SettingsError
from robodyn.identification import (
    ExcitationLimits,
    FourierTrajectory,
    limits_from_robot,
    load_trajectory,
    optimise_excitation,
    paper_box,
    save_trajectory,
    structural_base,
    trajectory_condition_number,
)
from robodyn.identification import excitation_search as search
from robodyn.identification.trajectory_file import MAX_BYTES

from conftest import PLANAR_PARAMS

ARM = robots.planar2(**PLANAR_PARAMS, viscous=0.2, coulomb=0.3)
ARM_BOX = ExcitationLimits(q_min=(-1.0, -1.5), q_max=(1.5, 1.5), qd_max=(2.0, 2.0),
                           qdd_max=(10.0, 10.0))


def random_fourier(n=3, L=4, period=2.5, seed=0) -> FourierTrajectory:
    rng = np.random.default_rng(seed)
    return FourierTrajectory(period=period, q0=tuple(rng.normal(size=n)),
                             a=rng.normal(size=(L, n)), b=rng.normal(size=(L, n)))


# ---------------------------------------------------------------- the series
def test_fourier_derivatives_match_finite_differences() -> None:
    traj = random_fourier()
    t, h = np.linspace(0.0, 5.0, 41), 1e-5
    q, qd, qdd = traj.evaluate(t)
    qp, qdp, _ = traj.evaluate(t + h)
    qm, qdm, _ = traj.evaluate(t - h)
    np.testing.assert_allclose(qd, (qp - qm) / (2 * h), rtol=0, atol=1e-8)
    np.testing.assert_allclose(qdd, (qdp - qdm) / (2 * h), rtol=0, atol=1e-7)


def test_one_harmonic_is_the_closed_form_and_periodic() -> None:
    T, q0, a, b = 4.0, (0.3, -0.2), (0.5, -1.0), (0.25, 2.0)
    traj = FourierTrajectory(period=T, q0=q0, a=(a,), b=(b,))
    w, t = 2 * math.pi / T, np.linspace(-3.0, 7.0, 23)
    s, c = np.sin(np.outer(t, [w, w])), np.cos(np.outer(t, [w, w]))
    q, qd, qdd = traj.evaluate(t)
    q_hand = np.array(q0) + np.array(a) / w * s - np.array(b) / w * c
    np.testing.assert_allclose(q, q_hand, atol=1e-15)
    np.testing.assert_allclose(qd, np.array(a) * c + np.array(b) * s, atol=1e-15)
    np.testing.assert_allclose(qdd, -np.array(a) * w * s + np.array(b) * w * c, atol=1e-14)
    for x, y in zip(random_fourier().evaluate(t), random_fourier().evaluate(t + 2.5)):
        np.testing.assert_allclose(x, y, atol=1e-12)  # q(t + T) = q(t), and qd, qdd
    q1, qd1, qdd1 = traj.evaluate(1.0)
    assert q1.shape == qd1.shape == qdd1.shape == (2,) and traj.n == 2 and traj.harmonics == 1


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(period=0.0), "period"),
        (dict(period=float("nan")), "period"),
        (dict(q0=(0.0, float("inf"))), "q0"),
        (dict(a=((1.0, 2.0, 3.0),)), "shape"),
        (dict(b=()), "b"),
    ],
)
def test_bad_fourier_settings(kwargs, word) -> None:
    good = dict(period=1.0, q0=(0.0, 0.0), a=((1.0, 2.0),), b=((0.0, 1.0),))
    with pytest.raises(SettingsError, match=word):
        FourierTrajectory(**{**good, **kwargs})


# ---------------------------------------------------------------- files
def test_json_round_trip_is_exact(tmp_path) -> None:
    traj = random_fourier(n=6, L=5, period=10.0, seed=7)
    path = save_trajectory(traj, tmp_path / "t.json", condition_number=float("inf"),
                           robot={"name": "puma560"}, limits=paper_box().describe(), seed=7)
    back = load_trajectory(path)
    assert back == traj
    for x, y in zip(back.evaluate(np.linspace(0, 10, 7)), traj.evaluate(np.linspace(0, 10, 7))):
        np.testing.assert_array_equal(x, y)
    doc = json.loads(path.read_text())
    assert doc["kind"] == "fourier" and doc["condition_number"] is None and doc["seed"] == 7
    assert np.shape(doc["a"]) == (5, 6) and doc["harmonics"] == 5 and "robodyn_version" in doc
    assert [p.name for p in tmp_path.iterdir()] == ["t.json"]  # no temporary file left
    with pytest.raises(SettingsError, match=r"\.json"):
        save_trajectory(traj, tmp_path / "t.csv")
    with pytest.raises(SettingsError, match="overwrite"):
        save_trajectory(traj, tmp_path / "u.json", kind="cosine")


GOOD = {"kind": "fourier", "period": 10.0, "q0": [0.0, 1.0], "a": [[0.1, 0.2], [0.3, 0.4]],
        "b": [[0.0, 0.1], [0.2, 0.3]]}


def _doc(**changes):
    d = {**GOOD, **changes}
    return json.dumps({k: v for k, v in d.items() if v is not ...})


BAD_FILES = {  # name: (content, what the message must name)
    "not-json": ("{kind: fourier", "not valid JSON"),
    "list": ("[1, 2, 3]", "not an object"),
    "wrong-kind": (_doc(kind="cosine"), "trajectory.kind"),
    "kind-not-str": (_doc(kind=3), "trajectory.kind"),
    "nan-string": (_doc(q0=["NaN", 1.0]), "trajectory.q0[0]"),
    "nan-literal": (_doc().replace('"q0": [0.0', '"q0": [NaN'), "NaN"),
    "huge-number": (_doc().replace('"period": 10.0', '"period": 1e999'), "1e999"),
    "big-int": (_doc().replace('"period": 10.0', '"period": ' + "9" * 5000), "5000 digits"),
    "missing-key": (_doc(b=...), "trajectory.b"),
    "row-length": (_doc(a=[[0.1, 0.2, 0.3], [0.3, 0.4]]), "trajectory.a[0]"),
    "row-count": (_doc(b=[[0.0, 0.1]]), "trajectory.b"),
    "a-not-rows": (_doc(a=[0.1, 0.2]), "trajectory.a[0]"),
    "a-not-list": (_doc(a={"x": 1}), "trajectory.a"),
    "empty-q0": (_doc(q0=[], a=[[]], b=[[]]), "trajectory.q0"),
    "too-many-joints": (_doc(q0=[0.0] * 65), "trajectory.q0"),
    "too-many-harmonics": (_doc(a=[[0.0, 0.0]] * 101, b=[[0.0, 0.0]] * 101), "trajectory.a"),
    "negative-period": (_doc(period=-1.0), "trajectory.period"),
    "bool-period": (_doc(period=True), "trajectory.period"),
    "string-period": (_doc(period="10"), "trajectory.period"),
    "null-period": (_doc(period=None), "trajectory.period"),
    "bad-condition": (_doc(condition_number="low"), "trajectory.condition_number"),
    "duplicate-key": ('{"kind": "fourier", "kind": "fourier"}', "twice"),
    "deep": ('{"x": ' + "[" * 100 + "]" * 100 + "}", "nested"),
    "very-deep": ("[" * 200000 + "]" * 200000, "nested"),
    "huge": ('{"pad": "' + "x" * (MAX_BYTES + 10) + '"}', "bytes"),
    "empty": ("", "not valid JSON"),
}


@pytest.mark.parametrize("name", list(BAD_FILES))
def test_bad_trajectory_files_raise_one_line_data_errors(tmp_path, name) -> None:
    content, key = BAD_FILES[name]
    path = tmp_path / f"{name}.json"
    path.write_text(content)
    with pytest.raises(DataError) as err:
        load_trajectory(path)
    message = str(err.value)
    assert "\n" not in message and str(path) in message and "; fix: " in message
    assert key in message, message


def test_unreadable_trajectory_files(tmp_path) -> None:
    (tmp_path / "latin1.json").write_bytes(b'{"kind": "fourier\xe9"}')
    for path, word in ((tmp_path / "missing.json", "cannot read"), (tmp_path, "regular file"),
                       (tmp_path / "latin1.json", "UTF-8")):
        with pytest.raises(DataError, match=word):
            load_trajectory(path)


# ---------------------------------------------------------------- limits
@pytest.mark.parametrize(
    "changes, word",
    [
        (dict(q_max=(1.0, -2.0)), r"q_max\[1\]"),
        (dict(q_min=(1.0, 0.0), q_max=(1.0, 1.0)), r"q_max\[0\]"),
        (dict(qd_max=(2.0, 0.0)), r"qd_max\[1\]"),
        (dict(qdd_max=(-1.0, 1.0)), r"qdd_max\[0\]"),
        (dict(qdd_max=(float("nan"), 1.0)), "qdd_max"),
        (dict(q_min=(0.0,)), "lengths"),
    ],
)
def test_impossible_limits_name_the_limit(changes, word) -> None:
    good = dict(q_min=(-1.0, -1.0), q_max=(1.0, 1.0), qd_max=(2.0, 2.0), qdd_max=(5.0, 5.0))
    with pytest.raises(SettingsError, match=word) as err:
        ExcitationLimits(**{**good, **changes})
    assert "\n" not in str(err.value) and "fix:" in str(err.value)


def test_limit_boxes() -> None:
    box = paper_box()
    deg = np.rad2deg(box.arrays()[:2])
    np.testing.assert_allclose(deg[0], paper.TABLE1["q_min"], atol=1e-12)
    np.testing.assert_allclose(deg[1], [160, 140, 225, 170, 100, 266], atol=1e-12)
    assert box.qd_max == (2.0,) * 6 and box.qdd_max == (10.0,) * 6
    puma = limits_from_robot(robots.puma560(), qd_max=1.0, qdd_max=3.0)
    np.testing.assert_allclose(np.rad2deg(puma.q_min), [-160, -45, -225, -110, -100, -266])
    with pytest.raises(SettingsError, match="pass a box"):
        limits_from_robot(ARM, qd_max=1.0, qdd_max=1.0)  # the planar arm has no limits


def test_make_feasible_holds_between_samples() -> None:
    """Bernstein's margin: inside on the check grid means inside for every t."""
    rng = np.random.default_rng(3)
    C = 3.0 * rng.normal(size=(10, 2))  # far outside the box
    q0, C2, s = search.make_feasible(np.array([0.2, 0.0]), C, ARM_BOX, 10.0, grid=400)
    assert np.all(s < 1)
    fine = np.linspace(0.0, 10.0, 200_001)
    assert ARM_BOX.slack(FourierTrajectory.from_coefficients(10.0, q0, C2), fine) >= 0
    _, C3, s3 = search.make_feasible(q0, 0.5 * C2, ARM_BOX, 10.0, grid=400)
    np.testing.assert_array_equal(s3, 1.0)  # already feasible: untouched
    np.testing.assert_array_equal(C3, 0.5 * C2)


# ---------------------------------------------------------------- the objective
@pytest.mark.parametrize("robot, box", [(ARM, ARM_BOX), (robots.puma560(), paper_box())],
                         ids=["planar2", "puma"])
def test_objective_gradient_matches_finite_differences(robot, box) -> None:
    base = structural_base(robot, box)
    t = np.arange(40) * 10.0 / 40
    objective = search.Objective(robot, base, t, 3, 10.0, (True, True, True))
    x = search.random_start(np.random.default_rng(1), box, 3, 10.0)
    f, g = objective(x)
    assert f == pytest.approx(math.log(trajectory_condition_number(
        robot, FourierTrajectory.from_coefficients(10.0, x[:robot.n], x[robot.n:].reshape(6, -1)),
        base, t)), rel=1e-9)
    h, rng = 1e-6, np.random.default_rng(2)
    for d in rng.normal(size=(6, x.size)):  # directional derivatives along random directions
        fd = (objective(x + h * d)[0] - objective(x - h * d)[0]) / (2 * h)
        assert fd == pytest.approx(g @ d, rel=1e-5, abs=1e-7 * np.abs(g).sum())


# ---------------------------------------------------------------- the optimiser
def test_optimised_excitation_is_feasible_better_and_deterministic(tmp_path) -> None:
    # no time budget: a loaded machine must not cut a start short (deterministic is the point)
    kwargs = dict(harmonics=3, period=10.0, samples=60, starts=2, seed=5, time_budget=None)
    traj, info = optimise_excitation(ARM, ARM_BOX, **kwargs)
    assert ARM_BOX.slack(traj, np.linspace(0.0, 10.0, 100_001)) >= 0
    assert info.condition_number < 0.8 * info.start_condition_number
    assert info.condition_number == pytest.approx(trajectory_condition_number(
        ARM, traj, info.base, np.arange(1000) * 0.01), rel=1e-12)
    assert info.reason == "all starts done" and len(info.starts) == 2 and info.base.rank == 11
    again, _ = optimise_excitation(ARM, ARM_BOX, **kwargs)
    assert again == traj
    back = load_trajectory(save_trajectory(traj, tmp_path / "x.json",
                                           condition_number=info.condition_number))
    assert back == traj


def test_time_budget_stops_early() -> None:
    # Stopped early = fewer starts than asked (one start takes longer than 0.05 s); no bound on
    # the wall time, which a loaded machine stretches without the budget being at fault.
    traj, info = optimise_excitation(ARM, ARM_BOX, harmonics=3, samples=60, starts=50,
                                     time_budget=0.05)
    assert info.reason == "time budget reached"
    assert len(info.starts) < 50 and ARM_BOX.slack(traj, np.linspace(0, 10, 20_001)) >= 0


@pytest.mark.parametrize(
    "kwargs, word",
    [(dict(harmonics=0), "harmonics"), (dict(period=-1.0), "period"),
     (dict(samples=5), "samples"), (dict(starts=0), "starts"),
     (dict(time_budget=0.0), "time_budget"), (dict(samples=10), "samples")],
)
def test_impossible_optimiser_settings(kwargs, word) -> None:
    with pytest.raises(SettingsError, match=word):
        optimise_excitation(ARM, ARM_BOX, **{"harmonics": 2, **kwargs})
    with pytest.raises(SettingsError, match="limits"):
        optimise_excitation(ARM, paper_box())


@pytest.mark.slow
def test_puma_target_condition_number_within_a_minute() -> None:
    """The issue's target: cond <= 100 for the PUMA 560 (motor inertia on) in the paper box,
    |qd| <= 2 rad/s, |qdd| <= 10 rad/s², 5 harmonics, 10 s, within 60 s wall time."""
    robot, box = robots.puma560(), paper_box()
    t0 = time.perf_counter()
    traj, info = optimise_excitation(robot, box, harmonics=5, period=10.0, seed=0, time_budget=60.0)
    wall = time.perf_counter() - t0
    assert wall <= 60.0 + 10.0  # the budget, plus the last start's wrap-up
    assert info.condition_number <= 100.0
    assert box.slack(traj, np.linspace(0.0, 10.0, 200_001)) >= 0
    line = trajectory_condition_number(robot, paper.train_trajectory(), info.base,
                                       np.arange(1000) * paper.TP)
    assert line > 1e6 * info.condition_number  # the paper's line is (numerically) singular
