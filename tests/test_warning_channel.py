"""One channel for warnings: every warning a user should see is one ``robodyn: warning:``
line on stderr, robodyn's own said once per message, none swallowed on the way."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli.warning_lines import warning_channel
from robodyn.models.rigid_body import RankDeficientWarning


def _poorly_excited(robot) -> rd.Dataset:
    t = np.arange(600) * 0.01
    q = np.column_stack([0.8 * np.sin(1.3 * t), np.full_like(t, 0.4)])  # joint 2 never moves
    return rd.Dataset(t, q, robot.inverse_dynamics(q, np.gradient(q, 0.01, axis=0), np.zeros_like(q)))


def test_a_rank_deficient_fit_is_one_warning_line_without_a_source_path(tmp_path):
    _poorly_excited(rd.robots.planar2()).save(tmp_path / "poor.npz")
    done = subprocess.run([sys.executable, "-m", "robodyn", "train", "--model", "rigid-body", "--robot", "planar2",
                           "--data", "poor.npz", "--out", "model.npz"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)  # a bound on a hang only: the fit takes about a second
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert all(line.startswith("robodyn: warning: ") for line in lines), lines
    assert len([line for line in lines if "excite only 8 of the 11 base parameters" in line]) == 1, lines
    assert ".py" not in done.stderr and "RankDeficientWarning" not in done.stderr


def test_the_channel_says_robodyn_warnings_once_and_names_a_library_warning(capsys):
    with warning_channel():
        for _ in range(3):
            warnings.warn("the data excite only 2 of 3\n base parameters", RankDeficientWarning)
        warnings.warn("the data excite only 2 of 3 base parameters", RankDeficientWarning)  # another line
        warnings.warn("a library's note", UserWarning)
    err = capsys.readouterr().err.splitlines()
    assert err == ["robodyn: warning: the data excite only 2 of 3 base parameters",
                   "robodyn: warning: a library's note (UserWarning)"]
    assert warnings.showwarning is not None and "robodyn" not in getattr(warnings.showwarning, "__module__", "")


class _Warning:
    """A fitted model whose torque prediction warns (as a user's own model class may)."""

    def __init__(self, model):
        self._model = model

    def __getattr__(self, name):
        return getattr(self._model, name)

    def predict_torque(self, dataset):
        warnings.warn("the torque model is extrapolating", RankDeficientWarning)
        return self._model.predict_torque(dataset)


def test_a_warning_raised_inside_a_protocol_reaches_the_caller():
    robot = rd.robots.planar2()
    t = np.arange(400) * 0.01
    q = np.column_stack([0.8 * np.sin(1.3 * t), 0.5 * np.cos(2.1 * t)])
    data = rd.Dataset(t, q, robot.inverse_dynamics(q, np.gradient(q, 0.01, axis=0), np.zeros_like(q)))
    model = _Warning(rd.RigidBody(robot=robot).fit(data))
    with pytest.warns(RankDeficientWarning, match="extrapolating"):  # evaluate's torque protocol used to swallow it
        scores = rd.evaluate(model, data, free_run=False, inertia=False)
    assert len(scores["torque_rel_rms_pct"]) == 2
