"""Time ``robodyn reproduce --seeds 1 --no-beyond`` against a yardstick of the machine.

Run on demand (not part of the test suite)::

    python benchmarks/bench_reproduce.py [--repeats R] [--workers W]

The yardstick (issue 20) is one 1000-epoch NIIM fit of the straightforward NumPy LM
(``benchmarks/naive_lm.py``: joint after joint, its Jacobian built by robodyn's NumPy code,
``ROBODYN_NUMBA=0``, BLAS on one thread) on the paper's ``paper-train``, timed in this process.
One BLAS thread, because a multi-threaded OpenBLAS whose cores are taken by other jobs spins
and can be many times slower (measured: 218 s instead of about 10 s at a load of 5), which
would make the yardstick measure the load, not the machine. The target is the paper part in
at most a quarter of it (aim: 3 s on a quiet machine).

Each of the R repeats times the yardstick, then ``reproduce --seeds 1 --no-beyond`` in a
new process (imports, both simulations, both fits, evaluation, figures and files, as a user
runs it), so that a change of load on a shared machine falls on both alike; the ratio is
printed repeat by repeat with the load average beside it, and the stage times the command
itself reports (``results.json``'s ``timing_s``).

Machines are shared and noisy: compare the ratios of one run. Nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent))

import robodyn as rd  # noqa: E402
from naive_lm import joint_functions, naive_lm, niim_problem  # noqa: E402

PAPER_EPOCHS = 1000


def load() -> str:
    """The 1-minute load average, as printed beside each time."""
    return f"{os.getloadavg()[0]:.2f}"


def yardstick_problem():
    """The per-joint residual and Jacobian of the paper's NIIM problem and the initial weights
    (Nguyen-Widrow, seed 0), as ``bench_lm.py`` builds them."""
    robot = rd.robots.puma560()
    train = rd.simulate(robot, rd.paper.train_trajectory(), rd.SlidingMode(robot), progress=False)
    network, _, (x, z, u, target) = niim_problem(train, chunk_size=rd.NIIM().chunk_size)
    w0 = network.initial_weights(np.random.default_rng(0))
    return [joint_functions(network, b, x, z, u, target) for b in range(network.n_out)], w0


def yardstick_seconds(functions, w0, epochs: int = PAPER_EPOCHS) -> float:
    """Wall time of one NIIM fit (all joints, ``epochs`` epochs) of the straightforward LM, on
    one BLAS thread."""
    saved = os.environ.get("ROBODYN_NUMBA")
    os.environ["ROBODYN_NUMBA"] = "0"  # the peer forms J with NumPy, as the issue defines it
    try:
        with threadpool_limits(1):
            started = time.perf_counter()
            for joint, (residual, jacobian) in enumerate(functions):
                naive_lm(residual, jacobian, w0[joint], epochs=epochs)
            return time.perf_counter() - started
    finally:
        if saved is None:
            del os.environ["ROBODYN_NUMBA"]
        else:
            os.environ["ROBODYN_NUMBA"] = saved


def reproduce_seconds(workers: str | None = None) -> tuple[float, dict]:
    """Wall time of ``robodyn reproduce --seeds 1 --no-beyond`` in a new process, and the
    stage times of its ``results.json`` (``timing_s``)."""
    env = dict(os.environ)
    if workers is not None:
        env["ROBODYN_WORKERS"] = workers
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        command = [sys.executable, "-m", "robodyn", "reproduce", "--seeds", "1", "--no-beyond",
                   "--out", str(out)]
        started = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, env=env)
        seconds = time.perf_counter() - started
        if done.returncode != 0:
            raise SystemExit(f"reproduce failed with exit status {done.returncode}: "
                             f"{done.stderr.strip()[-500:]}")
        timing = json.loads((out / "results.json").read_text())["timing_s"]
    return seconds, timing


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="repeats taken in turns (default 3)")
    parser.add_argument("--workers", default=None,
                        help="ROBODYN_WORKERS for the reproduce runs (default: as set, else all cores)")
    args = parser.parse_args(argv)
    print(f"cores {os.cpu_count()}, load average at the start "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}; ROBODYN_WORKERS="
          f"{args.workers or os.environ.get('ROBODYN_WORKERS', '(unset)')}")
    functions, w0 = yardstick_problem()
    reproduce_seconds(args.workers)  # warm-up: numba's cache, fonts, the file system
    sticks, runs = [], []
    for repeat in range(args.repeats):
        stick_load, stick = load(), yardstick_seconds(functions, w0)
        run_load, (run, timing) = load(), reproduce_seconds(args.workers)
        sticks.append(stick)
        runs.append(run)
        stages = ", ".join(f"{key} {value:.1f} s" for key, value in timing.items())
        print(f"repeat {repeat + 1}: yardstick (naive LM, 1000-epoch NIIM fit) {stick:6.2f} s (load {stick_load}); "
              f"reproduce --seeds 1 --no-beyond {run:6.2f} s (load {run_load}; {stages}); "
              f"reproduce / yardstick = {run / stick:.2f} (target <= 0.25)")
    ratios = [run / stick for run, stick in zip(runs, sticks)]
    print(f"median: yardstick {statistics.median(sticks):.2f} s, reproduce {statistics.median(runs):.2f} s "
          f"(target: 3 s on a quiet machine), ratio {statistics.median(ratios):.2f}; "
          f"load average at the end {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
