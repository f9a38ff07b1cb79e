"""Options whose value the others given would ignore are refused (exit 2, one line naming
the option and the fix, nothing written), as the options of the wrong model kind are."""

from __future__ import annotations

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ignored")
    robot = rd.robots.planar2()
    t = np.arange(300) * 0.01
    q = np.column_stack([0.8 * np.sin(1.3 * t), 0.5 * np.cos(2.1 * t)])
    data = rd.Dataset(t, q, robot.inverse_dynamics(q, np.gradient(q, 0.01, axis=0), np.zeros_like(q)))
    data.save(folder / "data.npz")
    rd.IIM(epochs=2, progress=False).fit(data).save(folder / "iim.npz")
    return folder


@pytest.mark.parametrize("argv, option", [
    (["evaluate", "--model", "{f}/iim.npz", "--data", "{f}/data.npz", "--controller", "smc-sat",
      "--json", "{f}/out.json"], "--controller"),
    (["evaluate", "--model", "{f}/iim.npz", "--data", "{f}/data.npz", "--controller", "smc-sat",
      "--computed-torque", "--json", "{f}/out.json"], "--controller"),
    (["evaluate", "--model", "{f}/iim.npz", "--data", "{f}/data.npz", "--joints", "j1,j2",
      "--json", "{f}/out.json"], "--joints"),
    (["train", "--model", "rigid-body", "--robot", "planar2", "--data", "{f}/data.npz", "--no-friction",
      "--coulomb-column", "window", "--out", "{f}/out.npz"], "--coulomb-column"),
    (["reproduce", "--no-beyond", "--beyond-seeds", "2", "--out", "{f}/out"], "--beyond-seeds"),
])
def test_an_option_that_would_do_nothing_is_refused(files, capsys, argv, option):
    code = main([a.format(f=files) for a in argv])
    out, err = capsys.readouterr()
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robodyn: error:") and option in lines[0] and "fix:" in lines[0]
    assert not list(files.glob("out*"))
