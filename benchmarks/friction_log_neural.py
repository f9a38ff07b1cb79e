"""The Lagrangian model, which needs no URDF, on the friction log beside the rigid-body rows.

Units: SI and radians inside; torque errors in per cent of each joint's RMS torque
(100·‖τ̂ − τ‖/‖τ‖ over the held-out samples), skill = one-step Qav / naive Qav per joint
(dimensionless; the table shows the largest over the joints), fit times in s of wall time.

Run on demand (about 6 minutes with two seeds on one core; each fit 10-40 s), not in the
test suite::

    OMP_NUM_THREADS=1 python benchmarks/friction_log_neural.py [--seeds 0 1] [--out table.md] [--quick]

Set-up. Plant, excitations, controller and measurement are those of ``friction_log.py``
(imported from it): ``robots.puma560(friction=True)``, two ``optimise_excitation``
trajectories (seeds 0 and 1) tracked for ``--duration`` s at 100 Hz under computed torque
with the true model, measured at the target level (q quantised to 2π/2¹⁸ rad, 1 % white
noise on τ); the seed-0 log is fitted, the seed-1 log held out. The "fitted on" part of
each label says what the neural model saw:

- "log": the fitting log alone, no early stopping (the log is one periodic trajectory:
  nothing in it is held out to stop on), ``--epochs`` LM epochs;
- "episodes": ``--episodes`` + ``--val-episodes`` random excitations of ``--episode-s`` s
  across ``paper_box()`` (``episode_excitations(paper_box(), 60, 2.0, seed=7)`` by
  default), tracked by the same controller on the same plant at 100 Hz and measured at
  the same level (noise seed 1000 + i for episode i); the last ``--val-episodes`` stop the
  fit early (``max_fail=25``, the best-validation weights are kept);
- "episodes + log": both, the same validation episodes.

Model: ``Lagrangian(hidden=(16,), hidden_potential=(32,), friction_law="viscous+coulomb",
coulomb_velocity=--coulomb-velocity (0.01 rad/s), features="raw", discretisation=
--discretisation ("zoh"), stride=--stride (6), lm=LMSettings(epochs=--epochs (150),
max_fail=25), seed=<seed>)`` with the filter of its block.
``features="raw"`` (q scaled to [−1, 1]) instead of the default sin q, cos q: the plant's
Coulomb friction is asymmetric, so a moving joint carries a constant torque (c₊ + c₋)/2
(−0.25 N·m on joint 6, 29 % of its RMS torque) that only the potential V(q) can hold, as a slope;
with sin/cos features V is periodic, and the box spans more than a turn of q3 and q6, so
no V has that slope across it. A "sin/cos features" row shows the default.

Rows beside, from ``friction_log.row``: the rigid-body model (URDF kinematics) through
the same pipeline (the discretisation, the block's filter, sign column, OLS) and the true
model through it (torque: ``torque_error(...)["oracle_torque_rel_rms_pct"]``; skill: a
RigidBody holding the plant's parameters). The true model's Coulomb term is sign(q̇(k)), the Lagrangian's the
smooth tanh(q̇/v_c), so on a joint the Lagrangian may come out below that "floor".
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from friction_log import BUTTER10, LEVELS, NONE, TP, measured, row, setup, skill

from robodyn.control import ComputedTorque
from robodyn.data import Dataset
from robodyn.identification import episode_excitations, paper_box
from robodyn.lm import LMSettings
from robodyn.models.lagrangian import Lagrangian
from robodyn.protocols import torque_error
from robodyn.simulation import simulate

#: noise seed of episode i: 1000 + i (the logs use 0 and 1)
EPISODE_NOISE_SEED = 1000
#: the seed of ``episode_excitations``
EPISODE_SEED = 7


def short_episodes(plant, count: int, seconds: float, quantum: float, noise: float) -> list[Dataset]:
    """``count`` random excitations of ``seconds`` s across the box, tracked by computed
    torque with the true model at 100 Hz and measured like the logs."""
    controller = ComputedTorque(plant)
    trajectories = episode_excitations(paper_box(), count, seconds, seed=EPISODE_SEED)
    return [measured(simulate(plant, t, controller, Tp=TP, T=seconds, progress=False), quantum, noise,
                     EPISODE_NOISE_SEED + i) for i, t in enumerate(trajectories)]


def lagrangian(args: argparse.Namespace, seed: int, flt, features: str = "raw") -> Lagrangian:
    """The benchmarked Lagrangian model (module docstring)."""
    return Lagrangian(hidden=(16,), hidden_potential=(32,), friction_law="viscous+coulomb",
                      coulomb_velocity=args.coulomb_velocity, features=features,
                      discretisation=args.discretisation, filter=flt, stride=args.stride,
                      lm=LMSettings(epochs=args.epochs, max_fail=25), seed=seed, progress=False)


def neural_row(label: str, model: Lagrangian, train, validation, test: Dataset, plant) -> tuple[str, list, str]:
    """Fit ``model`` and measure it on ``test``: (label, [torque % per joint, max skill], notes)."""
    started = time.perf_counter()
    model.fit(train, validation=validation)
    wall = time.perf_counter() - started
    result = torque_error(model, test, robot=plant)
    values = result["torque_rel_rms_pct"] + [float(np.max(skill(model, test)))]
    return label, values, f"{wall:.0f} | {model.n_iter_}"


def table(title: str, rows: list[tuple[str, list, str]], n: int) -> str:
    header = ["pipeline"] + [f"q{j + 1} %" for j in range(n)] + ["skill (max)", "fit s", "epochs"]
    lines = [f"**{title}**", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for label, values, notes in rows:
        cells = [f"{v:.2f}" for v in values[:n]] + [f"{values[n]:.3f}"]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {notes} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="s of each log (default 60)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="the networks' seeds (default 0)")
    parser.add_argument("--epochs", type=int, default=150, help="LM epoch limit (default 150)")
    parser.add_argument("--stride", type=int, default=6, help="fit every stride-th sample (default 6)")
    parser.add_argument("--episodes", type=int, default=52, help="fitted episodes (default 52)")
    parser.add_argument("--val-episodes", type=int, default=8, help="early-stopping episodes (default 8)")
    parser.add_argument("--episode-s", type=float, default=2.0, help="s of each episode (default 2)")
    parser.add_argument("--discretisation", choices=["zoh", "paper"], default="zoh",
                        help="of every row (default zoh)")
    parser.add_argument("--coulomb-velocity", type=float, default=0.01, help="v_c, rad/s (default 0.01)")
    parser.add_argument("--quick", action="store_true", help="no filter only, without the sin/cos row")
    parser.add_argument("--out", help="also write the Markdown here")
    args = parser.parse_args()
    start = time.perf_counter()
    plant, kinematics, excitations = setup()
    name, quantum, noise = LEVELS[1]
    log, test = (measured(simulate(plant, e, ComputedTorque(plant), Tp=TP, T=args.duration, progress=False),
                          quantum, noise, seed) for seed, e in enumerate(excitations))
    episodes = short_episodes(plant, args.episodes + args.val_episodes, args.episode_s, quantum, noise)
    fitted, validation = episodes[:args.episodes], episodes[args.episodes:]
    data = {"log": (log, None), "episodes": (fitted, validation), "episodes + log": (fitted + [log], validation)}
    out = [(f"Plant: PUMA 560 with armature, viscous and asymmetric Coulomb friction, {name}; held out: the "
            f"seed-1 log ({test.N} samples). Lagrangian: no URDF, hidden (16,), potential (32,), "
            f"viscous+coulomb (v_c {args.coulomb_velocity:g} rad/s), raw features unless said, stride "
            f"{args.stride}, at most {args.epochs} epochs; episodes: {args.episodes} + {args.val_episodes} "
            f"of {args.episode_s:g} s."), ""]
    rows: list[tuple[str, list, str]] = []
    d = args.discretisation
    filters = (("no filter", NONE), ("Butterworth 10 Hz", BUTTER10))
    for flabel, flt in filters[:1] if args.quick else filters:
        for what, (train, val) in data.items():
            for seed in args.seeds:
                model = lagrangian(args, seed, flt)
                rows.append(neural_row(f"{d}, {flabel}: Lagrangian on {what}, seed {seed}", model, train, val,
                                       test, plant))
                print(rows[-1], flush=True)
        if flt is NONE and not args.quick:
            for seed in args.seeds:
                model = lagrangian(args, seed, flt, features="trig")
                rows.append(neural_row(f"{d}, {flabel}: Lagrangian on episodes, sin/cos features, seed {seed}",
                                       model, fitted, validation, test, plant))
                print(rows[-1], flush=True)
        settings = {"discretisation": d, "filter": flt}
        rows += [(label, values, "– | –") for label, values in
                 row(f"{d}, {flabel}, sign, OLS", log, test, kinematics, plant, settings)]
    out += [table(f"Held-out torque error and skill, {name}", rows, plant.n), ""]
    out.append(f"(measured in {time.perf_counter() - start:.0f} s)")
    text = "\n".join(out)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
