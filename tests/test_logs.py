"""Tests of robodyn.logs: column mappings, the CSV, Parquet and ROS 2 bag readers, load_log,
plausibility warnings and splits — on files the tests write with the real libraries.

Units: t in s (ms, ns where a log says so), q in rad (deg where a log says so), τ in N·m.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from robodyn.data import Dataset
from robodyn.errors import DataError, SettingsError
from robodyn.logs import ColumnMapping, LogWarning, check_plausibility, load_log, read_log, split
from robodyn.logs.mapping import DEFAULT_MAPPING

TP = 0.01
N = 200
JOINTS = 3


def signals(n_samples: int = N, n: int = JOINTS, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) * TP
    q = 0.5 * np.sin(np.outer(t, 1.0 + np.arange(n))) + 0.1 * np.arange(n)
    tau = rng.normal(0.0, 2.0, (n_samples, n))
    return t, q, tau


def write_csv(path, header, rows, *, comments=()):
    with open(path, "w", encoding="utf-8") as f:
        for line in comments:
            f.write(line + "\n")
        f.write(header + "\n")
        for row in rows:
            f.write(",".join(f"{v!r}" if isinstance(v, float) else str(v) for v in row) + "\n")


def robot_csv(path, t=None, q=None, tau=None, *, t_scale=1.0, q_scale=1.0, names=None, extra=True):
    """A log as a robot's logger writes it: time,joint{i}_pos,...,joint{i}_effort,mode."""
    if t is None:
        t, q, tau = signals()
    n = q.shape[1]
    names = names or (["time"] + [f"joint{i}_pos" for i in range(1, n + 1)]
                      + [f"joint{i}_effort" for i in range(1, n + 1)])
    rows = [[float(t[k] * t_scale), *map(float, q[k] * q_scale), *map(float, tau[k])]
            + (["auto"] if extra else []) for k in range(len(t))]
    write_csv(path, ",".join(names + (["mode"] if extra else [])), rows)
    return t, q, tau


MAPPING = "t=time,q=joint{i}_pos,tau=joint{i}_effort"


# ------------------------------------------------------------------------------ mapping


def test_mapping_text_form_with_units_lists_and_n():
    m = ColumnMapping.parse("t=time:ms, q=joint{i}_pos:deg, tau=a|b|c:mN.m, n=3")
    assert m.t == "time" and m.q == "joint{i}_pos" and m.tau == ("a", "b", "c") and m.n == 3
    assert m.factor("t") == 1e-3 and m.factor("q") == pytest.approx(math.pi / 180) and m.factor("tau") == 1e-3
    names = ["time", "a", "joint2_pos", "b", "joint1_pos", "c", "joint3_pos", "joint4_pos"]
    cols = m.resolve(names, source="log.csv")
    assert cols.t == 0 and cols.q == (4, 2, 6) and cols.tau == (1, 3, 5)  # n=3 ignores joint4_pos
    assert ColumnMapping.parse(MAPPING).describe() == {
        "t": "time", "q": "joint{i}_pos", "tau": "joint{i}_effort",
        "units": {"t": "s", "q": "rad", "tau": "N.m"}}


def test_mapping_zero_based_placeholder_and_default():
    cols = ColumnMapping.parse("t=t,q=pos_{i0},tau=eff_{i0}").resolve(
        ["t", "pos_0", "pos_1", "eff_0", "eff_1"], source="x")
    assert cols.q == (1, 2) and cols.tau == (3, 4)
    assert DEFAULT_MAPPING.resolve(["t", "q1", "q2", "tau1", "tau2"], source="x").n == 2


@pytest.mark.parametrize("text, needle", [
    ("t=time,q=joint{i}_pos", "no tau= entry"),
    ("t=time,q=joint{i}_pos,tau=e{i},speed=v{i}", "unknown role 'speed'"),
    ("t=time:hours,q=a,tau=b", "unknown unit 'hours' for t"),
    ("t=time,q=joint{i}_{i}pos,tau=b", "more than one placeholder"),
    ("t=time,t=stamp,q=a,tau=b", "'t' is given twice"),
    ("t=time,q=a,tau=b,n=x", "n = 'x' is not a whole number"),
])
def test_mapping_text_errors_are_one_line(text, needle):
    with pytest.raises(SettingsError, match=needle) as info:
        ColumnMapping.parse(text)
    assert "\n" not in str(info.value) and "fix:" in str(info.value)


def test_mapping_from_json_file_and_unknown_key(tmp_path):
    path = tmp_path / "mapping.json"
    path.write_text(json.dumps({"t": "time: ms", "q": ["a:1", "b|2"], "tau": "e{i}",
                                "units": {"t": "ms"}}))
    m = ColumnMapping.from_file(path)
    assert m.t == "time: ms" and m.q == ("a:1", "b|2") and m.unit("t") == "ms"  # names are literal
    path.write_text(json.dumps({"t": "time", "q": "a", "tau": "b", "unit": {"q": "deg"}}))
    with pytest.raises(SettingsError, match="unknown key 'unit'"):
        ColumnMapping.from_file(path)


def test_resolve_unknown_column_lists_found_columns_safely():
    names = [f"c{k}" for k in range(500)] + ["x" * 5000 + "\n\x1b[31m"]
    with pytest.raises(DataError) as info:
        ColumnMapping.parse("t=time,q=c{i},tau=d{i}").resolve(names, source="log.csv")
    message = str(info.value)
    assert message.startswith("log.csv: the mapping's t column 'time' is not in the log")
    assert "'c0', 'c1'" in message and "(501 in all)" in message and len(message) < 1000
    with pytest.raises(DataError, match=r"tau='d\{i\}' matches no column"):
        ColumnMapping.parse("t=c0,q=c{i},tau=d{i}").resolve(names[:20], source="log.csv")


def test_resolve_names_a_gap_in_the_joints():
    names = ["time", "joint1_pos", "joint2_pos", "joint4_pos", "e1", "e2", "e3", "e4"]
    with pytest.raises(DataError, match="no column 'joint3_pos' for joint 3 .*found: 'joint1_pos', "
                                        "'joint2_pos', 'joint4_pos'"):
        ColumnMapping.parse("t=time,q=joint{i}_pos,tau=e{i}").resolve(names, source="log.csv")


def test_resolve_refuses_n_mismatch_duplicates_and_double_roles():
    with pytest.raises(DataError, match="3 q columns but 2 tau columns"):
        ColumnMapping.parse("t=t,q=q{i},tau=e{i}").resolve(["t", "q1", "q2", "q3", "e1", "e2"], source="x")
    with pytest.raises(DataError, match="'q1' appears twice in the header"):
        ColumnMapping.parse("t=t,q=q1,tau=e1").resolve(["t", "q1", "q1", "e1"], source="x")
    with pytest.raises(DataError, match="'q1' is mapped twice"):
        ColumnMapping.parse("t=t,q=q1,tau=q1").resolve(["t", "q1"], source="x")


# ---------------------------------------------------------------------------------- CSV


def test_csv_log_with_arbitrary_names_units_and_extra_columns(tmp_path):
    path = tmp_path / "robot.csv"
    t, q, tau = robot_csv(path, t_scale=1e3, q_scale=180 / math.pi)  # ms and degrees
    episodes = load_log(path, mapping="t=time:ms,q=joint{i}_pos:deg,tau=joint{i}_effort")
    assert len(episodes) == 1
    ds = episodes[0]
    np.testing.assert_allclose(ds.q, q, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(ds.tau, tau)
    np.testing.assert_allclose(ds.t, t, atol=1e-12)
    assert ds.meta["source"] == "robot.csv" and ds.meta["format"] == "csv"
    assert ds.meta["units"] == {"t": "ms", "q": "deg", "tau": "N.m"}
    assert ds.meta["columns"]["q"] == ["joint1_pos", "joint2_pos", "joint3_pos"]
    assert ds.meta["resampling"]["resampled"] is False and ds.meta["episode"] == 0
    json.dumps(ds.meta)  # the meta is JSON


def test_csv_degrees_option_equals_deg_unit_and_conflict_is_refused(tmp_path):
    path = tmp_path / "robot.csv"
    _, q, _ = robot_csv(path, q_scale=180 / math.pi)
    ds = load_log(path, mapping=MAPPING, degrees=True)[0]
    np.testing.assert_allclose(ds.q, q, atol=1e-14)
    with pytest.raises(SettingsError, match="degrees=True but the mapping says q is in rad"):
        load_log(path, mapping=MAPPING.replace("_pos", "_pos:rad"), degrees=True)


def test_robodyn_own_csv_reads_with_the_default_mapping(tmp_path):
    t, q, tau = signals()
    path = tmp_path / "own.csv"
    Dataset(t, q, tau, {"robot": "planar2"}).save(path)
    ds = load_log(path)[0]
    np.testing.assert_array_equal(ds.q, q)
    with pytest.raises(DataError, match="e.g. t=time,q=joint"):  # a foreign header: name the mapping
        robot_csv(tmp_path / "robot.csv")
        load_log(tmp_path / "robot.csv")


def test_csv_semicolons_quotes_comments_and_bom(tmp_path):
    path = tmp_path / "semi.csv"
    t, q, tau = signals(20, 1)
    lines = ["\ufeff# exported by logger 2.1", '"stamp";"pos";"eff"']
    lines += [f"{float(t[k])!r};{float(q[k, 0])!r};{float(tau[k, 0])!r}" for k in range(20)]
    lines.insert(5, "# a comment inside the rows")
    path.write_text("\r\n".join(lines) + "\r\n", encoding="utf-8")
    ds = load_log(path, mapping="t=stamp,q=pos,tau=eff")[0]
    np.testing.assert_array_equal(ds.q[:, 0], q[:, 0])


def test_csv_nan_bad_cell_and_short_row_are_named(tmp_path):
    path = tmp_path / "robot.csv"
    t, q, tau = signals(30)
    q = q.copy()
    q[7, 1] = np.nan
    robot_csv(path, t, q, tau)
    with pytest.warns(LogWarning, match=r"1 row \(3.3 %\) miss a value .* in 'joint2_pos': they were dropped"):
        ds = load_log(path, mapping=MAPPING, resample=TP)[0]
    np.testing.assert_allclose(ds.q[[6, 8]], q[[6, 8]], atol=1e-12)  # its neighbours as they were
    text = path.read_text().splitlines()
    text[4] = text[4].replace(text[4].split(",")[4], "oops", 1)
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(DataError, match="line 5, column 'joint1_effort': cannot read 'oops'"):
        load_log(path, mapping=MAPPING)
    text[4] = "0.04,1.0"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(DataError, match="line 5 has 2 cells"):
        load_log(path, mapping=MAPPING)


def test_csv_unmapped_columns_may_hold_anything(tmp_path):
    path = tmp_path / "robot.csv"
    t, q, tau = signals(10, 1)
    write_csv(path, "time,note,joint1_pos,joint1_effort",
              [[float(t[k]), "" if k % 2 else "x y", float(q[k, 0]), float(tau[k, 0])] for k in range(10)])
    assert load_log(path, mapping=MAPPING)[0].N == 10


@pytest.mark.parametrize("content, needle", [
    ("", "the file is empty"),
    ("# only a comment\n\n", "no header line"),
    ("time,joint1_pos,joint1_effort\n", "no data rows after the header"),
])
def test_csv_empty_files(tmp_path, content, needle):
    path = tmp_path / "empty.csv"
    path.write_text(content)
    with pytest.raises(DataError, match=needle):
        load_log(path, mapping=MAPPING)


def test_csv_huge_header_is_refused_before_the_rows(tmp_path):
    path = tmp_path / "huge.csv"
    with open(path, "w") as f:
        f.write("x" * (2 << 20) + "\n1\n")
    with pytest.raises(DataError, match="longer than 1048576 characters") as info:
        load_log(path, mapping=MAPPING)
    assert len(str(info.value)) < 300
    path.write_text(",".join(f"c{k}" for k in range(100_001)) + "\n")
    with pytest.raises(DataError, match="100001 columns, more than 100000"):
        load_log(path, mapping=MAPPING)


def test_unknown_type_missing_file_and_ros1(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        load_log(tmp_path / "nope.csv", mapping=MAPPING)
    (tmp_path / "log.txt").write_text("x")
    with pytest.raises(DataError, match="unknown log type '.txt'"):
        load_log(tmp_path / "log.txt")
    (tmp_path / "old.bag").write_bytes(b"#ROSBAG V2.0\n")
    with pytest.raises(SettingsError, match="ROS 1 bags are not read"):
        load_log(tmp_path / "old.bag")
    with pytest.raises(SettingsError, match="topic and joints apply to ROS 2 bags"):
        load_log(tmp_path / "log.txt", topic="/joint_states")


def test_jittery_log_is_refused_without_resample_and_loads_with_it(tmp_path):
    path = tmp_path / "robot.csv"
    t, q, tau = signals(400)
    jitter = np.random.default_rng(1).normal(0.0, 10e-6, len(t))
    jitter[0] = 0.0
    robot_csv(path, t + jitter, q, tau)
    with pytest.raises(DataError, match=r"not uniform: .* by up to \d+(\.\d+)? µs .*resample=0.01"):
        load_log(path, mapping=MAPPING)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing to warn about
        ds = load_log(path, mapping=MAPPING, resample=0.01)[0]
    info = ds.meta["resampling"]
    assert info["resampled"] is True and info["Tp"] == 0.01 and ds.Tp == pytest.approx(0.01)
    assert 7.0 < info["jitter_std_us"] < 20.0  # √2 × 10 µs, the steps' jitter
    np.testing.assert_array_equal(ds.tau, tau[: ds.N])  # held torques: jitter moves none
    assert ds.meta["t_offset"] == 0.0
    auto = load_log(path, mapping=MAPPING, resample="auto")[0]
    assert auto.meta["resampling"]["Tp"] == 0.01


def test_gap_splits_the_log_into_episodes(tmp_path):
    path = tmp_path / "robot.csv"
    t, q, tau = signals(300)
    keep = np.ones(len(t), bool)
    keep[100:110] = False  # a 0.1 s dropout
    robot_csv(path, t[keep], q[keep], tau[keep])
    episodes = load_log(path, mapping=MAPPING)
    assert [ds.N for ds in episodes] == [100, 190]
    assert [ds.meta["episode_name"] for ds in episodes] == ["robot.csv#0", "robot.csv#1"]
    assert episodes[1].t[0] == pytest.approx(1.1) and episodes[1].meta["resampling"]["gaps"] == 1
    assert len(load_log(path, mapping=MAPPING, max_gap=0.2, resample=0.01)) == 1  # bridged


def test_degrees_read_as_radians_warns(tmp_path):
    path = tmp_path / "robot.csv"
    robot_csv(path, q_scale=180 / math.pi * 4)  # ±115° logged in degrees, read as rad
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        episodes = load_log(path, mapping=MAPPING)
    said = [str(w.message) for w in caught if w.category is LogWarning]
    turns = [line for line in said if "q spans more than two turns" in line and "if the log is in degrees, "
             "pass degrees=True" in line]
    # one line for all joints, naming each (it was one line per joint); and a jump of more
    # than π between samples, on a fast joint
    assert len(turns) == 1 and all(f"joint{j}_pos" in turns[0] for j in range(1, JOINTS + 1))
    assert "joints joint1_pos, " in said[0] and episodes[0].meta["warnings"] == said


@pytest.mark.parametrize("t_scale, unit, named", [(1e3, "", "if t is in ms (a step of 10 ms), fix: give its unit "
                                                             "in the mapping, t=time:ms"),
                                                  (1e9, "", "if t is in ns (a step of 10 ms)"),
                                                  (1e6, ":ms", "if t is in us (a step of 10 ms), fix: give its unit "
                                                               "in the mapping, t=time:us")])
def test_time_in_another_unit_than_declared_warns_with_the_unit(tmp_path, t_scale, unit, named):
    path = tmp_path / "robot.csv"
    robot_csv(path, t_scale=t_scale)  # 100 Hz, stamped in ms or ns
    with pytest.warns(LogWarning, match="the median time step is .* slower than any robot's logger") as caught:
        load_log(path, mapping=MAPPING.replace("t=time", f"t=time{unit}"))
    assert any(named in str(w.message) for w in caught), [str(w.message) for w in caught]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # in its own unit: no warning
        ms = {1e3: ":ms", 1e9: ":ns", 1e6: ":us"}[t_scale]
        assert load_log(path, mapping=MAPPING.replace("t=time", f"t=time{ms}"))[0].Tp == pytest.approx(TP)


# ------------------------------------------------------------------------- plausibility


def test_plausibility_patterns():
    t = np.arange(500) * TP
    moving = np.column_stack([np.sin(t), 0.3 * np.cos(2 * t)])
    assert check_plausibility(moving, moving) == []
    assert "two turns" in check_plausibility(np.degrees(moving) * 10)[0]
    still = check_plausibility(np.column_stack([np.sin(t), 1e-4 * t]), source="log")
    assert len(still) == 1 and "joint q2: q moves over only" in still[0] and "q1" not in still[0]
    as_deg = check_plausibility(np.radians(moving), degrees=True)
    assert len(as_deg) == 1 and "drop degrees=True" in as_deg[0]
    wrapped = check_plausibility(np.column_stack([np.angle(np.exp(3j * t)), np.sin(t)]))
    assert "numpy.unwrap" in wrapped[0]
    limits = check_plausibility(np.degrees(moving) / 2, lower=[-1, -1], upper=[1, 1], revolute=[False, False])
    assert len(limits) == 2 and "beyond its limits" in limits[0] and "degrees" in limits[0]
    assert "τ is zero throughout" in check_plausibility(moving, np.zeros_like(moving))[0]


# ------------------------------------------------------------------------------- split


def test_split_by_time_and_by_episode():
    t, q, tau = signals(100)
    a = Dataset(t, q, tau, {"episode_name": "run#0"})
    b = Dataset(t[:50] + 5, q[:50], tau[:50], {"episode_name": "run#1"})
    train, val = split([a, b], val_fraction=0.2)
    assert [d.N for d in train] == [78, 38] and [d.N for d in val] == [20, 10]
    assert val[0].t[0] - train[0].t[-1] == pytest.approx(3 * TP)  # two samples left out
    assert train[0].meta["split"] == "train" and val[1].meta["split_range"] == [40, 50]
    train, val = split([a, b], val_episodes=["run#1"])
    assert [d.meta["episode_name"] for d in val] == ["run#1"] and len(train) == 1
    assert split([a, b], val_episodes=[-1])[1][0].N == 50
    with pytest.raises(SettingsError, match=r"no episode 'run#7' \(episodes: 'run#0', 'run#1'\)"):
        split([a, b], val_episodes=["run#7"])
    with pytest.raises(SettingsError, match="none is left to train on"):
        split([a, b], val_episodes=[0, 1])
    with pytest.raises(SettingsError, match="exactly one of"):
        split([a, b])
    with pytest.raises(SettingsError, match="too few"):
        split([a.slice(0, 8)], val_fraction=0.2)


# ------------------------------------------------------------------------------ Parquet


def write_parquet(path, t, q, tau, *, time_type="float"):
    pa = pytest.importorskip("pyarrow", reason="pyarrow is not installed (pip install 'robodyn[logs]')")
    import pyarrow.parquet as pq

    if time_type == "timestamp":
        time = pa.array(np.round(t * 1e9).astype(np.int64) + 1_700_000_000 * 10**9, pa.timestamp("ns"))
    else:
        time = pa.array(t)
    cols = {"time": time, "label": pa.array(["x"] * len(t))}
    cols |= {f"joint{i + 1}_pos": pa.array(q[:, i]) for i in range(q.shape[1])}
    cols |= {f"joint{i + 1}_effort": pa.array(tau[:, i]) for i in range(tau.shape[1])}
    pq.write_table(pa.table(cols), path)


def test_parquet_reads_only_mapped_columns_with_timestamps(tmp_path):
    t, q, tau = signals()
    path = tmp_path / "log.parquet"
    write_parquet(path, t, q, tau, time_type="timestamp")
    ds = load_log(path, mapping=MAPPING)[0]
    np.testing.assert_array_equal(ds.q, q)
    np.testing.assert_array_equal(ds.tau, tau)
    assert ds.meta["units"]["t"] == "timestamp[ns]" and ds.meta["t_offset"] == pytest.approx(1.7e9)
    assert ds.meta["format"] == "parquet"


def test_parquet_hostile_columns(tmp_path):
    pa = pytest.importorskip("pyarrow", reason="pyarrow is not installed (pip install 'robodyn[logs]')")
    import pyarrow.parquet as pq

    t, q, tau = signals(20, 1)
    path = tmp_path / "log.parquet"
    write_parquet(path, t, q, tau)
    with pytest.raises(DataError, match=r"matches no column \(columns found: 'time', 'label', "
                                        "'joint1_pos', 'joint1_effort'\\)"):
        load_log(path, mapping="t=time,q=pos{i},tau=joint{i}_effort")
    with pytest.raises(DataError, match="column 'label' has type 'string', not numbers"):
        load_log(path, mapping="t=time,q=label,tau=joint1_effort")
    nulls = pa.array([float(v) for v in q[:5, 0]] + [None] + [float(v) for v in q[6:, 0]])
    pq.write_table(pa.table({"time": pa.array(t), "p": nulls, "e": pa.array(tau[:, 0])}), path)
    with pytest.warns(LogWarning, match=r"1 row \(5 %\) miss a value .* in 'p'"):
        assert load_log(path, mapping="t=time,q=p,tau=e", resample=TP)[0].N == 20
    pq.write_table(pa.table({"time": pa.array([0.0, None] + list(t[2:])), "p": pa.array(q[:, 0]),
                             "e": pa.array(tau[:, 0])}), path)
    with pytest.raises(DataError, match="column 'time' has 1 null .* the first at row 1"):
        load_log(path, mapping="t=time,q=p,tau=e")
    path.write_bytes(b"PAR1 not really")
    with pytest.raises(DataError, match="not a readable Parquet file"):
        load_log(path, mapping=MAPPING)


# ------------------------------------------------------------------------------ ROS bags


def write_bag(path, t, q, tau, *, storage="sqlite3", names=None, topic="/joint_states",
              stamps=True, extra_topic=True, effort=True):
    pytest.importorskip("rosbags", reason="rosbags is not installed (pip install 'robodyn[logs]')")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    String = store.types["std_msgs/msg/String"]
    names = names or [f"joint_{c}" for c in "abcdefg"[: q.shape[1]]]
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    base = 1_700_000_000 * 10**9
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conn = writer.add_connection(topic, JointState.__msgtype__, typestore=store)
        other = writer.add_connection("/rosout_text", String.__msgtype__, typestore=store) if extra_topic else None
        for k in range(len(t)):
            ns = base + int(round(t[k] * 1e9))
            stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9) if stamps else Time(sec=0, nanosec=0)
            msg = JointState(header=Header(stamp=stamp, frame_id=""), name=list(names),
                             position=np.array(q[k]), velocity=np.zeros(0),
                             effort=np.array(tau[k]) if effort else np.zeros(0))
            writer.write(conn, ns + 300_000, store.serialize_cdr(msg, JointState.__msgtype__))
            if other is not None and k % 50 == 0:
                writer.write(other, ns, store.serialize_cdr(String(data="hi"), String.__msgtype__))
    return names


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_joints_by_name_in_any_order(tmp_path, storage):
    t, q, tau = signals()
    path = tmp_path / "bag"
    names = write_bag(path, t, q, tau, storage=storage)
    ds = load_log(path)[0]  # the only JointState topic; the first message's joint order
    np.testing.assert_array_equal(ds.q, q)
    np.testing.assert_array_equal(ds.tau, tau)
    assert ds.meta["topic"] == "/joint_states" and ds.meta["joints"] == names
    assert ds.meta["clock"] == "header.stamp" and ds.meta["format"] == "rosbag2"
    order = [names[2], names[0]]
    picked = load_log(path, topic="/joint_states", joints=order)[0]
    np.testing.assert_array_equal(picked.q, q[:, [2, 0]])
    storage_file = next(path.glob("*.db3" if storage == "sqlite3" else "*.mcap"))
    np.testing.assert_array_equal(load_log(storage_file)[0].tau, tau)  # the file alone


def test_a_ros2_bag_folder_named_like_a_ros1_bag_is_read_by_its_content(tmp_path):
    t, q, tau = signals()
    path = tmp_path / "x.bag"  # a ROS 2 bag folder (metadata.yaml inside) with a ROS 1 name
    write_bag(path, t, q, tau)
    assert (path / "metadata.yaml").is_file()
    ds = load_log(path)[0]
    np.testing.assert_array_equal(ds.q, q)
    assert ds.meta["format"] == "rosbag2"
    # a ROS 1 bag is known by its magic line whatever its name; a .bag file without it is no bag
    (tmp_path / "recorded.log").write_bytes(b"#ROSBAG V2.0\n" + bytes(64))
    with pytest.raises(SettingsError, match="ROS 1 bags are not read"):
        load_log(tmp_path / "recorded.log")
    (tmp_path / "notes.bag").write_text("not a bag\n")
    with pytest.raises(DataError, match="unknown log type '.bag'"):
        load_log(tmp_path / "notes.bag")


def test_bag_unknown_topic_and_missing_joints_are_listed(tmp_path):
    t, q, tau = signals(30)
    path = tmp_path / "bag"
    write_bag(path, t, q, tau)
    with pytest.raises(DataError, match=r"no topic '/joints' in the bag \(topics found: "
                                        r"'/joint_states' \('sensor_msgs/msg/JointState'\), "
                                        r"'/rosout_text' \('std_msgs/msg/String'\)\)"):
        load_log(path, topic="/joints")
    with pytest.raises(DataError, match="topic '/rosout_text' has type 'std_msgs/msg/String'"):
        load_log(path, topic="/rosout_text")
    with pytest.raises(DataError, match=r"missing 'elbow' \(asked: 'joint_a', 'elbow'; names found: "
                                        r"'joint_a', 'joint_b', 'joint_c'\)"):
        load_log(path, joints=["joint_a", "elbow"])
    with pytest.raises(SettingsError, match="a column mapping applies to CSV and Parquet"):
        load_log(path, mapping=MAPPING)


def test_bag_without_the_topic_and_without_effort(tmp_path):
    t, q, tau = signals(30)
    write_bag(tmp_path / "other", t, q, tau, topic="/arm/states")
    with pytest.raises(DataError, match="no topic '/joint_states'"):
        load_log(tmp_path / "other", topic="/joint_states")
    write_bag(tmp_path / "noeffort", t, q, tau, effort=False)
    with pytest.raises(DataError, match="carry no effort values"):
        load_log(tmp_path / "noeffort")
    (tmp_path / "notabag").mkdir()
    with pytest.raises(DataError, match="without metadata.yaml"):
        load_log(tmp_path / "notabag")


def test_bag_zero_stamps_fall_back_to_receive_time_and_say_so(tmp_path):
    t, q, tau = signals(50)
    write_bag(tmp_path / "bag", t, q, tau, stamps=False)
    with pytest.warns(LogWarning, match="50 of 50 messages have a zero header stamp: the bag's "
                                        "receive time is used"):
        ds = load_log(tmp_path / "bag")[0]
    assert ds.meta["clock"] == "receive time"
    np.testing.assert_allclose(ds.t, t, atol=1e-9)


def test_bag_mixed_joint_groups_skip_other_messages(tmp_path):
    """A gripper's JointState on the same topic: skipped and counted; the arm read fast."""
    t, q, tau = signals(60)
    path = tmp_path / "bag"
    pytest.importorskip("rosbags", reason="rosbags is not installed (pip install 'robodyn[logs]')")
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    JS, H, T = (store.types[k] for k in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                          "builtin_interfaces/msg/Time"))
    with Writer(path, version=9) as writer:
        conn = writer.add_connection("/joint_states", JS.__msgtype__, typestore=store)
        for k in range(len(t)):
            ns = 10**9 + int(round(t[k] * 1e9))
            arm = JS(header=H(stamp=T(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                     name=["j1", "j2", "j3"], position=q[k], velocity=np.zeros(0), effort=tau[k])
            grip = JS(header=H(stamp=T(sec=ns // 10**9, nanosec=ns % 10**9 + 1000), frame_id=""),
                      name=["finger"], position=np.ones(1), velocity=np.zeros(0), effort=np.ones(1))
            writer.write(conn, ns, store.serialize_cdr(grip if k == 0 else arm, JS.__msgtype__))
            if k:
                writer.write(conn, ns + 1, store.serialize_cdr(grip, JS.__msgtype__))
    with pytest.warns(LogWarning, match="60 messages on '/joint_states' lacked one of the joints"):
        ds = load_log(path, joints=["j1", "j2", "j3"])[0]
    np.testing.assert_array_equal(ds.q, q[1:])


def test_bag_with_nan_drops_the_message_or_names_the_joint(tmp_path):
    t, q, tau = signals(30)
    tau = tau.copy()
    tau[12, 2] = np.inf
    write_bag(tmp_path / "bag", t, q, tau)
    with pytest.warns(LogWarning, match=r"1 row \(3.3 %\) miss a value .* in 'joint_c.effort'"):
        ds = load_log(tmp_path / "bag", resample=TP)[0]
    np.testing.assert_array_equal(ds.tau[[11, 13]], tau[[11, 13]])
    tau[:, 1] = np.nan  # a driver that sends NaN for a joint without a torque sensor
    write_bag(tmp_path / "nan", t, q, tau)
    with pytest.raises(DataError, match=r"column\(s\) 'joint_b.effort' hold no value in any row .* fix: those "
                                        "joints' efforts are not recorded: name the joints whose effort is, "
                                        "--effort-joints"):
        load_log(tmp_path / "nan")
    with pytest.warns(LogWarning, match=r"1 row \(3.3 %\) miss a value .* in 'joint_c.effort'"):
        ds = load_log(tmp_path / "nan", effort_joints=["joint_a", "joint_c"], resample=TP)[0]
    assert list(ds.effort_joints) == [0, 2] and np.all(ds.tau[:, 1] == 0.0)


def test_bag_storage_link_outside_the_directory_is_refused(tmp_path):
    t, q, tau = signals(20)
    write_bag(tmp_path / "bag", t, q, tau)
    db = next((tmp_path / "bag").glob("*.db3"))
    outside = tmp_path / "elsewhere.db3"
    db.rename(outside)
    db.symlink_to(outside)
    with pytest.raises(DataError, match="links outside the bag directory"):
        load_log(tmp_path / "bag")


def test_damaged_bag_is_one_line(tmp_path):
    t, q, tau = signals(20)
    write_bag(tmp_path / "bag", t, q, tau)
    db = next((tmp_path / "bag").glob("*.db3"))
    db.write_bytes(b"SQLite format 3\x00" + b"\xff" * 100)
    with pytest.raises(DataError, match="not a readable ROS 2 bag") as info:
        load_log(tmp_path / "bag")
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("frame_id, names, velocity", [
    ("", ["a", "bb", "ccc"], 3), ("base_link", ["shoulder_pan_joint", "elbow"], 0),
    ("xyz", ["j"], 1), ("frame7", ["j1", "j2", "j3", "j4", "j5", "j6", "j7"], 7)])
def test_jointstate_fast_path_matches_rosbags(frame_id, names, velocity):
    pytest.importorskip("rosbags", reason="rosbags is not installed (pip install 'robodyn[logs]')")
    from rosbags.typesys import Stores, get_typestore

    from robodyn.logs.jointstate_cdr import parse_layout

    store = get_typestore(Stores.ROS2_HUMBLE)
    JS, H, T = (store.types[k] for k in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                          "builtin_interfaces/msg/Time"))
    rng = np.random.default_rng(len(names))
    raws, expected = [], []
    for k in range(5):
        msg = JS(header=H(stamp=T(sec=1_700_000_000 + k, nanosec=123_456_789 - k), frame_id=frame_id),
                 name=names, position=rng.normal(size=len(names)), velocity=rng.normal(size=velocity),
                 effort=rng.normal(size=len(names)))
        raws.append(bytes(store.serialize_cdr(msg, JS.__msgtype__)))
        expected.append(msg)
    layout = parse_layout(raws[0])
    assert layout is not None and list(layout.names) == names
    stamp, pos, eff, ok = layout.decode(raws)
    assert ok.all()
    for k, msg in enumerate(expected):
        assert stamp[k] == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        np.testing.assert_array_equal(pos[k], msg.position)
        np.testing.assert_array_equal(eff[k], msg.effort)
    other = JS(header=H(stamp=T(sec=1, nanosec=0), frame_id=frame_id), name=names[::-1] if len(names) > 1
               else ["k"], position=np.zeros(len(names)), velocity=np.zeros(velocity),
               effort=np.zeros(len(names)))
    raw = bytes(store.serialize_cdr(other, JS.__msgtype__))
    assert len(raw) != layout.length or not layout.decode([raw])[3][0]  # never read as this layout
    short = JS(header=H(stamp=T(sec=1, nanosec=0), frame_id=frame_id), name=names,
               position=np.zeros(len(names)), velocity=np.zeros(0), effort=np.zeros(0))
    assert parse_layout(bytes(store.serialize_cdr(short, JS.__msgtype__))) is None


def test_read_log_keeps_the_raw_stamps(tmp_path):
    path = tmp_path / "robot.csv"
    t, q, tau = signals(50)
    robot_csv(path, t + 3.0, q, tau)
    raw = read_log(path, mapping=MAPPING)
    assert raw.t0 == 3.0 and raw.t[0] == 0.0 and raw.n == JOINTS


# -------------------------------------------------------------------------------- speed


def _bench_module():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "log_loading.py"
    spec = importlib.util.spec_from_file_location("log_loading", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["csv", "parquet", "sqlite3", "mcap"])
def test_million_samples_load_in_seconds_within_a_few_times_the_data(tmp_path, kind):
    """10⁶ samples × 6 joints (104 MB of data), loaded in a fresh process: under 30 s of CPU
    time and a peak RSS under the interpreter's ~110 MB + 5 × the data (measured: 4–9 s,
    300–410 MB). CPU time, not the wall clock: on a loaded machine the child waits for a
    core without working more."""
    if kind == "parquet":
        pytest.importorskip("pyarrow", reason="pyarrow is not installed (pip install 'robodyn[logs]')")
    if kind in ("sqlite3", "mcap"):
        pytest.importorskip("rosbags", reason="rosbags is not installed (pip install 'robodyn[logs]')")
    bench = _bench_module()
    t, q, tau = bench._signals(1_000_000)
    path = tmp_path / {"csv": "log.csv", "parquet": "log.parquet"}.get(kind, "bag")
    {"csv": bench.write_csv, "parquet": bench.write_parquet}.get(
        kind, lambda p, *a: bench.write_bag(p, *a, kind))(path, t, q, tau)
    del t, q, tau
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = bench.measure(path, **({"mapping": MAPPING} if kind in ("csv", "parquet") else {}))
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the child has been waited for
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    assert result["N"] >= 999_998
    assert 0 < cpu < 30.0, cpu
    assert result["peak_mb"] < 110 + 5 * 104, result


@pytest.mark.parametrize("module, make", [("pyarrow.parquet", "log.parquet"), ("rosbags.rosbag2", "bag.mcap")])
def test_missing_optional_dependency_names_the_extra(tmp_path, monkeypatch, module, make):
    """Without pyarrow or rosbags (the import fails), one line names the extra to install."""
    import sys

    path = tmp_path / make
    path.write_bytes(b"anything")
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` raise ImportError
    with pytest.raises(SettingsError, match=r"needs (pyarrow|rosbags), which is not installed; "
                                            r"fix: pip install 'robodyn\[logs\]'"):
        load_log(path)
