"""What real loggers write, mended on the way in (:mod:`robodyn.logs.repair`): rows that miss a
value are dropped, rows written out of time order are sorted, angles that wrap at ±π are
unwrapped. The oracle throughout is the clean log: a mended log must load as the clean log
with the same rows would, bit for bit where the mend is exact.

Units: t s, q rad, τ N·m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_cli_logs import fit_from_cli, planar_log, run  # noqa: F401 (fixture)
from test_logs import MAPPING, TP, robot_csv, signals, write_csv, write_parquet

from robodyn.errors import DataError
from robodyn.logs import LogWarning, check_plausibility, load_log, read_log
from robodyn.logs.repair import REORDER_ROWS, WRAP_TOLERANCE


def _rows(t, q, tau):
    return [[float(t[k]), *map(float, q[k]), *map(float, tau[k])] for k in range(len(t))]


def _header(n):
    joints = range(1, n + 1)
    return ",".join(["time", *(f"joint{i}_pos" for i in joints), *(f"joint{i}_effort" for i in joints)])


def _refused(path, rows, match):
    """Rows written as a CSV log of three joints at ``path``, whose reading is refused with ``match``."""
    write_csv(path, _header(3), rows)
    with pytest.raises(DataError, match=match):
        read_log(path, mapping=MAPPING)


def _load(path, **kwargs):
    return load_log(path, mapping=MAPPING, resample=TP, **kwargs)[0]


def test_missing_cells_drop_their_rows_as_if_they_were_never_logged(tmp_path):
    t, q, tau = signals()
    rows = _rows(t, q, tau)
    holes = {17: (2, ""), 60: (5, "NA"), 61: (4, "null"), 140: (1, "nan"), 150: (3, " N/A ")}
    for k, (j, text) in holes.items():
        rows[k][j] = text
    write_csv(tmp_path / "holes.csv", _header(3), rows)
    keep = np.setdiff1d(np.arange(len(t)), list(holes))
    robot_csv(tmp_path / "clean.csv", t[keep], q[keep], tau[keep], extra=False)
    with pytest.warns(LogWarning, match=r"5 rows \(2.5 %\) miss a value \(NaN, inf, an empty cell or a null\) in "
                                        "'joint1_pos', 'joint2_pos', 'joint3_pos' and 2 more: they were dropped"):
        mended = _load(tmp_path / "holes.csv")
    clean = _load(tmp_path / "clean.csv")
    np.testing.assert_array_equal(mended.t, clean.t)
    np.testing.assert_array_equal(mended.q, clean.q)
    np.testing.assert_array_equal(mended.tau, clean.tau)
    assert mended.N == len(t)  # the grid bridges the holes: one sample per 10 ms as logged


def test_a_text_cell_is_still_refused_with_its_line_and_column(tmp_path):
    t, q, tau = signals(30)
    rows = _rows(t, q, tau)
    rows[3][1], rows[9][4] = "", "n.a."
    _refused(tmp_path / "log.csv", rows, r"line 11, column 'joint1_effort': cannot read 'n.a.' as a number")


def test_a_semicolon_file_with_decimal_commas_reads_as_the_plain_one(tmp_path):
    """A European spreadsheet's export: ';' between cells, ',' as the decimal point."""
    t, q, tau = signals(40)
    rows = _rows(t, q, tau)
    rows[7][2] = ""  # and a missing cell, on the same slow path
    write_csv(tmp_path / "plain.csv", _header(3), rows)
    european = [_header(3).replace(",", ";")]
    european += [";".join(repr(v).replace(".", ",") if isinstance(v, float) else str(v) for v in row) for row in rows]
    (tmp_path / "comma.csv").write_text("\n".join(european) + "\n", encoding="utf-8")
    comma, plain = read_log(tmp_path / "comma.csv", mapping=MAPPING), read_log(tmp_path / "plain.csv", mapping=MAPPING)
    for a, b in ((comma.t, plain.t), (comma.q, plain.q), (comma.tau, plain.tau)):
        np.testing.assert_array_equal(a, b)
    assert "read ',' as the decimal point (the file is ';'-separated)" in comma.notes
    assert not any("decimal" in note for note in plain.notes)
    # a thousands separator is not a decimal comma: refused, named
    european[5] = european[5].replace(";", ";1.234,", 1)
    (tmp_path / "thousands.csv").write_text("\n".join(european) + "\n", encoding="utf-8")
    with pytest.raises(DataError, match=r"line 6, column 'joint1_pos': cannot read '1.234,"):
        read_log(tmp_path / "thousands.csv", mapping=MAPPING)
    # in a ','-separated file a comma splits cells, as ever: a quoted '1,5' is refused
    rows[3][1] = '"1,5"'
    _refused(tmp_path / "quoted.csv", rows, r"line 5, column 'joint1_pos': cannot read '1,5'")


def _dated(rows, stamp):
    """The rows with their time cell written by ``stamp(seconds)``."""
    return [[stamp(row[0]), *row[1:]] for row in rows]


def test_date_time_stamps_read_as_seconds(tmp_path):
    """pandas writes a datetime index as '2024-05-01 12:00:00.123456': read to the µs, in s."""
    from datetime import datetime, timedelta, timezone

    t, q, tau = signals(60)
    t = t + 0.0004 * np.sin(np.arange(60))  # jittered stamps, µs and below
    rows = _rows(t, q, tau)
    start = datetime(2024, 5, 1, 12, 0, 0)

    def naive(seconds):
        return (start + timedelta(seconds=seconds)).isoformat(sep=" ", timespec="microseconds")

    write_csv(tmp_path / "dates.csv", _header(3), _dated(rows, naive))
    # one zone written two ways on alternate rows ('Z' and its offset +02:00 two hours on): the same instants
    zoned = [[(start + timedelta(seconds=r[0], hours=2 * (k % 2))).isoformat(timespec="microseconds")
              + ("+02:00" if k % 2 else "Z"), *r[1:]] for k, r in enumerate(rows)]
    write_csv(tmp_path / "zoned.csv", _header(3), zoned)
    write_csv(tmp_path / "plain.csv", _header(3), rows)
    plain = read_log(tmp_path / "plain.csv", mapping=MAPPING)
    for name, mapping in (("dates.csv", MAPPING), ("zoned.csv", MAPPING.replace("t=time", "t=time:ms"))):
        dated = read_log(tmp_path / name, mapping=mapping)
        np.testing.assert_allclose(dated.t, plain.t, rtol=0, atol=1e-6)  # the file holds µs
        np.testing.assert_array_equal(dated.q, plain.q)
        np.testing.assert_array_equal(dated.tau, plain.tau)
        assert any("holds date-times: read in s (UTC where no zone is given), the mapping's t unit not used"
                   in note for note in dated.notes)
    assert dated.t0 == pytest.approx(datetime(2024, 5, 1, 12, tzinfo=timezone.utc).timestamp() + t[0], abs=1e-6)
    assert not any("date-times" in note for note in plain.notes)
    mixed = _dated(rows, naive)
    mixed[10][0] = repr(float(t[10]))
    _refused(tmp_path / "mixed.csv", mixed, "the time column 'time' holds both numbers and date-times")
    broken = _dated(rows, naive)
    broken[20][2] = "n.a."
    _refused(tmp_path / "broken.csv", broken, r"line 22, column 'joint2_pos': cannot read 'n.a.'")


def test_a_column_without_any_value_is_refused_with_the_fix(tmp_path):
    t, q, tau = signals(40)
    rows = _rows(t, q, tau)
    for row in rows:
        row[6] = ""  # joint 3's effort is not recorded
    write_csv(tmp_path / "log.csv", _header(3), rows)
    with pytest.raises(DataError, match=r"column\(s\) 'joint3_effort' hold no value in any row \(NaN, inf or empty "
                                        r"throughout\); fix: those joints' efforts are not recorded: name the joints "
                                        "whose effort is, --effort-joints"):
        read_log(tmp_path / "log.csv", mapping=MAPPING)
    raw = read_log(tmp_path / "log.csv", mapping=MAPPING, effort_joints=["1", "2"])
    assert raw.notes == [] and raw.effort == (0, 1) and np.all(raw.tau[:, 2] == 0.0)
    np.testing.assert_array_equal(raw.tau[:, :2], tau[:, :2])
    for row in rows:
        row[6], row[1] = 1.0, "nan"
    write_csv(tmp_path / "log.csv", _header(3), rows)
    with pytest.raises(DataError, match="'joint1_pos' hold no value in any row .* fix: map another column"):
        read_log(tmp_path / "log.csv", mapping=MAPPING)


def test_a_first_row_without_a_stamp_is_dropped_and_time_counts_from_the_next(tmp_path):
    t, q, tau = signals(50)
    rows = _rows(t + 1000.0, q, tau)
    rows[0][0] = ""
    write_csv(tmp_path / "log.csv", _header(3), rows)
    raw = read_log(tmp_path / "log.csv", mapping=MAPPING)
    assert raw.t0 == pytest.approx(1000.0 + TP, abs=1e-12) and raw.t[0] == 0.0
    np.testing.assert_allclose(raw.t, t[1:] - TP, atol=1e-9)
    np.testing.assert_array_equal(raw.q, q[1:])


def test_parquet_nulls_and_nan_drop_their_rows(tmp_path):
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    t, q, tau = signals(60, 1)
    values = [float(v) for v in q[:, 0]]
    values[20] = None
    tau = tau.copy()
    tau[33, 0] = np.inf
    pq.write_table(pa.table({"time": pa.array(t), "p": pa.array(values), "e": pa.array(tau[:, 0])}),
                   tmp_path / "log.parquet")
    keep = np.setdiff1d(np.arange(60), [20, 33])
    write_parquet(tmp_path / "clean.parquet", t[keep], q[keep], tau[keep])
    with pytest.warns(LogWarning, match=r"2 rows \(3.3 %\) miss a value .* in 'p', 'e'"):
        mended = load_log(tmp_path / "log.parquet", mapping="t=time,q=p,tau=e", resample=TP)[0]
    clean = load_log(tmp_path / "clean.parquet", mapping="t=time,q=joint{i}_pos,tau=joint{i}_effort",
                     resample=TP)[0]
    np.testing.assert_array_equal(mended.q, clean.q)
    np.testing.assert_array_equal(mended.tau, clean.tau)


def test_rows_written_out_of_order_are_sorted(tmp_path):
    t, q, tau = signals()
    order = np.arange(len(t))
    for k in (10, 57, 120):
        order[[k, k + 1]] = order[[k + 1, k]]  # a message written one step late
    order[[150, 152]] = order[[152, 150]]  # two steps late
    order[[180, 181]] = order[[181, 180]]
    stamps = t.copy()
    stamps[181:] += 0.5  # a gap after row 180: the row written late across it steps back 0.51 s
    robot_csv(tmp_path / "late.csv", stamps[order], q[order], tau[order], extra=False)
    robot_csv(tmp_path / "clean.csv", stamps, q, tau, extra=False)
    with pytest.warns(LogWarning, match=r"6 rows were out of time order \(the stamps go back by 510 ms at most, "
                                        "messages written late\\): the rows were sorted by their stamps"):
        mended = load_log(tmp_path / "late.csv", mapping=MAPPING)[0]
    clean = load_log(tmp_path / "clean.csv", mapping=MAPPING)[0]
    np.testing.assert_array_equal(mended.q, clean.q)
    np.testing.assert_array_equal(mended.tau, clean.tau)
    assert mended.meta["resampling"]["resampled"] is False  # sorted, the stamps are uniform again


def test_a_clock_reset_is_refused_not_sorted(tmp_path):
    t, q, tau = signals()
    back = t.copy()
    back[100:] -= back[100]  # a second recording that restarts at 0 s
    robot_csv(tmp_path / "reset.csv", back, q, tau, extra=False)
    with pytest.raises(DataError, match=r"time goes back at sample 100 .* a clock that was reset; fix: split the log"):
        load_log(tmp_path / "reset.csv", mapping=MAPPING)
    late = t.copy()
    late[50] = t[50] + (REORDER_ROWS + 1.5) * TP  # its place in time order is 11 rows on: not a row written late
    robot_csv(tmp_path / "far.csv", late, q, tau, extra=False)
    with pytest.raises(DataError, match="time goes back at sample 51"):
        load_log(tmp_path / "far.csv", mapping=MAPPING)
    late[50] = t[50] + (REORDER_ROWS + 0.5) * TP  # 10 rows on: sorted
    robot_csv(tmp_path / "near.csv", late, q, tau, extra=False)
    with pytest.warns(LogWarning, match="1 row was out of time order"):
        load_log(tmp_path / "near.csv", mapping=MAPPING, resample=TP)  # sorted, the row is off the grid


def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def test_an_angle_that_wraps_at_pi_is_unwrapped(tmp_path):
    t, q, tau = signals(300)
    q = q.copy()
    q[:, 1] = 2.8 + 1.2 * np.sin(2.0 * t)  # crosses +π and comes back: two wraps in 3 s
    wrapped = q.copy()
    wrapped[:, 1] = _wrap(q[:, 1])
    robot_csv(tmp_path / "wrapped.csv", t, wrapped, tau, extra=False)
    raw = read_log(tmp_path / "wrapped.csv", mapping=MAPPING)
    assert raw.notes == ["joint(s) joint2_pos (2 times): q wraps at ±π in the log (a jump of a whole turn between "
                         "two samples): unwrapped"]
    np.testing.assert_allclose(raw.q, q, rtol=0, atol=1e-12)
    assert raw.q[:, [0, 2]].tobytes() == q[:, [0, 2]].tobytes()  # the other joints untouched


def test_a_jump_that_is_not_a_whole_turn_is_left_and_warned(tmp_path):
    t, q, tau = signals(100)
    q = q.copy()
    q[60:, 0] += 2.0 * math.pi - 1.5 * WRAP_TOLERANCE  # a glitch, not a wrap
    robot_csv(tmp_path / "glitch.csv", t, q, tau, extra=False)
    with pytest.warns(LogWarning, match=r"joint joint1_pos: q jumps by more than π between samples 59 and 60 "
                                        r"\(1 time\); not by a whole turn: check the joint's column"):
        raw = read_log(tmp_path / "glitch.csv", mapping=MAPPING)
        load_log(tmp_path / "glitch.csv", mapping=MAPPING)
    np.testing.assert_array_equal(raw.q, q)
    assert not any("wraps" in note for note in raw.notes)


def test_the_command_line_trains_on_a_mended_log_as_on_the_clean_one(planar_log, tmp_path, capsys):
    data = planar_log
    q = data.q.copy()
    q[:, 0] = np.mod(q[:, 0], 2.0 * math.pi)  # a driver that reports [0, 2π): joint 1 crosses 0
    assert np.abs(np.diff(q[:, 0])).max() > math.pi
    rows = _rows(data.t, q, data.tau)
    rows[200][3] = ""
    write_csv(tmp_path / "real.csv", _header(2), rows)
    mended, _, err = fit_from_cli(capsys, tmp_path, ["--data", tmp_path / "real.csv", "--columns", MAPPING])
    assert "1 row (0.1 %) miss a value" in err and "joint(s) joint1_pos (" in err and "unwrapped" in err
    keep = np.arange(data.N) != 200
    robot_csv(tmp_path / "clean.csv", data.t[keep], data.q[keep], data.tau[keep], extra=False)
    clean, _, err = fit_from_cli(capsys, tmp_path, ["--data", tmp_path / "clean.csv", "--columns", MAPPING])
    assert "miss a value" not in err and "wraps" not in err
    # the same rows, q the same to rounding (q mod 2π, unwrapped, is q to 1e-15): the same fit
    np.testing.assert_allclose(mended.base_parameters_, clean.base_parameters_, rtol=1e-9,
                               atol=1e-9 * np.abs(clean.base_parameters_).max())


def test_the_plausibility_check_on_arrays_names_a_wrap_as_such():
    t, q, _ = signals(100)
    q = q.copy()
    q[:, 2] = _wrap(q[:, 2] + 2.9)  # it crosses π: a whole turn, what load_log unwraps before the check
    said = check_plausibility(q, names=["a", "b", "c"], source="x")
    assert any("joint c: q jumps by more than π" in s and "it wraps at ±π: unwrap it" in s for s in said), said
