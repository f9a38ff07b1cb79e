"""How a sweep's time scales with Dask workers, against the in-process run, same numbers.

The grid: ``--models`` (default NIIM and IIM) x ``--seeds`` seeds, ``--epochs`` epochs, on the PUMA 560 along the
paper's training trajectory (``--duration`` s, validation on the test trajectory). Timed:
``run_sweep`` in this process, then on a ``LocalCluster`` of 1, 2, ... workers (one thread
each, on 127.0.0.1), each after a warm-up sweep (1 epoch) that starts the workers' imports
and compiled kernels, which a long-lived cluster pays once. Every cluster run's scores are
checked equal to the in-process run's, number for number.

Run: ``python benchmarks/bench_sweep.py [--workers 1 2] [--models niim iim] [--seeds 4] [--epochs 20]
[--duration 2]``
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path


def _data(folder: Path, duration: float) -> Path:
    import robodyn as rd
    from robodyn import paper

    robot = rd.robots.puma560()
    for name, trajectory in (("train", paper.train_trajectory()), ("test", paper.test_trajectory())):
        rd.simulate(robot, trajectory, rd.SlidingMode(robot), Tp=paper.TP, T=duration,
                    progress=False).save(folder / f"{name}.npz")
    return folder


def _scores(out: Path) -> dict:
    return {p.name: json.loads(p.read_text()) for p in sorted((out / "cells").glob("*.json"))}


def main() -> None:
    import distributed

    from robodyn.sweep import run_sweep
    from robodyn.sweep_spec import load_spec

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--models", nargs="+", default=["niim", "iim"], help="kinds of the grid")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds of each record")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="robodyn-bench-sweep-") as tmp:
        folder = _data(Path(tmp), args.duration)
        (folder / "spec.json").write_text(json.dumps({"data": "train.npz", "validation": "test.npz",
                                                      "models": args.models, "seeds": list(range(args.seeds)),
                                                      "epochs": args.epochs}))
        spec = load_spec(folder / "spec.json")
        warm = replace(spec, cells=tuple(replace(c, epochs=1) for c in spec.cells))
        run_sweep(warm, folder / "warm-local")
        started = time.perf_counter()
        run_sweep(spec, folder / "local")
        rows = [("in-process", time.perf_counter() - started, "-")]
        reference = _scores(folder / "local")
        for n in args.workers:
            with distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                          dashboard_address=None) as cluster:
                run_sweep(warm, folder / f"warm-{n}", scheduler=cluster.scheduler_address)
                started = time.perf_counter()
                summary = run_sweep(spec, folder / f"cluster-{n}", scheduler=cluster.scheduler_address)
                elapsed = time.perf_counter() - started
            used = len(set(summary["workers"].values()))
            same = _scores(folder / f"cluster-{n}") == reference
            rows.append((f"{n} worker(s), {used} used", elapsed, "yes" if same else "NO"))
    print(f"{len(spec.cells)} cells ({', '.join(args.models)} x {args.seeds} seeds), {args.epochs} epochs, PUMA 560, "
          f"{args.duration:g} s records")
    print("| run | wall time, s | vs in-process | scores equal to in-process |")
    print("|---|---|---|---|")
    for name, seconds, same in rows:
        print(f"| {name} | {seconds:.1f} | {rows[0][1] / seconds:.2f}x | {same} |")


if __name__ == "__main__":
    main()
