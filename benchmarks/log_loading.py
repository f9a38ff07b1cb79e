"""Load time and peak memory of robodyn.logs.load_log for 10⁶ samples in each log format.

Run on demand, not in the test suite (needs pyarrow and rosbags: ``pip install
'robodyn[logs]'``; writing the files takes about half a minute)::

    python benchmarks/log_loading.py [--samples 1000000] [--dir /tmp/robodyn-logs]

Writes a 6-joint log (t with 10 µs Gaussian jitter at 100 Hz, sinusoidal q, random τ) as
CSV (``%.9g``), Parquet, a rosbag2 sqlite3 bag and an MCAP bag, then loads each one in
a fresh Python process (``load_log(..., resample=0.01)``) and reports the wall time and
the peak resident memory of that process (``ru_maxrss``, which includes the interpreter
and the libraries: about 90 MB with NumPy, SciPy and pyarrow imported). The data's own
size is N × 13 × 8 bytes (104 MB for 10⁶ samples).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

N_JOINTS = 6
TP = 0.01


def _signals(n_samples: int):
    rng = np.random.default_rng(0)
    t = np.arange(n_samples) * TP + rng.normal(0.0, 1e-5, n_samples)
    t[0] = 0.0
    q = np.sin(np.outer(t, 0.3 * np.arange(1, N_JOINTS + 1)))
    tau = rng.normal(0.0, 10.0, (n_samples, N_JOINTS))
    return t, q, tau


def write_csv(path: Path, t, q, tau) -> None:
    names = ["time"] + [f"joint{i}_pos" for i in range(1, N_JOINTS + 1)] + \
            [f"joint{i}_effort" for i in range(1, N_JOINTS + 1)]
    np.savetxt(path, np.column_stack([t, q, tau]), fmt="%.9g", delimiter=",",
               header=",".join(names), comments="")


def write_parquet(path: Path, t, q, tau) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = {"time": pa.array((t * 1e9).astype(np.int64) + 1_700_000_000 * 10**9, pa.timestamp("ns"))}
    columns |= {f"joint{i}_pos": q[:, i - 1] for i in range(1, N_JOINTS + 1)}
    columns |= {f"joint{i}_effort": tau[:, i - 1] for i in range(1, N_JOINTS + 1)}
    pq.write_table(pa.table(columns), path)


def write_bag(path: Path, t, q, tau, storage: str) -> None:
    """A rosbag2 bag of JointState messages; one message is serialised by rosbags and the
    others are that message with its stamp and arrays patched (same bytes as serialising each)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    names = [f"joint{i}" for i in range(1, N_JOINTS + 1)]
    marker = JointState(header=Header(stamp=Time(sec=0, nanosec=0), frame_id="base"), name=names,
                        position=np.full(N_JOINTS, 1.5), velocity=np.zeros(N_JOINTS),
                        effort=np.full(N_JOINTS, 2.5))
    template = bytes(store.serialize_cdr(marker, JointState.__msgtype__))
    p_at = template.find(np.float64(1.5).tobytes())
    e_at = template.find(np.float64(2.5).tobytes())
    stamps = (t * 1e9).astype(np.int64) + 1_700_000_000 * 10**9
    buf = np.frombuffer(template, np.uint8).copy()
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conn = writer.add_connection("/joint_states", JointState.__msgtype__, typestore=store)
        for k in range(len(t)):
            s = int(stamps[k])
            buf[4:8] = np.frombuffer(np.int32(s // 10**9).tobytes(), np.uint8)
            buf[8:12] = np.frombuffer(np.uint32(s % 10**9).tobytes(), np.uint8)
            buf[p_at:p_at + 8 * N_JOINTS] = q[k].view(np.uint8)
            buf[e_at:e_at + 8 * N_JOINTS] = tau[k].view(np.uint8)
            writer.write(conn, s + 250_000, buf.tobytes())


_CHILD = """
import json, resource, sys, time
t0 = time.perf_counter()
from robodyn.logs import load_log
kwargs = json.loads(sys.argv[2])
episodes = load_log(sys.argv[1], resample=0.01, **kwargs)
elapsed = time.perf_counter() - t0
print(json.dumps({"seconds": elapsed, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "N": sum(e.N for e in episodes), "jitter_std_us": episodes[0].meta["resampling"]["jitter_std_us"]}))
"""


def measure(path: Path, **kwargs) -> dict:
    out = subprocess.run([sys.executable, "-c", _CHILD, str(path), json.dumps(kwargs)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--dir", type=Path, default=Path("/tmp/robodyn-log-bench"))
    args = parser.parse_args()
    args.dir.mkdir(parents=True, exist_ok=True)
    t, q, tau = _signals(args.samples)
    mapping = "t=time,q=joint{i}_pos,tau=joint{i}_effort"
    files = {"CSV": (args.dir / "log.csv", write_csv, {"mapping": mapping}),
             "Parquet": (args.dir / "log.parquet", write_parquet, {"mapping": mapping}),
             "bag (sqlite3)": (args.dir / "bag_sqlite3", lambda p, *a: write_bag(p, *a, "sqlite3"), {}),
             "bag (MCAP)": (args.dir / "bag_mcap", lambda p, *a: write_bag(p, *a, "mcap"), {})}
    print(f"{args.samples} samples × {N_JOINTS} joints; data {args.samples * 13 * 8 / 1e6:.0f} MB\n")
    print("| format | file size | write (s) | load_log (s) | peak RSS (MB) |")
    print("|---|---|---|---|---|")
    for label, (path, write, kwargs) in files.items():
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
        start = time.perf_counter()
        write(path, t, q, tau)
        written = time.perf_counter() - start
        size = sum(f.stat().st_size for f in path.rglob("*")) if path.is_dir() else path.stat().st_size
        result = measure(path, **kwargs)
        assert result["N"] >= args.samples - 2, result
        print(f"| {label} | {size / 1e6:.0f} MB | {written:.1f} | {result['seconds']:.2f} | "
              f"{result['peak_mb']:.0f} |")


if __name__ == "__main__":
    main()
