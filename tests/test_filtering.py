"""Tests of robodyn.signals.filtering: settings, known derivatives, zero phase, noise reduction, episodes.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s, cut-offs in Hz.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import signal

from robodyn.data import Dataset
from robodyn.signals.discretisation import torque_input, velocity
from robodyn.errors import SettingsError
from robodyn.signals.filtering import FilterSettings, default_cutoff, filtered_signals, smooth

TP = 0.01
QUANTUM = 2 * np.pi / 2**18  # an 18-bit encoder, rad
T = np.arange(1000) * TP


def sine(f, a=0.5, phase=0.3, t=T):
    w = 2 * np.pi * f
    return a * np.sin(w * t + phase), a * w * np.cos(w * t + phase), -a * w**2 * np.sin(w * t + phase)


def dataset(q, tau=None, t=T):
    q = np.asarray(q, float).reshape(len(t), -1)
    tau = np.cos(t)[:, None] * np.ones(q.shape[1]) if tau is None else tau
    return Dataset(t, q, tau)


# ---------------------------------------------------------------------------- settings


@pytest.mark.parametrize("kwargs, needle", [
    ({"kind": "kalman"}, "kind = 'kalman' is not a filter"),
    ({"kind": "none", "cutoff_hz": 10.0}, "cutoff_hz does not apply to kind='none'"),
    ({"kind": "butterworth", "window": 11}, "window applies to kind='savgol' only"),
    ({"kind": "butterworth", "cutoff_hz": -1.0}, "cutoff_hz = -1.0 is not a positive frequency"),
    ({"kind": "butterworth", "order": 12}, "order = 12 is not a filter order 1 … 8"),
    ({"kind": "savgol", "window": 10}, "window = 10 is not an odd number of samples"),
    ({"kind": "savgol", "order": 1}, "order = 1 is not a polynomial degree 2 … 6"),
    ({"kind": "savgol", "window": 11, "cutoff_hz": 5.0}, "either window or cutoff_hz"),
])
def test_bad_settings_are_one_line(kwargs, needle):
    with pytest.raises(SettingsError, match=needle) as info:
        FilterSettings(**kwargs)
    assert "\n" not in str(info.value) and "; fix: " in str(info.value)


def test_cutoff_at_or_above_nyquist_is_refused():
    with pytest.raises(SettingsError, match=r"cutoff_hz = 60 Hz is at or above the Nyquist frequency "
                                            r"50 Hz of data sampled every 0.01 s; fix: give a cut-off "
                                            r"below 50 Hz \(default 10 Hz\)"):
        filtered_signals(dataset(sine(1)[0]), FilterSettings("butterworth", cutoff_hz=60.0))
    with pytest.raises(SettingsError, match="at or above the Nyquist"):
        FilterSettings("savgol", cutoff_hz=50.0).resolve(TP)
    with pytest.raises(SettingsError, match="window of 1001 samples is longer than an episode"):
        filtered_signals(dataset(sine(1)[0]), FilterSettings("savgol", window=1001))


def test_defaults_from_the_sampling_rate():
    assert default_cutoff(0.01) == 10.0 and default_cutoff(0.001) == 10.0
    assert default_cutoff(0.05) == pytest.approx(4.0)  # 20 Hz: 0.4 × Nyquist
    assert FilterSettings("butterworth").resolve(TP) == FilterSettings("butterworth", cutoff_hz=10.0, order=4)
    assert FilterSettings("savgol").resolve(TP) == FilterSettings("savgol", order=4, window=15)


@pytest.mark.parametrize("settings", [FilterSettings(), FilterSettings("butterworth", cutoff_hz=7.5),
                                      FilterSettings("savgol", order=3, window=21),
                                      FilterSettings("savgol").resolve(TP)])
def test_json_round_trip(settings):
    doc = json.loads(json.dumps(settings.describe()))
    assert FilterSettings.from_dict(doc) == settings
    assert FilterSettings.from_dict(None) == FilterSettings()


def test_from_dict_refuses_bad_documents():
    with pytest.raises(SettingsError, match="filter.order must be an integer"):
        FilterSettings.from_dict({"kind": "butterworth", "order": "4"}, source="model.npz")
    with pytest.raises(SettingsError, match="unknown filter setting 'cutof'"):
        FilterSettings.from_dict({"kind": "butterworth", "cutof": 3}, source="model.npz")
    with pytest.raises(SettingsError, match="filter.kind"):
        FilterSettings.from_dict({"kind": "fir"}, source="model.npz")


# ------------------------------------------------------------------------------ signals


@pytest.mark.parametrize("d", ["paper", "zoh"])
def test_no_filter_is_exactly_the_discretisation(d):
    rng = np.random.default_rng(0)
    ds = Dataset(T, rng.normal(size=(1000, 2)), rng.normal(size=(1000, 2)))
    q, qd, gamma, tau = filtered_signals(ds, FilterSettings(), d)
    np.testing.assert_array_equal(q, ds.q[1:-1])
    np.testing.assert_array_equal(qd, velocity(ds.q, ds.Tp, d))
    np.testing.assert_array_equal(gamma, ds.gamma())
    np.testing.assert_array_equal(tau, torque_input(ds.tau, d))


@pytest.mark.parametrize("kind", ["butterworth", "savgol"])
def test_known_sinusoid_derivatives_are_recovered(kind):
    """2 Hz, 0.5 rad: γ within 0.2 % of its amplitude away from the ends (10 % of the log) and
    5 % at the ends; the velocity of each discretisation within 0.5 %."""
    for d in ("paper", "zoh"):
        q, qd, qdd = sine(2.0)
        q_k, qd_k, gamma, _ = filtered_signals(dataset(q), FilterSettings(kind), d)
        amplitude = 0.5 * (2 * np.pi * 2.0) ** 2
        err = np.abs(gamma[:, 0] - qdd[1:-1]) / amplitude
        assert err[100:-100].max() < 2e-3 and err.max() < 5e-2
        want = qd[1:-1] if d == "zoh" else (q[1:-1] - q[:-2]) / TP  # what each discretisation means
        assert np.abs(qd_k[100:-100, 0] - want[100:-100]).max() < 5e-3 * 0.5 * 2 * np.pi * 2.0
        np.testing.assert_allclose(q_k[100:-100, 0], q[101:-101], atol=1e-4)


def test_slow_motion_is_recovered_over_the_whole_log():
    q, _, qdd = sine(0.5)
    gamma = filtered_signals(dataset(q), FilterSettings("butterworth"))[2][:, 0]
    assert np.abs(gamma - qdd[1:-1]).max() < 5e-3 * 0.5 * (2 * np.pi * 0.5) ** 2  # ends included


def test_filtfilt_has_zero_phase():
    """No lag: the filtered 3 Hz sine peaks where the sine does (a causal pass lags ~20 ms)."""
    q = sine(3.0, phase=0.0)[0]
    zero = smooth(q[:, None], TP, FilterSettings("butterworth"))[:, 0]
    sos = signal.butter(4, 10.0, fs=1 / TP, output="sos")
    causal = signal.sosfilt(sos, q)

    def lag(x):
        mid = slice(200, 800)
        c = np.correlate(x[mid] - x[mid].mean(), q[mid] - q[mid].mean(), "full")
        k = np.argmax(c) - (len(q[mid]) - 1)
        y0, y1, y2 = c[np.argmax(c) - 1: np.argmax(c) + 2]  # parabolic peak: sub-sample lag
        return (k + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)) * TP

    assert abs(lag(zero)) < 1e-4 and lag(causal) > 0.01
    np.testing.assert_allclose(zero[100:-100], q[100:-100], atol=1e-3 * 0.5)


def test_quantised_encoder_gamma_noise_is_reduced():
    """18-bit quantisation at 100 Hz: γ noise 0.17 rad/s² raw, reduced ≥ 25× (Butterworth) and
    ≥ 15× (Savitzky–Golay) by the defaults (measured 35× and 19×)."""
    q = sine(0.5)[0][:, None]
    quantised = np.round(q / QUANTUM) * QUANTUM
    raw = None
    for settings, factor in ((FilterSettings(), None), (FilterSettings("butterworth"), 25),
                             (FilterSettings("savgol"), 15)):
        noise = (filtered_signals(dataset(quantised), settings)[2]
                 - filtered_signals(dataset(q), settings)[2])
        std = float(np.std(noise))
        if factor is None:
            raw = std
            assert 0.15 < raw < 0.19  # √6 · quantum/√12 / Tp²
        else:
            assert raw / std > factor, (settings.kind, raw / std)


def test_episodes_are_filtered_one_by_one():
    q = sine(1.0)[0]
    a, b = dataset(q[:400], t=T[:400]), dataset(q[400:] + 1.0, t=T[400:])  # a jump between them
    settings = FilterSettings("butterworth")
    both = filtered_signals([a, b], settings, "zoh")
    for i, part in enumerate(filtered_signals(a, settings, "zoh")):
        np.testing.assert_array_equal(both[i][:398], part)
    for i, part in enumerate(filtered_signals(b, settings, "zoh")):
        np.testing.assert_array_equal(both[i][398:], part)
    assert len(both[2]) == 996 and np.abs(both[2]).max() < 50  # no γ spike from the jump
    with pytest.raises(SettingsError, match="no episodes given"):
        filtered_signals([], settings)


def test_short_episode_and_multi_joint_torques():
    t = np.arange(12) * TP
    ds = Dataset(t, np.column_stack([np.sin(t), np.cos(t)]), np.ones((12, 2)))
    q, qd, gamma, tau = filtered_signals(ds, FilterSettings("butterworth"), "zoh")
    assert q.shape == qd.shape == gamma.shape == tau.shape == (10, 2)
    np.testing.assert_allclose(tau, 1.0, atol=1e-12)  # a constant passes unchanged
    np.testing.assert_allclose(gamma[:, 0], -np.sin(t[1:-1]), atol=1e-3)
