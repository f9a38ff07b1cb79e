"""What real logs carry: a measured velocity (``qd``), efforts on some joints only, joints by name,
text with ``#`` in unmapped columns, repeated rows, mostly-zero effort columns, the 'auto' grid.

Units: SI and radians (t s, q rad, q̇ rad/s, τ N·m).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from robodyn.data import Dataset, join_episodes, load_dataset
from robodyn.errors import DataError, SettingsError
from robodyn.logs import ColumnMapping, load_log, split
from robodyn.logs.grids import nice_step
from robodyn.logs.repeats import repeated_rows

TP = 0.01
NAMES = ("torso", "arm_1", "arm_2")


def signals(n_samples: int = 300, n: int = 3, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) * TP
    w = 1.0 + np.arange(n)
    q = 0.5 * np.sin(np.outer(t, w)) + 0.1 * np.arange(n)
    qd = 0.5 * w * np.cos(np.outer(t, w))
    tau = rng.normal(0.0, 2.0, (n_samples, n))
    return t, q, qd, tau


def named_csv(path, t, q, qd, tau, *, status=None, efforts=NAMES):
    """A log like a ROS logger's: t, <joint>_position, <joint>_velocity, <joint>_effort (some)."""
    header = ["t", "status"] + [f"{j}_position" for j in NAMES] + [f"{j}_velocity" for j in NAMES]
    header += [f"{j}_effort" for j in efforts]
    cols = [NAMES.index(j) for j in efforts]
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(header) + "\n")
        for k in range(len(t)):
            cells = [repr(float(t[k])), status(k) if status else "ok"]
            cells += [repr(float(v)) for v in (*q[k], *qd[k], *tau[k, cols])]
            f.write(",".join(cells) + "\n")


MAP = "t=t,q={name}_position,qd={name}_velocity,tau={name}_effort"


def quiet_load(*args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = load_log(*args, **kwargs)
    return out, [str(w.message) for w in caught]


# -- item 5 of issue 17: a '#' in an unmapped column is data ---------------------------------------
def test_a_hash_in_an_unmapped_column_does_not_cut_the_row(tmp_path):
    path = tmp_path / "run.csv"
    t, q, _, tau = signals(20, 1)
    with open(path, "w", encoding="utf-8") as f:
        f.write("# a comment line before the header\nt,status,q1,tau1\n")
        for k in range(20):
            f.write(f"{float(t[k])!r},run#{k},{float(q[k, 0])!r},{float(tau[k, 0])!r}\n")
            if k == 10:
                f.write("# a comment line between the rows\n")
    episode = load_log(path, mapping="t=t,q=q{i},tau=tau{i}")[0]
    np.testing.assert_array_equal(episode.q[:, 0], q[:, 0])
    np.testing.assert_array_equal(episode.tau[:, 0], tau[:, 0])


# -- the measured velocity --------------------------------------------------------------------------
def test_a_mapped_velocity_reaches_the_dataset_in_si(tmp_path):
    t, q, qd, tau = signals()
    path = tmp_path / "run.csv"
    named_csv(path, t, q, np.degrees(qd), tau)
    episode = load_log(path, mapping=MAP.replace("_velocity", "_velocity:deg/s"))[0]
    np.testing.assert_allclose(episode.qd, qd, rtol=1e-12)
    assert episode.meta["joints"] == list(NAMES)
    without = load_log(path, mapping="t=t,q={name}_position,tau={name}_effort")[0]
    assert without.qd is None


def test_joints_by_name_pick_and_order_the_columns(tmp_path):
    t, q, qd, tau = signals()
    path = tmp_path / "run.csv"
    named_csv(path, t, q, qd, tau)
    episode = load_log(path, mapping=MAP, joints=["arm_2", "torso"])[0]
    np.testing.assert_array_equal(episode.q, q[:, [2, 0]])
    np.testing.assert_array_equal(episode.qd, qd[:, [2, 0]])
    np.testing.assert_array_equal(episode.tau, tau[:, [2, 0]])
    with pytest.raises(SettingsError, match="joint names also to a mapping with"):
        load_log(path, mapping="t=t,q=q{i},tau=tau{i}", joints=["torso"])


def test_the_velocity_is_resampled_sliced_split_joined_and_saved(tmp_path):
    t, q, qd, tau = signals()
    jitter = np.random.default_rng(1).uniform(-1e-4, 1e-4, len(t))
    jitter[0] = 0.0
    path = tmp_path / "run.csv"
    named_csv(path, t + jitter, q, qd, tau)
    episode = load_log(path, mapping=MAP, resample=TP)[0]
    # a cubic spline through samples of a smooth velocity, 0.1 ms off the grid: error ~ q⃛·δt
    np.testing.assert_allclose(episode.qd, qd[:episode.N], atol=5e-3 * np.abs(qd).max())
    part = episode.slice(10, 60)
    np.testing.assert_array_equal(part.qd, episode.qd[10:60])
    train, val = split([episode], val_fraction=0.25)
    np.testing.assert_array_equal(train[0].qd, episode.qd[:train[0].N])
    joined = join_episodes([train[0], val[0]])
    assert [e.qd.shape for e in joined.episodes()] == [train[0].qd.shape, val[0].qd.shape]
    for suffix in (".npz", ".csv"):
        joined.save(tmp_path / f"d{suffix}")
        back = load_dataset(tmp_path / f"d{suffix}")
        np.testing.assert_array_equal(back.qd, joined.qd)
    # one episode without a velocity: the joined set has none (never half a velocity)
    assert join_episodes([train[0], Dataset(val[0].t, val[0].q, val[0].tau)]).qd is None


def test_old_dataset_files_load_unchanged_and_a_bad_velocity_is_named(tmp_path):
    t, q, qd, tau = signals(20)
    Dataset(t, q, tau).save(tmp_path / "old.csv")
    assert (tmp_path / "old.csv").read_text().splitlines()[1] == "t,q1,q2,q3,tau1,tau2,tau3"
    assert load_dataset(tmp_path / "old.csv").qd is None
    with pytest.raises(DataError, match=r"'qd' has shape \(19, 3\)"):
        Dataset(t, q, tau, qd=qd[1:])
    bad = qd.copy()
    bad[4, 1] = np.nan
    with pytest.raises(DataError, match="sample 4, column 'qd2'"):
        Dataset(t, q, tau, qd=bad)


# -- efforts on some joints ---------------------------------------------------------------------------
def test_efforts_on_some_joints_are_read_and_the_others_are_zero(tmp_path):
    t, q, qd, tau = signals()
    path = tmp_path / "run.csv"
    named_csv(path, t, q, qd, tau, efforts=("torso", "arm_2"))
    with pytest.raises(DataError, match="tau columns for 2 of the 3 joints.*--effort-joints torso,arm_2"):
        load_log(path, mapping=MAP)
    with pytest.raises(DataError, match="3 q columns but 2 tau columns.*--effort-joints"):
        load_log(path, mapping="t=t,q={name}_position,tau=torso_effort|arm_2_effort")
    episode = load_log(path, mapping=MAP, effort_joints=["arm_2", "torso"])[0]
    assert episode.meta["effort_joints"] == [0, 2]
    np.testing.assert_array_equal(episode.effort_joints, [0, 2])
    np.testing.assert_array_equal(episode.tau[:, [0, 2]], tau[:, [0, 2]])
    assert np.all(episode.tau[:, 1] == 0.0)
    assert list(episode.slice(5, 50).effort_joints) == [0, 2]
    episode.save(tmp_path / "d.npz")
    assert list(load_dataset(tmp_path / "d.npz").effort_joints) == [0, 2]
    assert list(Dataset(t, q, tau).effort_joints) == [0, 1, 2]
    with pytest.raises(SettingsError, match="effort joint 'elbow' is not one of the log's joints"):
        load_log(path, mapping=MAP, effort_joints=["elbow"])
    with pytest.raises(DataError, match="effort_joints"):
        Dataset(t, q, tau, {"effort_joints": [2, 0]})


def test_a_mostly_zero_effort_column_is_named_with_the_fix(tmp_path):
    t, q, qd, tau = signals()
    tau[np.arange(len(t)) % 10 != 0, 2] = 0.0  # 90 % exact zeros, like a driver that rarely reports
    path = tmp_path / "run.csv"
    named_csv(path, t, q, qd, tau)
    _, said = quiet_load(path, mapping=MAP)
    line = [s for s in said if "exactly zero in most samples" in s]
    assert len(line) == 1 and "arm_2 (90 %)" in line[0] and "--effort-joints torso,arm_1" in line[0]
    _, said = quiet_load(path, mapping=MAP, effort_joints=["torso", "arm_1"])
    assert not [s for s in said if "exactly zero" in s]


# -- repeated rows and the 'auto' grid -------------------------------------------------------------
def test_repeated_rows_are_counted_and_dropped_before_resampling(tmp_path):
    t, q, qd, tau = signals()
    stale = np.zeros(len(t), dtype=bool)
    stale[[20, 21, 90, 150]] = True
    q_logged, qd_logged = q.copy(), qd.copy()
    for k in np.flatnonzero(stale):
        q_logged[k], qd_logged[k] = q_logged[k - 1], qd_logged[k - 1]  # the state before, read once more
    rest = q_logged.copy()
    rest[200:230] = rest[199]  # a robot at rest for 30 samples is not a repeated read
    assert np.array_equal(repeated_rows(rest), stale)
    assert np.array_equal(repeated_rows(rest, qd_logged), stale)
    # q repeated under a new measured velocity: a fresh reading slower than the encoder, kept
    creeping = q_logged.copy()
    for k in (60, 61, 120):
        creeping[k] = creeping[k - 1]
    assert np.array_equal(repeated_rows(creeping, qd_logged), stale)
    assert repeated_rows(creeping).sum() == stale.sum() + 3  # without a velocity they look stale
    path = tmp_path / "run.csv"
    named_csv(path, t, q_logged, qd_logged, tau)
    episode, said = quiet_load(path, mapping=MAP, resample="auto")
    assert episode[0].meta["resampling"]["repeated_rows"] == 4
    assert any("4 rows (1.3 %) repeat the row before on every joint's q and measured velocity" in s
               and "dropped before resampling" in s for s in said)
    # the positions come from the rows that were read fresh: the stale copies left no step in q
    np.testing.assert_allclose(episode[0].q, q, atol=1e-5)
    _, said = quiet_load(path, mapping=MAP)
    assert any("they were kept: resample the log" in s for s in said)


def test_auto_gives_one_nice_grid_for_every_part_of_a_jittery_log():
    rng = np.random.default_rng(0)
    steps = 1e-3 + rng.normal(0.0, 2e-5, 20000)
    first, second = nice_step(steps[:10000] - 1e-5)[0], nice_step(steps[10000:])[0]
    assert first == second == 1e-3  # medians 0.99 ms and 1.00 ms, jitter 20 µs
    assert nice_step(np.full(100, 0.0125))[0] == 0.0125  # no nice step within a jitter of 0
    assert nice_step(np.full(100, 0.01))[0] == 0.01


def test_a_mapping_file_takes_qd_and_refuses_a_bad_unit():
    mapping = ColumnMapping.from_dict({"t": "t", "q": "{name}_position", "qd": "{name}_velocity",
                                       "tau": "{name}_effort", "units": {"qd": "deg/s"}})
    assert mapping.describe()["units"]["qd"] == "deg/s"
    with pytest.raises(SettingsError, match="unknown unit"):
        ColumnMapping.parse("t=t,q=q{i},qd=v{i}:rpm,tau=tau{i}")


# -- ROS 2 bags: JointState velocity -------------------------------------------------------------------
def write_velocity_bag(path, t, q, qd, tau, names, *, velocity_every=1):
    pytest.importorskip("rosbags", reason="rosbags is not installed (pip install 'robodyn[logs]')")
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    JointState, Header = store.types["sensor_msgs/msg/JointState"], store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    base = 1_700_000_000 * 10**9
    with Writer(path, version=9) as writer:
        conn = writer.add_connection("/joint_states", JointState.__msgtype__, typestore=store)
        for k in range(len(t)):
            ns = base + int(round(t[k] * 1e9))
            velocity = np.array(qd[k]) if k % velocity_every == 0 else np.zeros(0)
            msg = JointState(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                             name=list(names), position=np.array(q[k]), velocity=velocity, effort=np.array(tau[k]))
            writer.write(conn, ns, store.serialize_cdr(msg, JointState.__msgtype__))


def test_a_bag_with_joint_velocities_gives_the_measured_velocity(tmp_path):
    t, q, qd, tau = signals(120)
    write_velocity_bag(tmp_path / "bag", t, q, qd, tau, NAMES)
    episode = load_log(tmp_path / "bag", joints=["arm_2", "torso"])[0]
    np.testing.assert_array_equal(episode.qd, qd[:, [2, 0]])
    write_velocity_bag(tmp_path / "half", t, q, qd, tau, NAMES, velocity_every=2)
    episodes, said = quiet_load(tmp_path / "half")
    assert episodes[0].qd is None and any("carry no velocity" in s for s in said)
