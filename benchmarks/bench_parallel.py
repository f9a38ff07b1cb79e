"""robodyn's joblib workers against the fork pool they replaced, in the same run.

Times, in fresh processes taking turns (so load on this shared machine hits both alike):

1. a 1000-epoch NIIM fit of the PUMA on ``paper-train`` (6 joints), all cores;
2. ``robodyn reproduce --seeds 1`` end to end.

The peer is robodyn's own code before the joblib change (git revision ``--peer``,
default ``d87d53f``: the hand-written fork pool), checked out into a temporary worktree.
Ratios, not absolute times, are the result (``benchmarks/README.md``).

Run: ``python benchmarks/bench_parallel.py [--repeats 3] [--peer REV]``
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

FIT = """
import time, robodyn as rd
from robodyn.paper import DURATION, TP, train_trajectory
robot = rd.robots.puma560()
data = rd.simulate(robot, train_trajectory(), rd.SlidingMode(robot), Tp=TP, T=DURATION, progress=False)
kwargs = {kwargs}
model = rd.NIIM(seed=0, epochs=1000, progress=False, **kwargs)
started = time.perf_counter()
model.fit(data)
print(time.perf_counter() - started)
"""


def run(src: Path, code: str) -> float:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"})
    return float(done.stdout.strip().splitlines()[-1])


def reproduce_time(src: Path, out: Path, extra: tuple[str, ...] = ()) -> float:
    argv = ["robodyn", "reproduce", "--seeds", "1", "--out", str(out), *extra]
    code = (f"import sys, time; sys.argv = {argv!r}\n"
            "from robodyn.cli import main\nstarted = time.perf_counter()\nmain()\n"
            "print(time.perf_counter() - started)")
    return run(src, code)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--peer", default="d87d53f")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        peer = Path(tmp) / "peer"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(peer), args.peer],
                       check=True, capture_output=True)
        try:
            # the paper part only: the second part of today's reproduction did not exist then
            sources = {"robodyn (joblib)": (ROOT / "src", "{'n_jobs': -1}", ("--no-beyond",)),
                       f"peer {args.peer} (fork pool)": (peer / "src", "{}", ())}
            times: dict[str, dict[str, list[float]]] = {name: {"fit": [], "reproduce": []} for name in sources}
            for repeat in range(args.repeats):
                for name, (src, kwargs, extra) in sources.items():
                    times[name]["fit"].append(run(src, FIT.format(kwargs=kwargs)))
                    times[name]["reproduce"].append(reproduce_time(src, Path(tmp) / f"out-{repeat}", extra))
                print(f"repeat {repeat + 1}/{args.repeats} done", file=sys.stderr)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(peer)],
                           capture_output=True)
    ours, theirs = list(times)
    print(f"{'':34}{'1000-epoch NIIM fit (s)':>26}{'reproduce --seeds 1 (s)':>26}")
    for name in times:
        row = "".join(f"{statistics.median(times[name][k]):>14.2f} "
                      f"[{min(times[name][k]):.2f}-{max(times[name][k]):.2f}]" for k in ("fit", "reproduce"))
        print(f"{name:34}{row}")
    for key in ("fit", "reproduce"):
        ratios = [a / b for a, b in zip(times[ours][key], times[theirs][key])]
        print(f"{key}: robodyn / peer, repeat by repeat: {', '.join(f'{r:.2f}' for r in ratios)}; "
              f"median {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
