"""The recorded effort's delay behind the motion (robodyn.models.rigid_body_delay).

The plant is the two-link URDF arm of test_consistent, its data exact for the paper's
discretisation: a log whose elbow effort is the torque of three samples before is fitted as
exactly as the undelayed one once the delay is identified, and the delay is found.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd
from robodyn.errors import SettingsError
from robodyn.models.rigid_body import RigidBody
from robodyn.models.rigid_body_delay import (advanced, candidate_lags, check_effort_delay, delayed, lag_rss,
                                             select_lags)
from test_consistent import PAPER, arm, exact_data  # noqa: F401  (arm: the fixture)

LAG = 3  # samples: 30 ms at the data's Tp = 0.01 s
PLAIN = {"consistent": False, **PAPER}  # least squares: exact on exact data


def lagged_log(data: rd.Dataset, lags: tuple[int, ...]) -> rd.Dataset:
    """``data`` as a logger records it whose joint j's effort lags the motion by lags[j] samples."""
    return rd.Dataset(data.t, data.q, delayed(data.tau, np.array(lags)))


# -- the closed forms -----------------------------------------------------------------------------
def test_selected_factors_have_the_gram_matrix_of_the_lags_own_columns_and_the_rss_is_exact():
    rng = np.random.default_rng(3)
    n, rows, r, lags = 2, 60, 4, 3
    A = rng.normal(size=(n, rows, r + lags))
    R = np.linalg.qr(A, mode="r")
    choice = np.array([2, 0])
    S = select_lags(R, r, choice)
    for j in range(n):
        own = A[j][:, list(range(r)) + [r + choice[j]]]
        np.testing.assert_allclose(S[j].T @ S[j], own.T @ own, rtol=1e-12, atol=1e-12 * np.abs(own).max() ** 2)
    pi = rng.normal(size=r)
    direct = np.array([[np.sum((A[j][:, :r] @ pi - A[j][:, r + i]) ** 2) for i in range(lags)] for j in range(n)])
    np.testing.assert_allclose(lag_rss(R, r, pi), direct, rtol=1e-11)


def test_delay_and_advance_undo_each_other_inside_and_hold_the_ends():
    tau = np.arange(20.0).reshape(10, 2)
    lags = np.array([0, 3])
    late = delayed(tau, lags)
    np.testing.assert_array_equal(late[:, 0], tau[:, 0])
    np.testing.assert_array_equal(late[3:, 1], tau[:-3, 1])
    np.testing.assert_array_equal(late[:3, 1], tau[0, 1])  # before the first sample: the first
    np.testing.assert_array_equal(advanced(late, lags)[:-3], tau[:-3])
    np.testing.assert_array_equal(advanced(tau, lags)[-3:, 1], tau[-1, 1])


def test_the_candidates_step_so_a_dense_grid_keeps_at_most_21_and_given_delays_round_to_samples():
    lags, chosen = candidate_lags("auto", 0.001, 7)
    assert chosen is None and lags[0] == 0 and lags[-1] == 80 and len(lags) == 21 and np.all(np.diff(lags) == 4)
    lags, chosen = candidate_lags("auto", 0.01, 7)
    np.testing.assert_array_equal(lags, np.arange(9))
    lags, chosen = candidate_lags((0.0, 0.031), 0.01, 2)
    np.testing.assert_array_equal(lags[chosen], [0, 3])
    with pytest.raises(SettingsError, match="3 delays for 2 joints"):
        candidate_lags((0.0, 0.01, 0.02), 0.01, 2)


@pytest.mark.parametrize("bad", ["sometimes", (-0.01,), (True,), (float("nan"),), (), 0.02])
def test_an_unusable_delay_setting_is_refused_naming_the_fix(bad):
    with pytest.raises(SettingsError, match="effort_delay must be 'none', 'auto' or delays"):
        check_effort_delay(bad)


# -- the fit ----------------------------------------------------------------------------------------
def test_a_delayed_effort_is_found_and_fitted_as_exactly_as_the_undelayed_one(arm):  # noqa: F811
    data = exact_data(arm)
    log = lagged_log(data, (0, LAG))
    reference = RigidBody(robot=arm, **PLAIN).fit(data)
    found = RigidBody(robot=arm, effort_delay="auto", **PLAIN).fit(log)
    np.testing.assert_allclose(found.effort_delay_, [0.0, LAG * data.Tp], atol=1e-12)
    scale = np.abs(reference.base_parameters_).max()
    np.testing.assert_allclose(found.base_parameters_, reference.base_parameters_, atol=1e-8 * scale)
    # the model's effort, delayed as the log records it, is the log's past the held first samples
    tau_hat, tau = found.predict_torque(log), found.torque_input(log)
    np.testing.assert_allclose(tau_hat[LAG:], tau[LAG:], atol=1e-8 * np.abs(tau).max())
    # a fit that ignores the delay misses the elbow by far more than rounding
    ignored = RigidBody(robot=arm, **PLAIN).fit(log)
    miss = np.linalg.norm(ignored.predict_torque(log) - tau, axis=0) / np.linalg.norm(tau, axis=0)
    assert miss[1] > 1e-3
    # chunks of 137 rows (the lag columns formed in each, on the τ that runs on past its end): the same
    chunked = RigidBody(robot=arm, effort_delay="auto", chunk_size=137, **PLAIN).fit(log)
    np.testing.assert_array_equal(chunked.effort_delay_, found.effort_delay_)
    np.testing.assert_allclose(chunked.base_parameters_, found.base_parameters_, rtol=1e-9, atol=1e-12 * scale)
    # given, the same delays give the same model; the one-step prediction reads the efforts advanced
    given = RigidBody(robot=arm, effort_delay=(0.0, LAG * data.Tp), **PLAIN).fit(log)
    np.testing.assert_allclose(given.base_parameters_, found.base_parameters_, atol=1e-10 * scale)
    inside = slice(0, data.N - 2 - LAG)
    np.testing.assert_allclose(found.predict(log)[inside], reference.predict(data)[inside], atol=1e-9)


def test_undelayed_data_get_no_delay_and_none_changes_nothing(arm):  # noqa: F811
    data = exact_data(arm)
    auto = RigidBody(robot=arm, effort_delay="auto", **PLAIN).fit(data)
    np.testing.assert_array_equal(auto.effort_delay_, [0.0, 0.0])
    plain, none = RigidBody(robot=arm, **PLAIN).fit(data), RigidBody(robot=arm, effort_delay="none", **PLAIN).fit(data)
    np.testing.assert_array_equal(plain.base_parameters_, none.base_parameters_)  # the default: bit for bit


def test_the_delay_is_kept_in_the_model_file_and_older_files_load_with_none(arm):  # noqa: F811
    data, folder = exact_data(arm), Path(arm.path).parent  # model files beside their URDF
    model = RigidBody(robot=arm, effort_delay="auto", **PLAIN).fit(lagged_log(data, (0, LAG)))
    model.save(folder / "delay.npz")
    again = rd.load_model(folder / "delay.npz")
    np.testing.assert_array_equal(again.effort_delay_, model.effort_delay_)
    np.testing.assert_allclose(again.predict_torque(data), model.predict_torque(data), rtol=1e-12, atol=1e-12)
    undelayed = RigidBody(robot=arm, **PLAIN).fit(data)
    undelayed.save(folder / "undelayed.npz")
    with np.load(folder / "undelayed.npz") as z:
        assert "effort_delay" not in z.files  # a model without a delay writes the file it always wrote
    np.testing.assert_array_equal(rd.load_model(folder / "undelayed.npz").effort_delay_, [0.0, 0.0])


def test_the_command_line_refuses_a_negative_delay_with_status_2(tmp_path):
    out = subprocess.run([sys.executable, "-m", "robodyn", "train", "--model", "rigid-body", "--robot", "planar2",
                          "--data", str(tmp_path / "none.csv"), "--effort-delay", "-0.01", "--out",
                          str(tmp_path / "m.npz")], capture_output=True, text=True)
    assert out.returncode == 2 and "--effort-delay" in out.stderr and "from 0 to 1" in out.stderr
    assert not (tmp_path / "m.npz").exists()


@pytest.mark.parametrize("setting", [{"effort_delay": "auto"}, {"acceleration": "auto"}])
def test_a_hybrid_model_refuses_the_rigid_body_settings_its_own_gamma_does_not_follow(setting):
    from robodyn.models.hybrid import Hybrid

    with pytest.raises(SettingsError, match="hybrid's rigid-body part takes effort_delay='none'"):
        Hybrid(rigid_body=RigidBody(robot="planar2", **setting))._validate_params()
