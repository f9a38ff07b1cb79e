"""Tests of robodyn.logs.resampling: stamps, gaps, episodes, interpolation, held torques, jitter.

Units: t, Tp and max_gap in s; jitter in µs; q in rad; τ in N·m.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import robodyn.logs.resampling as rs
from robodyn.errors import DataError, SettingsError
from robodyn.logs.resampling import clean_times, resample

TP = 0.01


def motion(t):
    """A 0.5–5 Hz multi-sine (rad), and its second derivative (rad/s²)."""
    w = 2 * np.pi * np.array([0.5, 2.0, 5.0])
    a = np.array([0.8, 0.3, 0.05])
    q = (a * np.sin(np.multiply.outer(t, w) + [0.0, 1.0, 2.0])).sum(-1)
    qdd = -(a * w**2 * np.sin(np.multiply.outer(t, w) + [0.0, 1.0, 2.0])).sum(-1)
    return q, qdd


def jittery_log(n=2000, jitter=10e-6, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TP + rng.normal(0.0, jitter, n)
    t[0] = 0.0
    q = np.column_stack([motion(t)[0], 0.5 * motion(t + 0.3)[0]])
    tau = rng.normal(0.0, 1.0, (n, 2))
    return t, q, tau


def test_jitter_is_reported_and_torques_are_held_exactly():
    t, q, tau = jittery_log()
    out = resample(t, q, tau, TP)
    (ep,) = out.episodes
    assert out.info["jitter_std_us"] == pytest.approx(np.sqrt(2) * 10, rel=0.1)  # steps of 10 µs stamps
    assert 30 < out.info["jitter_max_us"] < 60
    np.testing.assert_allclose(np.diff(ep.t), TP, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ep.tau, tau[: len(ep.t)])  # never shifted by a sample
    truth = np.column_stack([motion(ep.t)[0], 0.5 * motion(ep.t + 0.3)[0]])
    assert np.abs(ep.q - truth).max() < 1e-7  # rad: the spline 10 µs from the samples (3.5e-8 at the ends)


def test_cubic_recovers_gamma_far_better_than_pchip_and_linear():
    t, q, tau = jittery_log(jitter=100e-6)
    errors = {}
    for method in rs.METHODS:
        ep = resample(t, q, tau, TP, method=method).episodes[0]
        gamma = (ep.q[2:, 0] - 2 * ep.q[1:-1, 0] + ep.q[:-2, 0]) / TP**2
        exact = motion(ep.t)[0]
        exact_gamma = (exact[2:] - 2 * exact[1:-1] + exact[:-2]) / TP**2
        errors[method] = np.sqrt(np.mean((gamma - exact_gamma) ** 2))
    assert errors["cubic"] < 1e-3  # rad/s²; measured 2e-4
    assert errors["pchip"] > 100 * errors["cubic"] and errors["linear"] > errors["pchip"]


def test_blocks_equal_one_global_spline(monkeypatch):
    monkeypatch.setattr(rs, "BLOCK", 300)
    t, q, tau = jittery_log(1000)
    ep = resample(t, q, tau, TP).episodes[0]
    np.testing.assert_allclose(ep.q, CubicSpline(t, q, axis=0)(ep.t), rtol=0, atol=1e-13)


def test_gaps_split_into_episodes_and_short_ones_are_dropped():
    t, q, tau = jittery_log(600, jitter=0.0)
    keep = np.ones(len(t), bool)
    keep[100:102] = False  # two missing samples: bridged (step 3 Tp < 3.5 Tp)
    keep[300:303] = False  # three missing: split (step 4 Tp)
    keep[310:315] = False  # a 7-sample island after another gap: too short, dropped
    out = resample(t[keep], q[keep], tau[keep], TP)
    assert [len(e.t) for e in out.episodes] == [300, 285]
    assert out.info["gaps"] == 2 and out.info["dropped_episodes"] == 1
    assert "1 episode(s) shorter than 10 samples" in out.warnings[0]
    assert out.episodes[1].t[0] == pytest.approx(3.15)
    assert len(resample(t[keep], q[keep], tau[keep], TP, max_gap=np.inf).episodes) == 1


def test_resample_coarser_than_the_log_is_refused_and_much_finer_warned():
    t, q, tau = jittery_log(300)
    with pytest.raises(SettingsError, match=r"resample step Tp = 0.02 s is coarser than the log's mean "
                                            r"step 0.01 s; fix: resample at Tp <= 0.01 s") as info:
        resample(t, q, tau, 0.02, source="log.csv")
    assert str(info.value).startswith("log.csv: ") and "\n" not in str(info.value)
    out = resample(t, q, tau, 0.004)
    assert "less than half the log's mean step" in out.warnings[0]


def test_held_torque_switches_at_the_nearest_grid_time_when_upsampling():
    t = np.arange(20) * TP
    tau = np.arange(20.0)[:, None]
    q = np.sin(t)[:, None]
    ep = resample(t, q, tau, 0.004).episodes[0]  # grid 0, 4, 8, 12 ms, ...
    # raw sample k (at 10k ms) takes over at the grid time nearest 10k ms
    expected = np.floor((ep.t + 0.002) / TP + 1e-9)
    np.testing.assert_array_equal(ep.tau[:, 0], expected)


def test_repeated_stamps_keep_the_last_and_backward_stamps_are_refused():
    t = np.array([0.0, 0.01, 0.01, 0.02, 0.03])
    q = np.arange(5.0)[:, None]
    t2, q2, tau2, dropped = clean_times(t, q, q.copy(), source="x")
    assert dropped == 1 and list(t2) == [0.0, 0.01, 0.02, 0.03] and list(q2[:, 0]) == [0, 2, 3, 4]
    back = np.array([0.0, 0.01, 0.02, 0.015, 0.03])
    with pytest.raises(DataError, match=r"log.csv: time goes back at sample 3 \(t = 0.02 s then "
                                        r"0.015 s.*fix: split the log"):
        clean_times(back, q, q, source="log.csv")


@pytest.mark.parametrize("kwargs, needle", [
    ({"Tp": 0.0}, "not a positive number of seconds"),
    ({"Tp": float("nan")}, "not a positive number of seconds"),
    ({"Tp": TP, "method": "quintic"}, "unknown resampling method 'quintic'"),
    ({"Tp": TP, "max_gap": -1.0}, "max_gap = -1.0 is not a positive number"),
])
def test_bad_settings_are_one_line(kwargs, needle):
    t, q, tau = jittery_log(50)
    with pytest.raises(SettingsError, match=needle):
        resample(t, q, tau, **kwargs)


def test_nothing_long_enough_between_gaps():
    t = np.array([0.0, 0.01, 0.02, 1.0, 1.01, 2.0, 2.01, 2.02, 2.03])
    q = np.zeros((9, 1))
    with pytest.raises(DataError, match="no stretch between gaps longer than 10 samples"):
        resample(t, q, q, TP)
