"""The PUMA 560 targets of the physically structured models, beside the paper's and the rigid body.

Units: SI and radians inside; the table shows skill (dimensionless), torque errors and M
errors in percent, closed-loop deviations in degrees, times in s, memory in MiB.

Run on demand (not in the test suite)::

    python benchmarks/bench_physical_models.py --seeds 0 1 2 --out /tmp/physical

Data (generated once into ``--out``/data, 120 s of motion in all, no URDF or parameter of
the robot given to any model):

- training: ``--episodes`` short excitations of ``--episode-s`` s (default 52 × 2 s), each a
  random 3-harmonic Fourier trajectory whose centre is drawn uniformly in
  :func:`robodyn.identification.paper_box` (60° peak-to-peak at most), its speed and
  acceleration limits 0.9 × (2 rad/s, 10 rad/s²) scaled by an intensity drawn uniformly in
  [``--intensity-min``, 1] (default 0.15: slow episodes make the wrist's small gravity a
  larger share of its torque), tracked by ``SlidingMode(robot, switching="saturation")``;
- validation (early stopping): ``--val-episodes`` more of the same (default 8 × 2 s);
- held out, never seen: the paper's test trajectory (10 s, ``robodyn.paper.test_trajectory``)
  and a 10 s excitation from ``optimise_excitation`` (seed 100, 5 harmonics, period 10 s,
  in ``paper_box()``).

The Lagrangian model is fitted on torque (``--target``), with hidden widths 16 (L) and 32
(V), every 4th sample (``--stride``), 150 LM epochs, early stopping after 25 validation
failures; PDNIIM and PDIIM with widths 16 (L) and 32 (h or p); all with ``"zoh"``.

Figures per model kind and seed, on each held-out record: skill = one-step Qav / naive Qav
per joint; torque error 100·‖τ̂−τ‖/‖τ‖ per joint; ‖M̂−M‖_F/‖M‖_F along the record (median,
max); the SPD fraction of M̂ at 10⁴ uniform random configurations of the box; the largest
deviation (deg) over 10 s of the model as the plant under the same controller and
reference (an adapter plant, forward_dynamics = solve(M̂, τ − bias)); fit time (wall, one
BLAS thread) and the peak of memory traced during the fit (tracemalloc). Medians over seeds.

NIIM and IIM are fitted on the same episodes: their ``fit`` takes one record, and joining
the episodes into one would put a γ(k) of ~10⁴ rad/s² at every seam, so
:func:`fit_structured_on_episodes` builds their problem per episode with robodyn's own
problem builder and trains it as ``fit`` does. The rigid-body model (kinematics given, not
parameters) is fitted on the first 10 s optimised excitation, which identifies it.
"""

from __future__ import annotations

import argparse
import json
import time
import tracemalloc
from pathlib import Path

import numpy as np

import robodyn as rd
from robodyn.discretisation import torque_input, velocity
from robodyn.evaluation import naive_prediction, quality_indexes
from robodyn.identification import FourierTrajectory, fourier_basis, optimise_excitation, paper_box
from robodyn.models.cholesky import PDIIM, PDNIIM
from robodyn.models.lagrangian import Lagrangian

ROBOT = rd.robots.puma560()
BOX = paper_box()
CONTROLLER = rd.SlidingMode(ROBOT, switching="saturation")


# -- data -------------------------------------------------------------------------------------------
def short_excitation(rng: np.random.Generator, T: float, harmonics: int = 3,
                     swing: float = np.deg2rad(60.0), intensity: float = 1.0) -> FourierTrajectory:
    """A random periodic excitation of period T around a centre drawn uniformly in the box,
    its speed and acceleration limits scaled by ``intensity`` (≤ 1)."""
    q_min, q_max, qd_max, qdd_max = BOX.arrays()
    qd_max, qdd_max = intensity * qd_max, intensity * qdd_max
    C = rng.standard_normal((2 * harmonics, ROBOT.n))
    Bq, Bqd, Bqdd = fourier_basis(np.arange(512) * T / 512, harmonics, T)
    osc = Bq @ C
    lo, hi = osc.min(0), osc.max(0)
    width = np.minimum(swing, 0.9 * (q_max - q_min))
    s = np.minimum.reduce([width / (hi - lo), 0.9 * qd_max / np.abs(Bqd @ C).max(0),
                           0.9 * qdd_max / np.abs(Bqdd @ C).max(0)])
    r = s * (hi - lo)
    centre = rng.uniform(q_min + r / 2, q_max - r / 2)
    return FourierTrajectory.from_coefficients(T, centre - s * (hi + lo) / 2, C * s)


def make_data(folder: Path, episodes: int, val_episodes: int, episode_s: float, intensity_min: float = 1.0):
    """Training and validation episodes, and the held-out records with their references.

    Episode i's speed and acceleration limits are scaled by an intensity drawn uniformly in
    [intensity_min, 1]: slow episodes make gravity a larger share of the torque."""

    def episode(i: int):
        rng = np.random.default_rng([7, i])
        intensity = rng.uniform(intensity_min, 1.0) if intensity_min < 1 else 1.0
        return rd.simulate(ROBOT, short_excitation(rng, episode_s, intensity=intensity), CONTROLLER,
                           T=episode_s, progress=False)

    folder.mkdir(parents=True, exist_ok=True)

    def record(name, make):
        path = folder / f"{name}.npz"
        if not path.exists():
            make().save(path)
        return rd.load_dataset(path)

    short = [record(f"short_{i}", lambda i=i: episode(i)) for i in range(episodes + val_episodes)]
    held_traj, _ = optimise_excitation(ROBOT, BOX, harmonics=5, period=10.0, starts=4, seed=100, time_budget=20.0)
    first_traj, _ = optimise_excitation(ROBOT, BOX, harmonics=5, period=10.0, starts=4, seed=0, time_budget=20.0)
    held_out = {
        "paper_test": (rd.paper.test_trajectory(), record("paper_test", lambda: rd.simulate(
            ROBOT, rd.paper.test_trajectory(), CONTROLLER, progress=False))),
        "excitation_100": (held_traj, record("excitation_100", lambda: rd.simulate(
            ROBOT, held_traj, CONTROLLER, T=10.0, progress=False))),
    }
    rigid_data = record("excitation_0", lambda: rd.simulate(ROBOT, first_traj, CONTROLLER, T=10.0, progress=False))
    return short[:episodes], short[episodes:], held_out, rigid_data


# -- the paper's models on episodes -------------------------------------------------------------------
def fit_structured_on_episodes(model, episodes, validation=None):
    """``model`` (NIIM or IIM) fitted on several episodes, γ formed within each: the problem of
    every episode from robodyn's builder (one scaling, fitted on all), joined, trained as
    ``StructuredModel.fit`` trains it."""
    from robodyn.models.problem import NetworkProblem, build_problem, discrete_signals, fit_scaling
    from robodyn.models.training import JointProgress, train_problems

    options = dict(target=model.target_name, hidden=tuple(model.hidden), activation=model.activation,
                   chunk_size=model.chunk_size, discretisation=model.discretisation)

    def joined(data, scaling):
        parts = [build_problem(d, scaling=scaling, **options) for d in data]
        chunks, offset = [], 0
        for part in parts:
            for sl, inputs in part.problem._chunks:
                chunks.append((slice(sl.start + offset, sl.stop + offset), inputs))
            offset += part.problem.n_samples
        target = np.hstack([p.problem.target for p in parts])
        return parts[0].network, NetworkProblem(parts[0].network, None, None, None, target, model.chunk_size,
                                                False, _chunks=chunks)

    signals = [discrete_signals(d, model.discretisation) for d in episodes]
    stack = {k: np.vstack([getattr(s, k) for s in signals]) for k in ("q_k", "q_prev", "gamma", "tau")}
    u, y = (stack["gamma"], stack["tau"]) if model.target_name == "tau" else (stack["tau"], stack["gamma"])
    scaling = fit_scaling(stack["q_k"], stack["q_prev"], u, y, bool(model.scaling))
    network, problem = joined(episodes, scaling)
    vproblem = None if validation is None else joined(validation, scaling)[1]
    w0 = network.initial_weights(np.random.default_rng(model.seed))
    settings = model.lm_settings()
    started = time.perf_counter()
    with JointProgress(network.n_out, settings.epochs, model.kind, False) as progress:
        result = train_problems(problem, w0, settings, vproblem, progress=progress.update)
    model.network_, model.weights_scaled_ = network, result.w
    model.weights_ = network.fold_scaling(result.w, **scaling)
    model.scaling_ = {k: np.asarray(v).tolist() for k, v in scaling.items()}
    model.n_, model.Tp_ = episodes[0].n, episodes[0].Tp
    model.n_iter_, model.stop_reason_ = np.asarray(result.n_epochs), tuple(result.stop_reason)
    model.loss_, model.loss_history_ = np.asarray(result.loss), np.asarray(result.loss_history)
    model.fit_time_, model.training_data_meta_ = time.perf_counter() - started, {}
    return model


# -- figures ------------------------------------------------------------------------------------------
class AdapterPlant:
    """An identified model as the plant: q̈ = solve(M̂(q), τ − bias(q, q̇))."""

    def __init__(self, model):
        self.model, self.n = model, ROBOT.n

    def forward_dynamics(self, q, qd, tau):
        return np.linalg.solve(self.model.inertia(q), tau - self.model.bias(q, qd))

    def describe(self):
        return {"name": "identified", "kind": self.model.kind}


def figures(model, reference, data, closed_loop=True) -> dict:
    d = getattr(model, "discretisation", "paper")
    with np.errstate(all="ignore"):
        ours = quality_indexes(model.predict(data), data.q[2:])["Qav_deg"]
        naive = quality_indexes(naive_prediction(data), data.q[2:])["Qav_deg"]
        q, qd, gamma, tau = data.q[1:-1], velocity(data.q, data.Tp, d), data.gamma(), torque_input(data.tau, d)
        M_hat = model.inertia(q)
        tau_hat = np.einsum("kij,kj->ki", M_hat, gamma) + model.bias(q, qd)
        M = ROBOT.inertia(q)
        m_error = np.linalg.norm(M_hat - M, axis=(1, 2)) / np.linalg.norm(M, axis=(1, 2))
    out = {"skill": (np.array(ours) / np.array(naive)).tolist(),
           "torque_pct": (100 * np.linalg.norm(tau_hat - tau, axis=0) / np.linalg.norm(tau, axis=0)).tolist(),
           "M_median_pct": 100 * float(np.median(m_error)), "M_max_pct": 100 * float(np.max(m_error))}
    if closed_loop:
        try:
            with np.errstate(all="ignore"):
                run = rd.simulate(AdapterPlant(model), reference, CONTROLLER, T=data.N * data.Tp, progress=False)
            deviation = np.rad2deg(np.abs(run.q - data.q).max(axis=0))
            out["closed_loop_deg"] = deviation.tolist() if np.all(np.isfinite(deviation)) else "diverged"
        except (rd.RobodynError, np.linalg.LinAlgError, FloatingPointError) as exc:
            out["closed_loop_deg"] = f"diverged ({' '.join(str(exc).split())[:60]})"
    return out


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
                fit = lambda: fit_structured_on_episodes(  # noqa: E731
                    makers[kind](seed), train, val if args.paper_validation else None)
            else:
                fit = lambda: makers[kind](seed).fit(train, validation=val)  # noqa: E731
            model, elapsed, cpu, peak = traced_fit(fit)
            run = {"fit_s": elapsed, "fit_cpu_s": cpu, "peak_MiB": peak, "spd_fraction": spd_fraction(model),
                   "epochs": np.asarray(getattr(model, "n_iter_", 0)).tolist(),
                   "held_out": {name: figures(model, ref, data) for name, (ref, data) in held_out.items()}}
            results["runs"][f"{kind}/{seed}"] = run
            print(kind, seed, json.dumps(run), flush=True)
            (args.out / "results.json").write_text(json.dumps(results, indent=1))
    (args.out / "report.md").write_text(table(results))
    print(table(results))


def _median(values):
    return np.median(np.asarray(values, dtype=float), axis=0)


def table(results: dict) -> str:
    """Medians over seeds, one row per kind and held-out record."""
    runs = results["runs"]
    lines = ["| model | record | skill q1..q6 | torque % q1..q6 | M med/max % | SPD | closed loop ° (max) "
             "| fit s (CPU s) | MiB |", "|---|---|---|---|---|---|---|---|---|"]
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
                + f"{_median([m['fit_s'] for m in mine]):.0f} ({_median([m.get('fit_cpu_s', np.nan) for m in mine]):.0f})"
                + f" | {_median([m['peak_MiB'] for m in mine]):.0f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
