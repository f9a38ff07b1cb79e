"""Does robodyn's default fit give the same model when the same real log comes in another, equivalent form?

Run on demand (never downloads; the logs are those of ``docs/real_robots.md``)::

    python benchmarks/real_log_variants.py --robot panda --log panda.csv --urdf panda.urdf
    python benchmarks/real_log_variants.py --robot tiago --log tiago.csv --urdf tiago_no_hand.urdf
        [--only baseline,no_velocity,...] [--out FOLDER] [--json OUT.json]

Protocol. The log is read once; each *variant* (a function below) rewrites the whole log into
another form a user's logger could have written (no velocity column, degrees and
milliseconds, nanoseconds since an epoch, efforts as currents, an effort bias, Parquet, extra
and reordered columns, repeated rows, a gap, a lower rate, empty cells, rows written late,
angles in [0, 2π), ...). Every row remembers the
original row it came from, and the variant is split where the baseline is split
(:func:`real_logs_cli.split_log`: the first 75 % of the original rows train, the rest is
held out), so that the split is at the same instant of time in every variant. Then
``robodyn train --model rigid-body`` with the defaults and ``robodyn predict --torque`` run on
the variant's files with the column mapping adjusted to it, and the held-out torque error is
scored by :func:`real_logs_cli.robodyn_row` (imported, not copied), in the variant's own
effort units.

Adapters let that scorer read a variant (it reads CSV with ``,`` and takes t in s, q in rad,
as ``robodyn predict`` writes t): a Parquet file or a CSV in another dialect is read from a
plain CSV twin with the same rows and values; the t (and q) columns are converted to s (rad)
by the mapping's unit before scoring; a log without effort columns for the joints that have
no effort gets 0.0 there (as robodyn fills them). Efforts are never converted.

Read the ``train wall s`` column with care: the machine these ran on is shared.

Beside the score, ``Δτ̂``: the variant's predicted torque brought back to N·m and to the
original clock (the variant's own transform undone) and interpolated onto the *baseline's*
held-out stamps, against the baseline's predicted torque, 100 ‖τ̂_variant − τ̂_baseline‖ /
‖τ_baseline‖ per joint with an effort (the largest shown): 0 for a fit that does not see the
difference, independent of the scoring set.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import real_logs_cli as cli  # noqa: E402  (the scorer: split_log, columns_of, read_columns, robodyn_row)

ROBOTS = {
    "panda": {"joints": [f"panda_joint{i}" for i in range(1, 8)], "effort_joints": None,
              "roles": {"t": "t", "q": "q{i}", "qd": "qd{i}", "tau": "tau{i}"}},
    "tiago": {"joints": ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 8)],
              "effort_joints": ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 5)],
              "prismatic": ["torso_lift_joint"],
              "roles": {"t": "t", "q": "{name}_position", "qd": "{name}_velocity", "tau": "{name}_effort"}},
}
TRAIN_FRACTION = 0.75
T0_NS = 1_700_000_000_123_456_789  # a ROS stamp: ns since the Unix epoch
T0_S = 1_700_000_000.123456  # a Unix time in s
UNIT = {"t": {"s": 1.0, "ms": 1e-3, "ns": 1e-9}, "q": {"rad": 1.0, "deg": math.pi / 180.0}}
THRESHOLD_PP = 0.3


# ----------------------------------------------------------------------------------- the log
@dataclass
class Log:
    """A log as a table: column order, columns, and how to map back to the original."""

    names: list[str]
    cols: dict[str, np.ndarray]  # float64, int64, datetime64[ns] or str arrays
    row: np.ndarray  # the original row each row comes from (the split follows it)
    roles: dict[str, str]  # role -> column pattern
    units: dict[str, str] = field(default_factory=dict)  # role -> unit, where not SI
    clock0_s: float = 0.0  # the variant's clock, s, at the original t = 0 (what predict's t counts from)
    tau_gain: np.ndarray | None = None  # τ_file = gain τ + bias, per joint
    tau_bias: np.ndarray | None = None
    fmt: str = "csv"  # csv | parquet
    delimiter: str = ","
    preamble: list[str] = field(default_factory=list)  # comment lines before the header
    quote_header: bool = False
    crlf: bool = False
    float32: bool = False  # Parquet: q, qd, tau stored as float32
    lossless: bool = True  # the variant holds the same information as the log
    note: str = ""

    def mapping(self) -> str:
        parts = []
        for role in ("t", "q", "qd", "tau"):
            if role in self.roles:
                unit = self.units.get(role)
                parts.append(f"{role}={self.roles[role]}" + (f":{unit}" if unit else ""))
        return ",".join(parts)

    def take(self, keep: np.ndarray) -> "Log":
        return replace(self, cols={k: v[keep] for k, v in self.cols.items()}, row=self.row[keep])


def role_names(roles: dict[str, str], role: str, joints: list[str]) -> list[str]:
    pattern = roles[role]
    if role == "t":
        return [pattern]
    return [pattern.replace("{name}", j).replace("{i}", str(i + 1)) for i, j in enumerate(joints)]


def read_original(path: str, roles: dict[str, str]) -> Log:
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = {name: table[:, j].copy() for j, name in enumerate(header)}
    return Log(names=list(header), cols=cols, row=np.arange(len(table)), roles=dict(roles))


def _cells(values: np.ndarray) -> list[str]:
    if values.dtype.kind == "f":
        return [repr(x) for x in values.tolist()]  # the shortest text that reads back the same float
    if values.dtype.kind == "M":
        return [str(x) for x in values.astype("int64").tolist()]
    return [str(x) for x in values.tolist()]


def write_csv(log: Log, path: str, *, plain: bool = False) -> None:
    """The log as CSV (its dialect; ``plain``: comma, no comments, the scorer's twin)."""
    delim = "," if plain else log.delimiter
    end = "\r\n" if (log.crlf and not plain) else "\n"
    cells = [_cells(log.cols[name]) for name in log.names]
    with open(path, "w", newline="") as f:
        if not plain:
            for line in log.preamble:
                f.write(line + end)
        header = [f'"{n}"' if (log.quote_header and not plain) else n for n in log.names]
        f.write(delim.join(header) + end)
        for row in zip(*cells):
            f.write(delim.join(row) + end)


def write_parquet(log: Log, path: str, joints: list[str]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    small = set()
    if log.float32:
        for role in ("q", "qd", "tau"):
            if role in log.roles:
                small.update(role_names(log.roles, role, joints))
    arrays = {}
    for name in log.names:
        v = log.cols[name]
        if v.dtype.kind == "M":
            arrays[name] = pa.array(v.astype("datetime64[ns]"), type=pa.timestamp("ns"))
        elif name in small:
            arrays[name] = pa.array(v.astype(np.float32))
        else:
            arrays[name] = pa.array(v)
    pq.write_table(pa.table(arrays), path)


def write(log: Log, folder: str, joints: list[str], cut: int) -> tuple[str, str, dict[str, str]]:
    """train and held-out files of the variant (split at the original row ``cut``), and the
    plain CSV twins the scorer reads in their place (none where the file is one)."""
    twins = {}
    paths = []
    for name, keep in (("train", log.row < cut), ("held", log.row >= cut)):
        part = log.take(keep)
        if part.float32:  # what the file holds is what robodyn reads: the twin holds it too
            for role in ("q", "qd", "tau"):
                for c in (role_names(part.roles, role, joints) if role in part.roles else []):
                    part.cols[c] = part.cols[c].astype(np.float32).astype(np.float64)
        if log.fmt == "parquet":
            path = os.path.join(folder, f"{name}.parquet")
            write_parquet(part, path, joints)
        else:
            path = os.path.join(folder, f"{name}.csv")
            write_csv(part, path)
        if log.fmt == "parquet" or log.delimiter != "," or log.preamble or log.quote_header or log.crlf:
            twin = os.path.join(folder, f"{name}.twin.csv")
            write_csv(part, twin, plain=True)
            twins[path] = twin
        paths.append(path)
    return paths[0], paths[1], twins


# ------------------------------------------------------------------------------ the variants
def baseline(log: Log, ctx) -> Log:
    """The log as it is."""
    return log


def no_velocity(log: Log, ctx) -> Log:
    """No measured velocity column (the mapping has no qd=)."""
    qd = set(role_names(log.roles, "qd", ctx.joints))
    roles = {k: v for k, v in log.roles.items() if k != "qd"}
    return replace(log, names=[n for n in log.names if n not in qd],
                   cols={k: v for k, v in log.cols.items() if k not in qd}, roles=roles)


def _deg(log: Log, ctx) -> Log:
    cols = dict(log.cols)
    for role in ("q", "qd"):
        for c in role_names(log.roles, role, ctx.joints):
            cols[c] = cols[c] * (180.0 / math.pi)
    return replace(log, cols=cols, units={**log.units, "q": "deg", "qd": "deg/s"})


def deg_ms(log: Log, ctx) -> Log:
    """q in degrees (q=...:deg), q̇ in deg/s, t in milliseconds (t=t:ms)."""
    log = _deg(log, ctx)
    t = log.roles["t"]
    return replace(log, cols={**log.cols, t: log.cols[t] * 1000.0}, units={**log.units, "t": "ms"})


def ns_epoch_csv(log: Log, ctx) -> Log:
    """t as integer ns since the Unix epoch (a ROS stamp, t0 = 1.7e18 ns) in the CSV (t=t:ns)."""
    t = log.roles["t"]
    ns = np.round(log.cols[t] * 1e9).astype(np.int64) + np.int64(T0_NS)
    return replace(log, cols={**log.cols, t: ns}, units={**log.units, "t": "ns"},
                   clock0_s=float(np.float64(T0_NS)) * 1e-9)


def unix_seconds(log: Log, ctx) -> Log:
    """t as float s since the Unix epoch (t0 = 1.7e9 s), as many CSV exports write it."""
    t = log.roles["t"]
    return replace(log, cols={**log.cols, t: log.cols[t] + T0_S}, clock0_s=T0_S)


def currents(log: Log, ctx) -> Log:
    """Efforts as currents: each joint's effort / a different constant in 0.05 ... 0.5, two joints' signs flipped."""
    rng = np.random.default_rng(ctx.seed)
    n = len(ctx.joints)
    k = rng.uniform(0.05, 0.5, n)
    sign = np.ones(n)
    sign[[ctx.effort[1], ctx.effort[-2]]] = -1.0  # two joints with a recorded effort
    cols = dict(log.cols)
    for j, c in enumerate(role_names(log.roles, "tau", ctx.joints)):
        cols[c] = cols[c] * (sign[j] / k[j])
    return replace(log, cols=cols, tau_gain=sign / k,
                   note="gain (file units per N m) " + ", ".join(f"{g:.3g}" for g in sign / k))


def effort_offset(log: Log, ctx) -> Log:
    """A constant added to every effort: 5 % of the joint's RMS effort, signs alternating."""
    cols = dict(log.cols)
    n = len(ctx.joints)
    bias = np.zeros(n)
    for j, c in enumerate(role_names(log.roles, "tau", ctx.joints)):
        bias[j] = (-1.0) ** j * 0.05 * float(np.sqrt(np.mean(cols[c] ** 2)))
        cols[c] = cols[c] + bias[j]
    return replace(log, cols=cols, tau_bias=bias, note="offset N m " + ", ".join(f"{b:.3g}" for b in bias))


def effort_mNm(log: Log, ctx) -> Log:
    """Efforts in mN.m, as the mapping says (tau=...:mN.m, a unit robodyn converts)."""
    cols = dict(log.cols)
    for c in role_names(log.roles, "tau", ctx.joints):
        cols[c] = cols[c] * 1000.0
    return replace(log, cols=cols, units={**log.units, "tau": "mN.m"}, tau_gain=np.full(len(ctx.joints), 1000.0))


def parquet(log: Log, ctx) -> Log:
    """The same table as a Parquet file (float64 columns)."""
    return replace(log, fmt="parquet")


def parquet_ns_float32(log: Log, ctx) -> Log:
    """Parquet as a ROS 2 export writes it: t a timestamp[ns] since the epoch, q, q̇, τ float32."""
    t = log.roles["t"]
    ns = (np.round(log.cols[t] * 1e9).astype(np.int64) + np.int64(T0_NS)).astype("datetime64[ns]")
    return replace(log, fmt="parquet", cols={**log.cols, t: ns}, float32=True, lossless=False,
                   clock0_s=float(np.float64(T0_NS)) * 1e-9, note="float32 rounds q to ~1e-7 rad")


def extra_columns(log: Log, ctx) -> Log:
    """Columns the mapping does not name (a counter, text, empty cells, commands, other joints), all columns shuffled."""
    rng = np.random.default_rng(ctx.seed + 1)
    cols = dict(log.cols)
    N = len(log.row)
    cols["seq"] = np.arange(N, dtype=np.int64) + 1000
    cols["frame_id"] = np.array(["base_link"] * N)
    cols["comment"] = np.array([""] * N)
    tau = role_names(log.roles, "tau", ctx.joints)
    q = role_names(log.roles, "q", ctx.joints)
    for j, joint in enumerate(ctx.joints):
        if ctx.robot == "panda":  # franka_ros's own names beside the measured ones
            cols[f"q_d{j + 1}"] = cols[q[j]] + 1e-4
            cols[f"tau_ext{j + 1}"] = 0.1 * cols[tau[j]]
        else:
            cols[f"{joint}_temperature"] = np.full(N, 40.0 + j)
    if ctx.robot == "tiago":  # joints of the robot that the URDF selection leaves out
        for other in ("head_1_joint", "head_2_joint", "wheel_left_joint"):
            for what in ("position", "velocity", "effort"):
                cols[f"{other}_{what}"] = rng.normal(0.0, 0.1, N)
    names = list(cols)
    order = rng.permutation(len(names))
    return replace(log, names=[names[i] for i in order], cols=cols)


def dialect(log: Log, ctx) -> Log:
    """Semicolon-separated, quoted header, '#' comment lines first, CRLF line ends (a spreadsheet's export)."""
    return replace(log, delimiter=";", quote_header=True, crlf=True,
                   preamble=["# exported by a logger", "# robot: " + ctx.robot])


def _duplicate(log: Log, ctx, where: str) -> Log:
    rng = np.random.default_rng(ctx.seed + 2)
    N = len(log.row)
    dup = np.sort(rng.choice(N - 1, size=int(0.1 * N), replace=False))  # never the last row
    index = np.sort(np.concatenate([np.arange(N), dup]), kind="stable")  # each copy right after its row
    out = log.take(index)
    t = log.roles["t"]
    copy = np.zeros(len(index), dtype=bool)
    copy[1:] = index[1:] == index[:-1]
    if where == "between":
        out.cols[t][copy] = 0.5 * (log.cols[t][index[copy]] + log.cols[t][index[copy] + 1])
    return out


def dup_new_stamp(log: Log, ctx) -> Log:
    """10 % of rows written twice (seeded), the copy under a new stamp halfway to the next row."""
    return _duplicate(log, ctx, "between")


def dup_same_stamp(log: Log, ctx) -> Log:
    """10 % of rows written twice (seeded), the copy with the same stamp."""
    return _duplicate(log, ctx, "same")


def stale_rows(log: Log, ctx) -> Log:
    """10 % of rows (seeded) replaced by the row before under their own stamp (a logger that read a state twice
    and missed the next): loses those samples, not lossless."""
    rng = np.random.default_rng(ctx.seed + 3)
    N = len(log.row)
    k = np.sort(rng.choice(np.arange(1, N - 1), size=int(0.1 * N), replace=False))
    cols = dict(log.cols)
    t = log.roles["t"]
    source = np.arange(N)
    source[k] = k - 1
    for _ in range(12):  # runs of replaced rows take the last real row's values
        source = source[source]
    for name in log.names:
        if name != t:
            cols[name] = cols[name][source]
    return replace(log, cols=cols, lossless=False)


def gap(log: Log, ctx) -> Log:
    """0.5 s of rows removed in the middle of the training part (less data)."""
    t = log.cols[log.roles["t"]]
    start = 0.5 * t[ctx.cut]
    return replace(log.take(~((t >= start) & (t < start + 0.5))), lossless=False,
                   note=f"rows with {start:.3f} <= t < {start + 0.5:.3f} s removed")


def decimated(log: Log, ctx) -> Log:
    """Every 4th row (1 kHz -> 250 Hz; less data)."""
    return replace(log.take(np.arange(0, len(log.row), 4)), lossless=False)


def efforts_recorded_only(log: Log, ctx) -> Log:
    """No effort columns for the joints without a recorded effort (the mapping's pattern names them)."""
    if ctx.effort_joints is None:
        return log
    drop = {c for j, c in enumerate(role_names(log.roles, "tau", ctx.joints)) if j not in ctx.effort}
    return replace(log, names=[n for n in log.names if n not in drop],
                   cols={k: v for k, v in log.cols.items() if k not in drop})


def missing_cells(log: Log, ctx) -> Log:
    """1 % of the training rows with one mapped cell empty (seeded): a NaN as pandas writes it."""
    rng = np.random.default_rng(ctx.seed + 3)
    mapped = [c for role in ("q", "qd", "tau") if role in log.roles for c in role_names(log.roles, role, ctx.joints)]
    if ctx.effort_joints is not None:  # only mapped columns that robodyn reads
        tau = role_names(log.roles, "tau", ctx.joints)
        mapped = [c for c in mapped if c not in tau or tau.index(c) in ctx.effort]
    rows = rng.choice(ctx.cut, size=max(1, ctx.cut // 100), replace=False)
    cols = {k: (_cells(v) if k in mapped else v) for k, v in log.cols.items()}
    for k in rows:
        cols[mapped[rng.integers(len(mapped))]][k] = ""
    return replace(log, cols={k: (np.array(v) if isinstance(v, list) else v) for k, v in cols.items()},
                   note=f"{len(rows)} empty cells")


def late_rows(log: Log, ctx) -> Log:
    """2 % of the rows written one step late (each swapped with the row after it, seeded)."""
    rng = np.random.default_rng(ctx.seed + 4)
    N = len(log.row)
    late = rng.choice(np.arange(1, N - 2, 3), size=N // 50, replace=False)  # never two swaps touching
    order = np.arange(N)
    order[late], order[late + 1] = late + 1, late
    return log.take(order)


def wrapped_angles(log: Log, ctx) -> Log:
    """Every revolute joint's q reported in [0, 2π) (a driver's convention): it jumps by 2π where q crosses 0."""
    cols = dict(log.cols)
    prismatic = ROBOTS[ctx.robot].get("prismatic", ())
    for joint, c in zip(ctx.joints, role_names(log.roles, "q", ctx.joints)):
        if joint not in prismatic:
            cols[c] = np.mod(cols[c], 2.0 * math.pi)
    return replace(log, cols=cols, note="q mod 2π")


VARIANTS = {f.__name__: f for f in (baseline, no_velocity, deg_ms, ns_epoch_csv, unix_seconds, currents,
                                    effort_offset, effort_mNm, parquet, parquet_ns_float32, extra_columns, dialect,
                                    dup_new_stamp, dup_same_stamp, stale_rows, gap, decimated,
                                    efforts_recorded_only, missing_cells, late_rows, wrapped_angles)}
ONLY = {"decimated": ("panda",), "efforts_recorded_only": ("tiago",)}


# ------------------------------------------------------------------------------------ scoring
class Recorder:
    """``subprocess`` for real_logs_cli: runs, and keeps each command's output."""

    def __init__(self):
        self.calls = []

    def run(self, cmd, **kw):
        done = subprocess.run(cmd, **kw)
        self.calls.append(done)
        return done


_READ = cli.read_columns
SCORING = {"twins": {}, "factors": {}, "zeros": set()}


def read_columns(path: str, names: list[str]) -> np.ndarray:
    """real_logs_cli.read_columns through the adapters (module docstring): a twin CSV in place
    of a Parquet file or another dialect, t and q converted to s and rad by the mapping, and 0.0
    for the effort columns of joints without a recorded effort where the log has none (as robodyn fills them)."""
    path = SCORING["twins"].get(path, path)
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    missing = [n for n in names if n not in header and n in SCORING["zeros"]]
    present = [n for n in names if n not in missing]
    got = _READ(path, present)
    x = np.zeros((len(got), len(names)))
    for j, name in enumerate(names):
        if name in present:
            x[:, j] = got[:, present.index(name)]
    for j, name in enumerate(names):
        factor = SCORING["factors"].get(name, 1.0)
        if factor != 1.0:
            x[:, j] *= factor
    return x


cli.read_columns = read_columns


@dataclass
class Context:
    robot: str
    joints: list[str]
    effort_joints: list[str] | None
    effort: list[int]
    cut: int
    seed: int = 7


def model_facts(path: str) -> dict:
    import robodyn as rd

    m = rd.load_model(path)
    c = getattr(m, "consistent_", None) or {}
    return {"Tp": float(m.Tp_), "samples": int(getattr(m, "n_samples_", -1)),
            "episodes": int(getattr(m, "n_episodes_", -1)), "acceleration": getattr(m, "acceleration_", None),
            "velocity": getattr(m, "velocity_", None), "rho": c.get("rho"),
            "delay_ms": [round(1e3 * float(d), 3) for d in getattr(m, "effort_delay_", [])],
            "gain": [float(g) for g in getattr(m, "effort_gain_", [])],
            "acceleration_scores": getattr(m, "acceleration_scores_", None)}


def predicted_in_original(log: Log, pred: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """predict --torque's output of a variant, on the original clock (s) and in N m."""
    P = np.genfromtxt(pred, delimiter=",", names=True)
    t = P["t"] - log.clock0_s
    tau = np.column_stack([P[f"tau_hat{j + 1}"] for j in range(n)])
    gain = log.tau_gain if log.tau_gain is not None else np.ones(n)
    bias = log.tau_bias if log.tau_bias is not None else np.zeros(n)
    return t, (tau - bias) / gain


def delta(base: dict, t: np.ndarray, tau: np.ndarray, effort: list[int]) -> tuple[list[float], list[float]]:
    """Δτ̂ against the baseline's τ̂ and the error against the baseline's measured effort, % per
    effort joint, both on the baseline's held-out stamps inside the variant's prediction."""
    ok = np.all(np.isfinite(tau[:, effort]), axis=1)
    tb, taub, hatb = base["t"], base["tau"], base["tau_hat"]
    inside = (tb >= t[ok][0]) & (tb <= t[ok][-1]) & np.all(np.isfinite(hatb[:, effort]), axis=1)
    hat = np.column_stack([np.interp(tb[inside], t[ok], tau[ok, j]) for j in effort])
    norm = np.linalg.norm(taub[inside][:, effort], axis=0)
    d = 100 * np.linalg.norm(hat - hatb[inside][:, effort], axis=0) / norm
    e = 100 * np.linalg.norm(hat - taub[inside][:, effort], axis=0) / norm
    return d.tolist(), e.tolist()


def run_variant(name: str, log: Log, ctx: Context, args, base: dict | None, extra: tuple[str, ...] = (),
                recorder: type = None) -> dict:
    """Write the variant, train and predict (``extra``: train options beyond the defaults), score."""
    folder = os.path.join(args.out, name)
    shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder)
    train, held, twins = write(log, folder, ctx.joints, ctx.cut)
    mapping = log.mapping()
    SCORING["twins"] = twins
    t_name = log.roles["t"]
    factors = {t_name: UNIT["t"].get(log.units.get("t", "s"), 1.0)}
    if log.fmt == "parquet" and log.cols[t_name].dtype.kind == "M":
        factors[t_name] = 1e-9  # the twin holds the timestamp's ns
    if log.units.get("q") == "deg":
        for c in role_names(log.roles, "q", ctx.joints):
            factors[c] = UNIT["q"]["deg"]
    SCORING["factors"] = factors
    columns = cli.columns_of(train, mapping, ctx.joints)
    ns = argparse.Namespace(columns=mapping, urdf=args.urdf, joints=",".join(ctx.joints),
                            effort_joints=",".join(ctx.effort_joints) if ctx.effort_joints else None,
                            armature=None)
    rec = (recorder or Recorder)()
    cli.subprocess = rec
    SCORING["zeros"] = {c for j, c in enumerate(role_names(log.roles, "tau", ctx.joints)) if j not in ctx.effort}
    started = time.perf_counter()
    try:
        row = cli.robodyn_row(ns, train, held, folder, list(extra), columns, ctx.effort)
    except Exception as exc:  # the scorer itself failed on the variant's output
        row = {"failed": f"scoring: {type(exc).__name__}: {exc}"}
    finally:
        cli.subprocess = subprocess
    row["total_s"] = time.perf_counter() - started
    with open(os.path.join(folder, "commands.log"), "w") as f:
        for done in rec.calls:
            f.write("$ " + " ".join(f"'{a}'" if any(ch in a for ch in ",{}|;") else a for a in done.args) + "\n")
            f.write(f"[exit {done.returncode}]\n{done.stdout}{done.stderr}\n")
    row["train_exit"] = rec.calls[0].returncode if rec.calls else None
    if rec.calls and rec.calls[0].returncode == 0 and "failed" in row:
        row["failed_in"] = "predict"
    elif "failed" in row:
        row["failed_in"] = "train"
    row["mapping"] = mapping
    row["lossless"] = log.lossless
    row["note"] = log.note
    row["rows"] = [int(np.sum(log.row < ctx.cut)), int(np.sum(log.row >= ctx.cut))]
    if rec.calls:
        out = rec.calls[0].stdout + rec.calls[0].stderr
        row["train_lines"] = [ln for ln in out.splitlines() if ln.startswith(("read ", "robodyn: warning", "acceleration",
                                                                              "velocity", "effort delay", "wrote"))]
    model = os.path.join(folder, "model.npz")
    if "failed" not in row:
        row["model"] = model_facts(model)
        t, tau = predicted_in_original(log, os.path.join(folder, "tau_hat.csv"), len(ctx.joints))
        if base is None:
            row["_series"] = (t, tau)
        else:
            row["delta_pct"], row["error_on_baseline_stamps_pct"] = delta(base, t, tau, ctx.effort)
    return row


def baseline_series(row: dict, held: str, log: Log, ctx: Context) -> dict:
    """The baseline's held-out stamps, measured effort and τ̂ there (N m, original clock)."""
    t_raw = cli.read_columns(held, role_names(log.roles, "t", ctx.joints))[:, 0]
    tau_raw = cli.read_columns(held, role_names(log.roles, "tau", ctx.joints))
    t, tau = row.pop("_series")
    ok = np.isfinite(tau[:, ctx.effort]).all(axis=1)
    hat = np.column_stack([np.interp(t_raw, t[ok], tau[ok, j]) for j in range(tau.shape[1])])
    hat[(t_raw < t[ok][0]) | (t_raw > t[ok][-1])] = np.nan
    return {"t": t_raw, "tau": tau_raw, "tau_hat": hat}


def check_split(log: Log, folder: str, cut: int, args) -> None:
    """The baseline's own train.csv reads back as real_logs_cli.split_log's does."""
    ref = os.path.join(folder, "split_log")
    os.makedirs(ref, exist_ok=True)
    a, b = cli.split_log(args.log, ref, TRAIN_FRACTION)
    for mine, theirs in ((os.path.join(folder, "baseline", "train.csv"), a), (os.path.join(folder, "baseline", "held.csv"), b)):
        x, y = np.loadtxt(mine, delimiter=",", skiprows=1), np.loadtxt(theirs, delimiter=",", skiprows=1)
        assert x.shape == y.shape and np.array_equal(x, y), f"{mine} differs from split_log's {theirs}"
    shutil.rmtree(ref)


def code_state() -> str:
    """The commit and a digest of the uncommitted changes under src/ (read-only git)."""
    import hashlib

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        head = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
        diff = subprocess.run(["git", "-C", root, "diff", "HEAD", "--", "src"], capture_output=True).stdout
    except OSError:
        return "unknown (no git)"
    return f"commit {head}, uncommitted src/ changes sha1 {hashlib.sha1(diff).hexdigest()[:10]}"


# ------------------------------------------------------------------------------------ output
def fmt_err(e) -> str:
    return " / ".join(f"{v:.2f}" for v in e)


def table(results: dict, names: list[str], ctx: Context) -> list[str]:
    lines = [f"| variant | held-out torque error per joint, % ({', '.join(names[j] for j in ctx.effort)}) | M PD | "
             "train wall s | train exit 0 | max Δτ̂ vs baseline, % |", "|---|---|---|---|---|---|"]
    for name, row in results.items():
        exit0 = "yes" if row.get("train_exit") == 0 else f"no: {row.get('failed', '')}"
        if "failed" in row:
            where = row.get("failed_in", "")
            err = f"failed ({where}): {row['failed'][:160]}"
            lines.append(f"| {name} | {err} | | {row.get('wall_s', float('nan')):.1f} | "
                         f"{'yes' if row.get('train_exit') == 0 else 'no'} | |")
            continue
        d = f"{max(row['delta_pct']):.3f}" if "delta_pct" in row else "—"
        lines.append(f"| {name} | {fmt_err(row['error_pct'])} | {100 * row['M_pd']:.0f} % | {row['wall_s']:.1f} | "
                     f"{exit0} | {d} |")
    return lines


def choices_table(results: dict) -> list[str]:
    lines = ["| variant | Tp s | episodes | samples | γ from | q̇ | ρ | effort delay ms | effort gain | "
             "error on the baseline's stamps, % |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, row in results.items():
        m = row.get("model")
        if not m:
            lines.append(f"| {name} | — | | | | | | | | |")
            continue
        gain = ", ".join(f"{g:.3g}" for g in m["gain"])
        eb = fmt_err(row["error_on_baseline_stamps_pct"]) if "error_on_baseline_stamps_pct" in row else "—"
        lines.append(f"| {name} | {m['Tp']:.6g} | {m['episodes']} | {m['samples']} | {m['acceleration']} | "
                     f"{m['velocity']} | {m['rho']:.0e} | {', '.join(f'{d:g}' for d in m['delay_ms'])} | {gain} | {eb} |")
    return lines


def compare(results: dict) -> list[str]:
    base = results["baseline"]
    out = []
    for name, row in results.items():
        if name == "baseline":
            continue
        if "failed" in row:
            out.append(f"- {name}: FAILS in {row.get('failed_in')}: {row['failed']}")
            continue
        diff = np.array(row["error_pct"]) - np.array(base["error_pct"])
        if np.max(np.abs(diff)) > THRESHOLD_PP:
            out.append(f"- {name}: error differs by {fmt_err(diff)} pp (max |Δ| {np.max(np.abs(diff)):.2f} pp)"
                       f"{'' if row['lossless'] else ' [not lossless]'}")
    return out or ["- none"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", choices=sorted(ROBOTS), required=True)
    parser.add_argument("--log", required=True, help="the robot's log (docs/real_robots.md: the Panda's or the TIAGo's)")
    parser.add_argument("--urdf", required=True, help="its URDF")
    parser.add_argument("--out", help="scratch folder (default: a new temporary folder, kept)")
    parser.add_argument("--only", help="variants to run, commas (baseline is always run)")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--json", help="write the numbers here (default OUT/results.json)")
    args = parser.parse_args()
    spec = ROBOTS[args.robot]
    args.out = args.out or tempfile.mkdtemp(prefix=f"variants_{args.robot}_")
    os.makedirs(args.out, exist_ok=True)
    joints = spec["joints"]
    effort = [joints.index(j) for j in spec["effort_joints"]] if spec["effort_joints"] else list(range(len(joints)))
    original = read_original(args.log, spec["roles"])
    ctx = Context(args.robot, joints, spec["effort_joints"], effort, int(TRAIN_FRACTION * len(original.row)), args.seed)
    chosen = [v for v in VARIANTS if args.robot in ONLY.get(v, (args.robot,))]
    if args.only:
        wanted = set(args.only.split(","))
        unknown = wanted - set(VARIANTS)
        if unknown:
            parser.error(f"unknown variants {sorted(unknown)}; known: {', '.join(VARIANTS)}")
        chosen = [v for v in chosen if v == "baseline" or v in wanted]
    t_cut = original.cols[original.roles["t"]][ctx.cut]
    print(f"robodyn source: {code_state()}")
    print(f"{os.path.basename(args.log)}: {len(original.row)} rows; rows 0..{ctx.cut - 1} train, the rest "
          f"(t >= {t_cut:.6g} s) held out; effort joints {', '.join(joints[j] for j in effort)}", flush=True)
    results, base = {}, None
    for name in chosen:
        log = VARIANTS[name](original, ctx)
        row = run_variant(name, log, ctx, args, base)
        if name == "baseline":
            check_split(log, args.out, ctx.cut, args)
            if "failed" in row:
                raise SystemExit(f"baseline failed: {row['failed']}")
            base = baseline_series(row, os.path.join(args.out, "baseline", "held.csv"), log, ctx)
        results[name] = row
        shown = row.get("failed") or fmt_err(row["error_pct"])
        print(f"  {name}: {shown}  ({row['total_s']:.0f} s)", flush=True)
    print()
    print("\n".join(table(results, joints, ctx)))
    print()
    print("\n".join(choices_table(results)))
    print()
    print(f"Variants whose error differs from the baseline's by more than {THRESHOLD_PP} pp on a joint, or that fail:")
    print("\n".join(compare(results)))
    with open(args.json or os.path.join(args.out, "results.json"), "w") as f:
        json.dump({"code": code_state(), "variants": results}, f, indent=1, default=str)


if __name__ == "__main__":
    main()
