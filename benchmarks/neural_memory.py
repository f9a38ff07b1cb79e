"""Memory of the physically structured kinds' fits as the data grow to 10⁵ samples.

Units: samples; memory in MiB (peak traced by tracemalloc during ``fit``, beyond the data
themselves), time in s.

Run on demand::

    python benchmarks/neural_memory.py [--sizes 10000 30000 100000] [--kind Lagrangian]

Data: PUMA 560 episodes of 2 s (``episode_excitations``, seed 7, smooth sliding mode),
as many as each size needs; ``fit`` runs 2 LM epochs with stride 1 (every sample in the
residual), the default chunk of 1000 samples per Jacobian block. The data's own size
(t, q, τ: 13 float64 per sample) is printed beside the peak: the Jacobian is built chunk
by chunk, so the peak should grow with the residual vector and the normal equations, not
with samples × weights.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import robodyn as rd
from robodyn.identification import episode_excitations, paper_box
from robodyn.lm import LMSettings
from robodyn.models import model_class


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 30_000, 100_000])
    parser.add_argument("--kind", default="Lagrangian", choices=["Lagrangian", "PDNIIM", "PDIIM"])
    args = parser.parse_args()
    robot = rd.robots.puma560()
    controller = rd.SlidingMode(robot, switching="saturation")
    needed = max(args.sizes) // 200 + 1
    started = time.perf_counter()
    episodes = [rd.simulate(robot, t, controller, T=2.0, progress=False)
                for t in episode_excitations(paper_box(), needed, 2.0, seed=7)]
    print(f"{needed} episodes simulated in {time.perf_counter() - started:.0f} s")
    print("| samples | data MiB | peak during fit MiB | 2 epochs s |")
    print("|---|---|---|---|")
    for size in args.sizes:
        data = episodes[: max(1, size // 200)]
        samples = sum(d.N for d in data)
        model = model_class(args.kind)(lm=LMSettings(epochs=2, max_fail=25), progress=False)
        tracemalloc.start()
        tic = time.perf_counter()
        model.fit(data)
        elapsed = time.perf_counter() - tic
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        print(f"| {samples} | {samples * 13 * 8 / 2**20:.1f} | {peak:.0f} | {elapsed:.0f} |", flush=True)


if __name__ == "__main__":
    main()
