"""Logs without a time column: a mapping without ``t`` and the rows' period given instead
(``load_log(sample_period=)``, ``--sample-period``). Row k is at k·Tp; every other check of
a log stays as it is, and the two ways of giving time exclude each other, with a fix.

Units: t and the period in s, q in rad, τ in N·m.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.errors import SettingsError
from robodyn.logs import ColumnMapping, load_log, read_log
from test_logs import TP, signals, write_csv, write_parquet

MAPPING = "q=joint{i}_pos,tau=joint{i}_effort"


def _timeless_csv(path, n_samples: int = 200):
    t, q, tau = signals(n_samples)
    names = [f"joint{i}_pos" for i in (1, 2, 3)] + [f"joint{i}_effort" for i in (1, 2, 3)]
    write_csv(path, ",".join(names), [[*map(float, q[k]), *map(float, tau[k])] for k in range(len(t))])
    return t, q, tau


def test_a_mapping_may_leave_the_time_column_out():
    mapping = ColumnMapping.parse(MAPPING)
    assert mapping.t is None
    assert mapping.describe()["t"] is None and "t" not in mapping.describe()["units"]
    assert ColumnMapping.from_dict({"q": "a{i}", "tau": "b{i}"}).t is None
    with pytest.raises(SettingsError, match="a unit for t but no t column"):
        ColumnMapping.from_dict({"q": "a{i}", "tau": "b{i}", "units": {"t": "ms"}})


def test_rows_are_the_period_apart_and_the_values_are_the_files(tmp_path):
    path = tmp_path / "log.csv"
    t, q, tau = _timeless_csv(path)
    ds = load_log(path, mapping=MAPPING, sample_period=TP)[0]
    assert ds.Tp == pytest.approx(TP, rel=1e-12)
    np.testing.assert_allclose(ds.t, t, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ds.q, q)
    np.testing.assert_array_equal(ds.tau, tau)
    assert ds.meta["resampling"]["resampled"] is False
    assert ds.meta["sample_period"] == TP and ds.meta["mapping"]["t"] is None
    json.dumps(ds.meta)
    raw = read_log(path, mapping=MAPPING, sample_period=0.004)
    np.testing.assert_allclose(raw.t, np.arange(len(t)) * 0.004, rtol=0, atol=1e-12)


def test_a_parquet_log_without_time_reads_the_same(tmp_path):
    t, q, tau = signals()
    write_parquet(tmp_path / "log.parquet", t, q, tau)  # its time column is left unmapped
    ds = load_log(tmp_path / "log.parquet", mapping=MAPPING, sample_period=TP)[0]
    np.testing.assert_allclose(ds.t, t, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ds.q, q)


@pytest.mark.parametrize("mapping, period, needle", [
    (MAPPING, None, "the mapping names no time column"),
    ("t=time," + MAPPING, TP, "sample_period gives the rows' period too"),
    (MAPPING, 0.0, "is not a positive number of seconds"),
    (MAPPING, float("nan"), "is not a positive number of seconds"),
    (MAPPING, 1e300, "is not a positive number of seconds up to 60"),
])
def test_time_is_given_one_way_exactly(tmp_path, mapping, period, needle):
    path = tmp_path / "log.csv"
    _timeless_csv(path)
    with pytest.raises(SettingsError, match=needle) as info:
        load_log(path, mapping=mapping, sample_period=period)
    assert "\n" not in str(info.value) and "fix:" in str(info.value)


def test_the_command_line_takes_the_period(tmp_path, capsys):
    path = tmp_path / "log.csv"
    robot = rd.robots.planar2()
    t = np.arange(1500) * TP
    q = np.column_stack([0.8 * np.sin(1.3 * t), 0.6 * np.sin(2.1 * t + 0.5)])
    qd = np.gradient(q, TP, axis=0)
    tau = robot.inverse_dynamics(q, qd, np.gradient(qd, TP, axis=0))
    write_csv(path, "a1,a2,e1,e2", [[*map(float, q[k]), *map(float, tau[k])] for k in range(len(t))])
    out = tmp_path / "m.npz"
    args = ["train", "--model", "rigid-body", "--robot", "planar2", "--data", str(path),
            "--columns", "q=a{i},tau=e{i}", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--sample-period S" in err and err.count("\n") == 1 and not out.exists()
    assert main(args + ["--sample-period", str(TP)]) == 0, capsys.readouterr().err
    assert rd.load_model(out).Tp_ == pytest.approx(TP, rel=1e-12)
    assert main(args[:-2] + ["--sample-period", "-1", "--out", str(tmp_path / "x.npz")]) == 2
    assert not (tmp_path / "x.npz").exists()
