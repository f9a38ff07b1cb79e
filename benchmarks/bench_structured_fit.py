"""One structured-network fit of the README's episode case, its normal matrix in float32
(robodyn's default) against float64 (the peer: the same code with the float64 product it had
before), taken in turns in this process.

Units: times in s (CPU of this process, one BLAS thread asked for), torque errors in percent,
skill dimensionless.

Run on demand (not in the test suite)::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_structured_fit.py --kinds lagrangian --seeds 0 1 2

Data, generated in memory: the README's ``robodyn excite --robot puma560 --episodes 60
--period 2 --seed 7`` tracked by ``SlidingMode(switching="saturation")``, 52 episodes to
train on and 8 for early stopping; held out, the paper's test trajectory (10 s). The fit is
the README's: every 4th sample, 150 LM epochs, early stopping after 25 failures. Printed per
kind, seed and precision: CPU time, epochs, stop reason, and the held-out one-step skill and
torque error per joint (``robodyn.evaluate``, one-step figures only).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import robodyn as rd
from robodyn.identification import episode_excitations, paper_box
from robodyn.models import model_class
from robodyn.models.physical_networks import CoupledProblem

KINDS = {"lagrangian": "Lagrangian", "pd-niim": "PDNIIM", "pd-iim": "PDIIM"}


def episode_case():
    """The README's 60 episodes (52 + 8) and the paper's test record, smooth controller."""
    robot = rd.robots.puma560()
    controller = rd.SlidingMode(robot, switching="saturation")
    meta = {"controller_name": "smc-sat"}
    episodes = [rd.simulate(robot, t, controller, T=2.0, progress=False, meta=meta)
                for t in episode_excitations(paper_box(), 60, 2.0, seed=7)]
    test = rd.simulate(robot, rd.paper.test_trajectory(), controller, progress=False, meta=meta)
    return robot, episodes[:52], episodes[52:], test


def fit_once(kind: str, seed: int, precision, data) -> dict:
    robot, train, validation, test = data
    CoupledProblem.gram_dtype = precision
    model = model_class(kind)(seed=seed, stride=4, lm=rd.LMSettings(epochs=150, max_fail=25), progress=False)
    cpu = time.process_time()
    model.fit(train, validation=validation)
    cpu = time.process_time() - cpu
    scores = rd.evaluate(model, test, robot=robot, floors=False, free_run=False)
    return {"cpu": cpu, "epochs": model.n_iter_, "stop": model.stop_reason_,
            "skill": np.asarray(scores["skill"]), "torque": np.asarray(scores["torque_rel_rms_pct"])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kinds", nargs="+", default=["lagrangian"], choices=sorted(KINDS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    args = parser.parse_args()
    data = episode_case()
    default = CoupledProblem.gram_dtype
    try:
        for name in args.kinds:
            for seed in args.seeds:
                rows = {p.__name__: fit_once(KINDS[name], seed, p, data) for p in (np.float64, np.float32)}
                for precision, r in rows.items():
                    print(f"{name} seed {seed} {precision}: {r['cpu']:6.1f} s CPU, {r['epochs']} epochs ({r['stop']}); "
                          f"skill {np.array2string(r['skill'], precision=3)}; "
                          f"torque % {np.array2string(r['torque'], precision=2)}", flush=True)
                print(f"  float32 / float64 CPU: {rows['float32']['cpu'] / rows['float64']['cpu']:.2f}", flush=True)
    finally:
        CoupledProblem.gram_dtype = default


if __name__ == "__main__":
    main()
