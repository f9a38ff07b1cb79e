"""The reproduction's second part: identification that generalises, measured beyond one step.

Units: SI/rad inside; errors reported in degrees, torque errors in percent, times in s.

For the PUMA 560 (``docs/paper.md``, findings 4–8):

1. two excitations optimised for the condition number of the base regressor within the
   union of Table 1's boxes (|q̇| ≤ 2 rad/s, |q̈| ≤ 10 rad/s²): one to train on (two
   periods, 20 s), one held out (another seed, one period), beside the condition numbers
   of the paper's training line and of the random starts;
2. both simulated under the smooth (``smc-sat``) and the chattering (``smc-sign``) sliding
   mode controller, with the paper's test trajectory beside them;
3. every model kind (the paper's NIIM and IIM, the rigid-body least-squares model) trained
   on the excitation with both discretisations (``paper``: τ(k); ``zoh``: (τ(k−1) + τ(k))/2),
   the networks over seeds; the physically structured networks (Lagrangian, PDNIIM,
   PDIIM: :mod:`robodyn.models`) trained on what they need to generalise, ``episodes``
   short random excitations across the box (:func:`robodyn.identification.episode_excitations`,
   2 s each, 104 s of motion by default) with ``val_episodes`` more for early stopping,
   under the first controller only and with "zoh" only (their default; each fit costs a
   minute, so the Lagrangian model runs ``seeds`` seeds and the PD forms ``pd_seeds``);
4. every model evaluated on ``paper-test`` and the held-out excitation with every protocol of
   :func:`robodyn.evaluation.evaluate` (one-step skill, torque error, free run, closed loop,
   computed torque, inertia), beside the naive and oracle floors. The multi-step protocols
   (free run, closed loop, computed torque) run for the first seed of the networks only:
   they cost seconds per run, and the one-step figures show the spread over seeds.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .. import protocols
from ..control import controller_from_name
from ..errors import SettingsError
from ..evaluation import evaluate, naive_prediction, oracle_prediction, quality_indexes
from ..lm import LMSettings
from ..models import IIM, NIIM, model_class
from ..models.rigid_body import RigidBody
from ..paper import TP, test_trajectory, train_trajectory
from ..parallel import parallel_map
from ..simulation import simulate

__all__ = ["BeyondSettings", "run_beyond"]

CONTROLLERS = ("smc-sat", "smc-sign")
DISCRETISATIONS = ("paper", "zoh")
KINDS = ("NIIM", "IIM", "RigidBody", "Lagrangian", "PDNIIM", "PDIIM")
#: The kinds trained on the episodes (the others on the optimised excitation).
EPISODE_KINDS = ("Lagrangian", "PDNIIM", "PDIIM")
TESTS = ("paper-test", "held-out excitation")


@dataclass(frozen=True)
class BeyondSettings:
    """Everything needed to rerun the second part.

    Parameters
    ----------
    seeds : int
        Training seeds of the networks (the rigid-body fit has none).
    epochs : int
        Levenberg–Marquardt epochs of the networks.
    excitation_seed, held_out_seed : int
        Seeds of the two excitations.
    harmonics : int
        Harmonics per joint of the excitations.
    period : float
        Period of the excitations, s.
    train_periods : int
        Periods of the training excitation that are simulated.
    starts : int
        Optimiser starts per excitation.
    time_budget : float or None
        Wall time per excitation, s; None (the default): every start runs, so the result
        does not depend on the machine's speed.
    test_duration : float
        Simulated time of each test set (paper-test and the held-out excitation), s.
    controllers, discretisations, kinds : tuple of str
        What is compared (default: all of them).
    episodes, val_episodes : int
        Training and validation episodes of the physically structured kinds.
    episode_period : float
        Duration of each episode, s.
    episode_seed : int
        Seed of the episodes' random excitations.
    neural_epochs, neural_stride : int
        LM epochs (with early stopping after 25 failures) and sample stride of those kinds.
    pd_seeds : int
        Training seeds of PDNIIM and PDIIM (the Lagrangian model runs ``seeds``).
    """

    seeds: int = 3
    epochs: int = 1000
    excitation_seed: int = 0
    held_out_seed: int = 1
    harmonics: int = 5
    period: float = 10.0
    train_periods: int = 2
    starts: int = 8
    time_budget: float | None = None
    test_duration: float = 10.0
    controllers: tuple[str, ...] = CONTROLLERS
    discretisations: tuple[str, ...] = DISCRETISATIONS
    kinds: tuple[str, ...] = KINDS
    episodes: int = 52
    val_episodes: int = 8
    episode_period: float = 2.0
    episode_seed: int = 7
    neural_epochs: int = 150
    neural_stride: int = 4
    pd_seeds: int = 1

    def __post_init__(self) -> None:
        for name in ("seeds", "epochs", "harmonics", "train_periods", "starts", "episodes", "val_episodes",
                     "neural_epochs", "neural_stride", "pd_seeds"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise SettingsError(f"BeyondSettings.{name} must be a positive integer, got {value!r}")
        budget_ok = self.time_budget is None or self.time_budget > 0
        if not (self.period > 0 and budget_ok and self.test_duration > 0 and self.episode_period > 0):
            raise SettingsError("BeyondSettings.period, time_budget, test_duration and episode_period must be "
                                "positive (s)")
        for name, known in (("controllers", CONTROLLERS), ("discretisations", DISCRETISATIONS), ("kinds", KINDS)):
            chosen = getattr(self, name)
            if not chosen or not set(chosen) <= set(known):
                raise SettingsError(f"BeyondSettings.{name} must be a non-empty subset of {list(known)}, got {chosen!r}")


def _excitations(robot, settings: BeyondSettings, n_jobs) -> tuple[dict, dict]:
    from ..identification import (  # deferred: it imports scipy.optimize and pinocchio; the second part only
        optimise_excitation, paper_box, structural_base, trajectory_condition_number)

    limits = paper_box()

    def optimise(seed: int):
        return optimise_excitation(robot, limits, harmonics=settings.harmonics, period=settings.period,
                                   starts=settings.starts, seed=seed, time_budget=settings.time_budget)

    (train, train_info), (held, held_info) = parallel_map(
        optimise, [settings.excitation_seed, settings.held_out_seed], n_jobs=n_jobs)
    base = structural_base(robot, limits)
    paper_cond = trajectory_condition_number(robot, train_trajectory(), base, np.arange(1000) * TP)
    info = {
        "matrix": "base regressor (rigid body, armature, viscous, Coulomb columns) sampled along one period, "
                  "1000 samples, SI units, no column scaling",
        "base_parameters": int(base.rank),
        "limits": limits.describe(),
        "train": {"seed": settings.excitation_seed, "condition_number": train_info.condition_number,
                  "random_start": train_info.start_condition_number, "wall_time_s": train_info.wall_time,
                  "starts": len(train_info.starts), "stopped": train_info.reason,
                  "trajectory": train.to_json_dict()},
        "held_out": {"seed": settings.held_out_seed, "condition_number": held_info.condition_number,
                     "random_start": held_info.start_condition_number, "wall_time_s": held_info.wall_time,
                     "starts": len(held_info.starts), "stopped": held_info.reason,
                     "trajectory": held.to_json_dict()},
        "paper_train_line": paper_cond,
    }
    return {"train": train, "held out excitation": held}, info


def _simulations(robot, trajectories: dict, settings: BeyondSettings, n_jobs) -> dict:
    controllers = settings.controllers
    cases = [(ctrl, "train", trajectories["train"], settings.train_periods * settings.period)
             for ctrl in controllers]
    cases += [(ctrl, "paper-test", test_trajectory(), settings.test_duration) for ctrl in controllers]
    cases += [(ctrl, "held-out excitation", trajectories["held out excitation"], settings.test_duration)
              for ctrl in controllers]

    if set(settings.kinds) & set(EPISODE_KINDS):
        from ..identification import episode_excitations, paper_box  # deferred: scipy.optimize, pinocchio

        count = settings.episodes + settings.val_episodes
        episodes = episode_excitations(paper_box(), count, settings.episode_period, seed=settings.episode_seed)
        cases += [(controllers[0], f"episode {i}", trajectory, settings.episode_period)
                  for i, trajectory in enumerate(episodes)]

    def run(case):
        ctrl, label, trajectory, duration = case
        return simulate(robot, trajectory, controller_from_name(ctrl, robot), Tp=TP, T=duration, progress=False,
                        meta={"controller_name": ctrl, "beyond": label})

    data: dict = {ctrl: {} for ctrl in controllers}
    for (ctrl, label, _, _), dataset in zip(cases, parallel_map(run, cases, n_jobs=n_jobs)):
        if label.startswith("episode "):
            part = "episodes" if int(label.split()[1]) < settings.episodes else "val episodes"
            data[ctrl].setdefault(part, []).append(dataset)
        else:
            data[ctrl][label] = dataset
    return data


def _make(kind: str, discretisation: str, seed: int, settings: BeyondSettings, robot):
    if kind == "RigidBody":
        return RigidBody(robot=robot, discretisation=discretisation)
    if kind in EPISODE_KINDS:
        return model_class(kind)(seed=seed, lm=LMSettings(epochs=settings.neural_epochs, max_fail=25),
                                 stride=settings.neural_stride, discretisation=discretisation, progress=False)
    cls = NIIM if kind == "NIIM" else IIM
    return cls(seed=seed, epochs=settings.epochs, discretisation=discretisation, progress=False)


def _summary(scores: dict) -> dict:
    """The figures of one evaluation that the tables show (JSON-ready)."""
    out: dict[str, Any] = {key: scores.get(key) for key in ("Qav_deg", "skill", "torque_rel_rms_pct", "spd_fraction")}
    inertia = scores.get("inertia")
    if inertia:
        out["M_rel_error_median"] = inertia["data"]["rel_frobenius_error"]["median"]
        out["M_rel_error_random_median"] = inertia["random"]["rel_frobenius_error"]["median"]
        out["M_spd_fraction_random"] = inertia["random"]["spd_fraction"]
    if "free_run" in scores:
        out["free_run_s"] = scores["free_run"]["time_to_threshold_s"]
    if "closed_loop" in scores:
        out["closed_loop_max_deg"] = scores["closed_loop"]["max_deviation_deg"]
        loop = scores.get("series", {}).get("closed_loop")
        if loop is not None:
            out["closed_loop_worst_series"] = worst_over_time(loop["t"], loop["error_deg"])
        out["closed_loop_diverged_at_s"] = scores["closed_loop"]["diverged_at_s"]
    if "control" in scores:
        out["computed_torque_max_deg"] = scores["control"]["model"]["max_error_deg"]
    return out


def worst_over_time(t, error_deg, points: int = 200) -> dict:
    """The worst joint's deviation against time, kept for the report's figure: ``t_s`` and
    ``deg`` (≤ ``points`` windows, each the largest |error| of its samples and joints; NaN
    once the run has diverged)."""
    error = np.abs(np.asarray(error_deg, dtype=float))
    error = error.reshape(len(error), -1)
    with np.errstate(invalid="ignore"):
        worst = np.where(np.all(np.isfinite(error), axis=1), np.max(error, axis=1), np.nan)
    width = max(1, -(-len(worst) // points))
    count = -(-len(worst) // width)
    padded = np.full(count * width, np.nan)
    padded[: len(worst)] = worst
    blocks = padded.reshape(count, width)
    t = np.asarray(t, dtype=float)[: len(worst)]
    with np.errstate(invalid="ignore"):
        peaks = [float(np.max(b)) if np.all(np.isfinite(b[: min(width, len(worst) - i * width)])) else float("nan")
                 for i, b in enumerate(blocks)]
    return {"t_s": t[::width].tolist(), "deg": peaks}


def _multi_step_floors(robot, dataset) -> dict:
    """The multi-step protocols with the true robot (the floors; the same for every model)."""
    reference, _ = protocols.reference_from_meta(dataset.meta, n=dataset.n)
    controller, _ = protocols.controller_from_meta(dataset.meta, robot)
    loop = protocols.closed_loop_floor(robot, dataset, reference, controller)
    control = protocols.computed_torque_tracking(robot, robot, reference, duration=float(dataset.t[-1] - dataset.t[0]),
                                                 Tp=dataset.Tp)
    return {"closed_loop_true_deg": loop["max_deviation_deg"],
            "computed_torque_true_deg": control["true_model"]["max_error_deg"],
            "pd_only_deg": control["pd_only"]["max_error_deg"]}


def _floors(robot, data: dict, settings: BeyondSettings) -> dict:
    """Per controller and test record: the naive floor's Qav, the oracle's of each
    discretisation and the multi-step protocols with the true robot."""
    floors: dict = {}
    for ctrl in settings.controllers:
        for test in TESTS:
            dataset = data[ctrl][test]
            q_true = dataset.q[2:]
            entry = {"naive": quality_indexes(naive_prediction(dataset), q_true)["Qav_deg"],
                     **_multi_step_floors(robot, dataset)}
            for d in DISCRETISATIONS:
                entry[f"oracle_{d}"] = quality_indexes(oracle_prediction(dataset, robot, d), q_true)["Qav_deg"]
            floors.setdefault(ctrl, {})[test] = entry
    return floors


def _tasks(settings: BeyondSettings) -> list[tuple]:
    """The fits, (controller, discretisation, kind, seed) each."""
    tasks = [(ctrl, d, kind, seed) for ctrl in settings.controllers for d in settings.discretisations
             for kind in settings.kinds if kind not in EPISODE_KINDS
             for seed in (range(settings.seeds) if kind != "RigidBody" else [0])]
    # the physically structured kinds first: they take longest, so the pool ends together
    return [(settings.controllers[0], "zoh", kind, seed) for kind in settings.kinds if kind in EPISODE_KINDS
            for seed in range(settings.seeds if kind == "Lagrangian" else settings.pd_seeds)] + tasks


def run_beyond(robot, settings: BeyondSettings, *, n_jobs=None, progress=None, stage=None) -> dict:
    """Run the second part; returns the ``beyond`` entry of ``results.json``.

    Parameters
    ----------
    robot : Robot
        The PUMA 560 (the plant and the true model of the floors).
    settings : BeyondSettings
    n_jobs : int, optional
        Worker processes (scikit-learn's convention); the results do not depend on it.
    progress : callable, optional
        ``progress(finished, total)`` as the fits finish (first called when they begin).
    stage : callable, optional
        ``stage(key, text)`` as each stage begins; keys ``"optimise two excitations"``,
        ``"simulate"``, ``"floors (the true robot, every protocol)"``, ``"fit and evaluate"``.
    """
    stage = stage or (lambda key, text=None: None)
    started = time.perf_counter()
    stage("optimise two excitations")
    trajectories, excitation = _excitations(robot, settings, n_jobs)
    stage("simulate")
    data = _simulations(robot, trajectories, settings, n_jobs)
    simulated = time.perf_counter()
    stage("floors (the true robot, every protocol)")

    floors = _floors(robot, data, settings)
    tasks = _tasks(settings)
    stage("fit and evaluate", f"fit and evaluate {len(tasks)} models")
    if progress:
        progress(0, len(tasks))

    def fit_and_evaluate(task):
        ctrl, d, kind, seed = task
        model = _make(kind, d, seed, settings, robot)
        if kind in EPISODE_KINDS:
            model.fit(data[ctrl]["episodes"], validation=data[ctrl]["val episodes"])
        else:
            model.fit(data[ctrl]["train"])
        full = seed == 0
        out = {"fit_time_s": model.fit_time_}
        for test in TESTS:
            scores = evaluate(model, data[ctrl][test], robot=robot, free_run=full, closed_loop=full,
                              computed_torque=full, floors=False, keep_series=full)
            out[test] = _summary(scores)
        return out

    outcomes = parallel_map(fit_and_evaluate, tasks, n_jobs=n_jobs,
                            poll=(lambda done: progress(done, len(tasks))) if progress else None)
    models: dict = {}
    for (ctrl, d, kind, seed), outcome in zip(tasks, outcomes):
        models.setdefault(ctrl, {}).setdefault(d, {}).setdefault(kind, []).append({"seed": seed, **outcome})
    return {
        "settings": asdict(settings),
        "excitation": excitation,
        "floors": floors,
        "models": models,
        "protocol": ("NIIM, IIM, RigidBody trained on the optimised excitation (two periods); Lagrangian, PDNIIM, "
                     "PDIIM on short random episodes across the box (settings.episodes, early stopping on "
                     "settings.val_episodes more), first controller, zoh; evaluated on paper-test and on a held-out "
                     "excitation; skill = Qav / naive Qav per joint; torque error 100·|τ̂ − τ|/|τ| per joint; M error "
                     "relative Frobenius, median along the data; free run: s until 1° of error; closed loop: largest "
                     "deviation (deg) with the model as the plant under the data's controller; computed torque: largest "
                     "tracking error (deg) of the true robot under computed torque with the model. Multi-step protocols "
                     "for seed 0 of the networks."),
        "timing_s": {"excite_and_simulate": simulated - started, "fit_and_evaluate": time.perf_counter() - simulated},
    }
