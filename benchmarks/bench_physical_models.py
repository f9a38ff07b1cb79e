"""The PUMA 560 targets of the physically structured models, beside the paper's and the rigid body.

Units: SI and radians inside; the table shows skill (dimensionless), torque errors and M
errors in percent, closed-loop deviations in degrees, times in s, memory in MiB.

Run on demand (not in the test suite)::

    python benchmarks/bench_physical_models.py --seeds 0 1 2 --out /tmp/physical

Data (generated once into ``--out``/data, 120 s of motion in all, no URDF or parameter of
the robot given to any model):

- training: ``--episodes`` short excitations of ``--episode-s`` s (default 52 × 2 s) from
  :func:`robodyn.identification.episode_excitations` (seed 7, 3 harmonics, centres uniform in
  :func:`robodyn.identification.paper_box`, swing ≤ 60°, speed and acceleration limits
  0.9 × (2 rad/s, 10 rad/s²) × an intensity drawn in [``--intensity-min``, 1], default
  0.15), tracked by ``SlidingMode(robot, switching="saturation")``: the same data as
  ``robodyn excite --episodes 60 --period 2 --seed 7`` and ``robodyn simulate
  --controller smc-sat``, split 52 + 8;
- validation (early stopping): ``--val-episodes`` more of the same (default 8 × 2 s);
- held out, never seen: the paper's test trajectory (10 s, ``robodyn.paper.test_trajectory``)
  and a 10 s excitation from ``optimise_excitation`` (seed 100, 5 harmonics, period 10 s,
  in ``paper_box()``).

The Lagrangian model is fitted on torque (``--target``), with hidden widths 16 (L) and 32
(V), every 4th sample (``--stride``), 150 LM epochs, early stopping after 25 validation
failures; PDNIIM and PDIIM with widths 16 (L) and 32 (h or p); all with ``"zoh"``.

Figures per model kind and seed, on each held-out record, by ``robodyn.evaluate`` with
the true PUMA as the oracle: skill = one-step Qav / naive Qav per joint; torque error
100·‖τ̂−τ‖/‖τ‖ per joint; ‖M̂−M‖_F/‖M‖_F along the record (median, max); the SPD fraction of
M̂ at 10⁴ uniform random configurations of the box; the largest deviation (deg) over 10 s of
the model as the plant under the same controller and reference (closed loop); the largest
tracking error (deg) of the true robot under computed torque with the model, beside the
same with the true model; fit time (wall and CPU, one BLAS thread) and the peak of memory
traced during the fit (tracemalloc). Medians over seeds.

NIIM and IIM are fitted on the same episodes (their ``fit`` takes a list: q̇ and γ within
each episode). The rigid-body model (kinematics given, not parameters) is fitted on the
first 10 s optimised excitation, which identifies it.
"""

from __future__ import annotations

import argparse
import json
import time
import tracemalloc
from pathlib import Path

import numpy as np

import robodyn as rd
from robodyn.identification import episode_excitations, optimise_excitation, paper_box
from robodyn.models.cholesky import PDIIM, PDNIIM
from robodyn.models.lagrangian import Lagrangian

ROBOT = rd.robots.puma560()
BOX = paper_box()
CONTROLLER = rd.SlidingMode(ROBOT, switching="saturation")


# -- data -------------------------------------------------------------------------------------------
def make_data(folder: Path, episodes: int, val_episodes: int, episode_s: float, intensity_min: float = 1.0):
    """Training and validation episodes (robodyn's ``episode_excitations``, seed 7: what
    ``robodyn excite --episodes K --period 2 --seed 7`` writes), and the held-out records."""
    folder.mkdir(parents=True, exist_ok=True)

    def record(name, make):
        path = folder / f"{name}.npz"
        if not path.exists():
            make().save(path)
        return rd.load_dataset(path)

    trajectories = episode_excitations(BOX, episodes + val_episodes, episode_s, seed=7, harmonics=3,
                                       intensity_min=intensity_min)
    short = [record(f"short_{i}", lambda t=t: rd.simulate(ROBOT, t, CONTROLLER, T=episode_s, progress=False,
                                                          meta={"controller_name": "smc-sat"}))
             for i, t in enumerate(trajectories)]
    held_traj, _ = optimise_excitation(ROBOT, BOX, harmonics=5, period=10.0, starts=4, seed=100, time_budget=20.0)
    first_traj, _ = optimise_excitation(ROBOT, BOX, harmonics=5, period=10.0, starts=4, seed=0, time_budget=20.0)
    meta = {"controller_name": "smc-sat"}
    held_out = {
        "paper_test": record("paper_test", lambda: rd.simulate(ROBOT, rd.paper.test_trajectory(), CONTROLLER,
                                                               progress=False, meta=meta)),
        "excitation_100": record("excitation_100", lambda: rd.simulate(ROBOT, held_traj, CONTROLLER, T=10.0,
                                                                       progress=False, meta=meta)),
    }
    rigid_data = record("excitation_0", lambda: rd.simulate(ROBOT, first_traj, CONTROLLER, T=10.0, progress=False))
    return short[:episodes], short[episodes:], held_out, rigid_data


# -- figures ------------------------------------------------------------------------------------------
def figures(model, data) -> dict:
    """The held-out figures, by robodyn's own evaluation (every protocol, the true PUMA as the oracle)."""
    scores = rd.evaluate(model, data, robot=ROBOT, free_run=False, closed_loop=True, computed_torque=True)
    m_error = scores["inertia"]["data"]["rel_frobenius_error"]
    loop, control = scores.get("closed_loop", {}), scores.get("control", {})
    diverged = loop.get("diverged_at_s")
    return {"skill": scores["skill"], "torque_pct": scores["torque_rel_rms_pct"],
            "M_median_pct": 100 * m_error["median"], "M_max_pct": 100 * m_error["max"],
            "closed_loop_deg": "diverged" if diverged is not None else loop.get("max_deviation_deg"),
            "computed_torque_deg": control.get("model", {}).get("max_error_deg"),
            "computed_torque_true_deg": control.get("true_model", {}).get("max_error_deg")}


def spd_fraction(model, count=10_000, seed=0) -> float:
    q_min, q_max, _, _ = BOX.arrays()
    q = np.random.default_rng(seed).uniform(q_min, q_max, (count, ROBOT.n))
    with np.errstate(all="ignore"):
        M = model.inertia(q)
        finite = np.all(np.isfinite(M), axis=(1, 2))
        symmetric = np.linalg.norm(M - M.transpose(0, 2, 1), axis=(1, 2)) <= 1e-8 * np.linalg.norm(M, axis=(1, 2))
        smallest = np.full(count, -np.inf)
        smallest[finite] = np.linalg.eigvalsh(0.5 * (M[finite] + M[finite].transpose(0, 2, 1)))[:, 0]
    return float(np.mean(finite & symmetric & (smallest > 0)))


def traced_fit(fit):
    """``fit()`` with its wall and CPU times (s; the CPU time is what a machine shared with
    other jobs does not inflate) and the peak of memory traced meanwhile (MiB)."""
    tracemalloc.start()
    started, cpu = time.perf_counter(), time.process_time()
    model = fit()
    elapsed, cpu = time.perf_counter() - started, time.process_time() - cpu
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return model, elapsed, cpu, peak


# -- the run ------------------------------------------------------------------------------------------
def kinds(settings: dict):
    common = dict(discretisation="zoh", stride=settings["stride"],
                  lm=rd.LMSettings(epochs=settings["epochs"], max_fail=settings["max_fail"]))
    return {
        "Lagrangian": lambda s: Lagrangian(seed=s, **common, **settings["lagrangian"]),
        "PDNIIM": lambda s: PDNIIM(seed=s, **common, **settings["cholesky"]),
        "PDIIM": lambda s: PDIIM(seed=s, **common, **settings["cholesky"]),
        "NIIM": lambda s: rd.NIIM(seed=s, epochs=settings["paper_epochs"]),
        "IIM": lambda s: rd.IIM(seed=s, epochs=settings["paper_epochs"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", type=Path, default=Path("physical-models"))
    parser.add_argument("--episodes", type=int, default=52)
    parser.add_argument("--val-episodes", type=int, default=8)
    parser.add_argument("--episode-s", type=float, default=2.0)
    parser.add_argument("--intensity-min", type=float, default=0.15,
                        help="episodes' speed/acceleration limits scaled by U(intensity_min, 1)")
    parser.add_argument("--epochs", type=int, default=150)
    parser.add_argument("--stride", type=int, default=4)
    parser.add_argument("--paper-validation", action=argparse.BooleanOptionalAction, default=True,
                        help="early stopping for NIIM/IIM on the validation episodes (default on)")
    parser.add_argument("--target", choices=["torque", "acceleration"], default="torque",
                        help="the Lagrangian model's fitted quantity")
    parser.add_argument("--paper-epochs", type=int, default=None, help="NIIM/IIM epoch limit (default theirs, 1000)")
    parser.add_argument("--kinds", nargs="+", default=["Lagrangian", "PDNIIM", "PDIIM", "NIIM", "IIM", "RigidBody"])
    args = parser.parse_args()
    settings = {"epochs": args.epochs, "stride": args.stride, "max_fail": 25, "paper_epochs": args.paper_epochs,
                "lagrangian": {"hidden": (16,), "hidden_potential": (32,), "target": args.target},
                "cholesky": {"hidden": (16,), "hidden_bias": (32,)}}
    train, val, held_out, rigid_data = make_data(args.out / "data", args.episodes, args.val_episodes, args.episode_s,
                                                 args.intensity_min)
    seconds = sum(d.N * d.Tp for d in train + val)
    print(f"data: {len(train)} + {len(val)} episodes, {seconds:.0f} s of motion", flush=True)
    makers = kinds(settings)
    results: dict = {"settings": {**settings, "episodes": args.episodes, "val_episodes": args.val_episodes,
                                  "episode_s": args.episode_s, "intensity_min": args.intensity_min,
                                  "motion_s": seconds}, "runs": {}}
    for kind in args.kinds:
        for seed in ([0] if kind == "RigidBody" else args.seeds):
            if kind == "RigidBody":
                fit = lambda: rd.models.rigid_body.RigidBody(robot="puma560", discretisation="zoh").fit(rigid_data)  # noqa: E731
            elif kind in ("NIIM", "IIM"):
                fit = lambda: makers[kind](seed).fit(train, val if args.paper_validation else None)  # noqa: E731
            else:
                fit = lambda: makers[kind](seed).fit(train, validation=val)  # noqa: E731
            model, elapsed, cpu, peak = traced_fit(fit)
            run = {"fit_s": elapsed, "fit_cpu_s": cpu, "peak_MiB": peak, "spd_fraction": spd_fraction(model),
                   "epochs": np.asarray(getattr(model, "n_iter_", 0)).tolist(),
                   "held_out": {name: figures(model, data) for name, data in held_out.items()}}
            results["runs"][f"{kind}/{seed}"] = run
            print(kind, seed, json.dumps(run), flush=True)
            (args.out / "results.json").write_text(json.dumps(results, indent=1))
    (args.out / "report.md").write_text(table(results))
    print(table(results))


def _median(values):
    return np.median(np.asarray(values, dtype=float), axis=0)


def _ct(figs) -> str:
    model = [f.get("computed_torque_deg") for f in figs]
    true = [f.get("computed_torque_true_deg") for f in figs]
    if any(m is None for m in model) or any(t is None for t in true):
        return "n/a"
    return f"{_median([max(m) for m in model]):.3f} / {_median([max(t) for t in true]):.3f}"


def table(results: dict) -> str:
    """Medians over seeds, one row per kind and held-out record."""
    runs = results["runs"]
    lines = ["| model | record | skill q1..q6 | torque % q1..q6 | M med/max % | SPD | closed loop ° (max) "
             "| CT ° model / true | fit s (CPU s) | MiB |", "|---|---|---|---|---|---|---|---|---|---|"]
    for kind in dict.fromkeys(k.split("/")[0] for k in runs):
        mine = [v for k, v in runs.items() if k.split("/")[0] == kind]
        for record in mine[0]["held_out"]:
            figs = [m["held_out"][record] for m in mine]
            loops = [f["closed_loop_deg"] for f in figs]
            loop = (f"{_median([max(x) for x in loops]):.3f}" if all(isinstance(x, list) for x in loops)
                    else "diverged ({}/{})".format(sum(not isinstance(x, list) for x in loops), len(loops)))
            lines.append(
                f"| {kind} ({len(mine)} seeds) | {record} | "
                + " ".join(f"{v:.3g}" for v in _median([f["skill"] for f in figs])) + " | "
                + " ".join(f"{v:.3g}" for v in _median([f["torque_pct"] for f in figs])) + " | "
                + f"{_median([f['M_median_pct'] for f in figs]):.2f} / {_median([f['M_max_pct'] for f in figs]):.2f} | "
                + f"{_median([m['spd_fraction'] for m in mine]):.4f} | {loop} | "
                + f"{_ct(figs)} | "
                + f"{_median([m['fit_s'] for m in mine]):.0f} ({_median([m.get('fit_cpu_s', np.nan) for m in mine]):.0f})"
                + f" | {_median([m['peak_MiB'] for m in mine]):.0f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
