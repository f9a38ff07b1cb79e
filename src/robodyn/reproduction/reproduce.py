"""The whole paper in one call: simulate, train NIIM and IIM over seeds, evaluate, report.

Units: SI/rad inside; Qav and Qmax in degrees, as Table 2 prints them.

Kept apart from :mod:`robodyn.paper` (the paper's constants) because this module runs the
experiment and writes files; the constants stay importable without any of that.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import interrupt, robots
from .._version import __version__
from ..control import controller_from_name
from ..errors import OutputError, SettingsError
from ..evaluation import evaluate, lagged_prediction, naive_prediction, oracle_prediction, quality_indexes
from ..io.atomic import atomic_write, check_name_length, check_writable
from ..io.meta import dumps_json
from ..models import IIM, NIIM
from ..paper import DURATION, TABLE2, TP, test_trajectory, train_trajectory
from ..parallel import parallel_map
from ..progress import progress_bar
from ..simulation import simulate
from .beyond import BeyondSettings, run_beyond
from .provenance import environment
from .report import INDEXES, SPLITS, plot_dataset, plot_predictions, report_markdown, table2_text
from .report_beyond import beyond_markdown
from .report_beyond_figures import beyond_figures, plot_beyond
from .report_captions import dataset_figure, predictions_figure
from .stages import StageLog

__all__ = ["ReproductionSettings", "reproduce"]

#: Agreement threshold, degrees, when the paper's IIM rows are compared with the error of
#: predicting q(k−1) (docs/paper.md, finding 2).
LAG_MATCH_TOL_DEG = 0.012


@dataclass(frozen=True)
class ReproductionSettings:
    """Everything needed to rerun the reproduction.

    Parameters
    ----------
    seeds : int
        Training seeds per model (0 … seeds−1).
    epochs : int
        Levenberg–Marquardt epoch limit (paper: 1000).
    controller : {"smc-sign", "smc-sat"}
        Sliding mode variant of the simulation.
    hidden : tuple of int
        Hidden widths of every sub-network (paper: (2,)).
    robot : str
        Plant name (paper: "puma560").
    beyond : BeyondSettings or None
        The second part (:mod:`robodyn.reproduction.beyond`: excitation, the rigid-body model, both
        discretisations and controllers, every protocol); None skips it.
    """

    seeds: int = 5
    epochs: int = 1000
    controller: str = "smc-sign"
    hidden: tuple[int, ...] = (2,)
    robot: str = "puma560"
    beyond: BeyondSettings | None = BeyondSettings()

    def __post_init__(self) -> None:
        if self.seeds < 1 or self.epochs < 1:
            raise SettingsError(f"seeds and epochs must be positive, got {self.seeds}, {self.epochs}")


def _median_and_runs(per_seed: list[dict]) -> dict:
    out = {}
    for index in INDEXES:
        runs = np.array([run[index] for run in per_seed])
        out[index] = np.median(runs, axis=0).tolist()
        out[f"{index}_min"] = runs.min(axis=0).tolist()
        out[f"{index}_max"] = runs.max(axis=0).tolist()
    out["seeds"] = per_seed
    return out


def _prepare(out_dir) -> tuple[Path, Path]:
    """The results folder (made if needed) and a fresh staging folder inside it."""
    out = Path(out_dir)
    check_name_length(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory; fix: pass a directory for the results")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the results directory ({exc.strerror}); "
                          "fix: choose a writable place") from None
    check_writable(out / "results.json")
    try:
        staging = Path(tempfile.mkdtemp(prefix=".incomplete-", dir=out))
    except OSError as exc:
        raise OutputError(f"{out}: cannot write into the results directory ({exc.strerror}); "
                          "fix: choose a writable place") from None
    return out, staging


def _publish(staging: Path, out: Path) -> None:
    """Move every file of ``staging`` into ``out`` (renames), ``results.json`` last."""
    names = sorted(p.name for p in staging.iterdir())
    names.sort(key=lambda name: name == "results.json")
    for name in names:
        os.replace(staging / name, out / name)
    staging.rmdir()


def reproduce(settings: ReproductionSettings, out_dir, *, progress: bool | None = None,
              n_jobs: int | None = None) -> dict:
    """Run the reproduction and write ``results.json``, ``report.md``, datasets and figures.

    Everything is written into a hidden staging folder inside ``out_dir`` first and moved
    into place at the end, ``results.json`` last: an interrupted run leaves the previous
    results as they were (and removes its staging folder).

    Parameters
    ----------
    settings : ReproductionSettings
    out_dir : path
        The results folder (created if needed).
    progress : bool, optional
        True: progress bars over the fits (on stderr); False: silence. Default (None): the
        bars where stderr is a terminal, else one line per stage on stderr with its elapsed
        time and an estimate of what is left (:mod:`robodyn.reproduction.stages`).
    n_jobs : int, optional
        Worker processes (scikit-learn's convention); the results do not depend on it.

    Returns
    -------
    dict
        ``{"results": <results.json content>, "table": <text table>}``. Besides the tables'
        keys, ``results.json`` holds ``"figures"`` (every PNG written: file, title, caption
        and, for the networks' figures, the median seed shown; see
        :mod:`robodyn.reproduction.report_captions`) and ``"environment"``
        (:func:`robodyn.reproduction.provenance.environment`).
    """
    out, staging = _prepare(out_dir)
    try:
        with interrupt.temporary(staging):  # removed even if a second signal ends the process
            outcome = _run(settings, staging, progress, n_jobs)
            interrupt.check()  # the moves into place are not cut short: stop before them or not at all
            _publish(staging, out)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    return outcome


#: Each stage's share, in percent, of a default run's time on 2 cores (the estimate of what is
#: left: :mod:`robodyn.reproduction.stages`), as measured on a quiet machine on 2026-12-25:
#: 2 s, 26 s, 1 s; 7 s, 3 s, 5 s, 321 s; 1 s of 365 s.
_PAPER_STAGES = (("paper: simulate train and test, score the floors", 0.6),
                 ("paper: train NIIM and IIM", 7.1), ("paper: figures", 0.3))
_BEYOND_STAGES = (("second part: optimise two excitations", 1.9), ("second part: simulate", 0.8),
                  ("second part: floors (the true robot, every protocol)", 1.4), ("second part: fit and evaluate", 87.6))
_LAST_STAGE = (("write results.json, report.md and figures", 0.3),)
#: The seeds of a default run, whose training the share above is
_DEFAULT_SEEDS = ReproductionSettings().seeds


def _stage_log(settings: ReproductionSettings, progress: bool | None) -> tuple[StageLog, bool]:
    """The stage lines and whether the bars show (see :func:`reproduce`'s ``progress``).

    The training's share grows with the fits: the shares above are a default run's (5 seeds),
    and with ``--seeds 1`` the estimate of what is left after the simulations was 2-3 times
    the time the run then took."""
    bars = progress if progress is not None else sys.stderr.isatty()
    (simulate_key, simulate_share), (train_key, train_share), figures = _PAPER_STAGES
    paper = ((simulate_key, simulate_share), (train_key, train_share * settings.seeds / _DEFAULT_SEEDS), figures)
    stages = paper + (_BEYOND_STAGES if settings.beyond is not None else ()) + _LAST_STAGE
    return StageLog(stages, prefix="robodyn reproduce", enabled=progress is None and not bars), bars


def _run(settings: ReproductionSettings, out: Path, progress: bool | None, n_jobs: int | None) -> dict:
    started = time.perf_counter()
    log, bars = _stage_log(settings, progress)
    log.start(_PAPER_STAGES[0][0])
    robot = robots.get(settings.robot)
    trajectories = {"train": train_trajectory(), "test": test_trajectory()}
    # every figure is described before it is drawn: report.md lists exactly these
    figures = [dataset_figure(split, settings.controller, TP, DURATION) for split in SPLITS]
    data = _simulate(robot, trajectories, settings, figures, out, n_jobs)
    simulated = time.perf_counter()
    floors, lagged_reference, floor_predictions = _floors(robot, trajectories, data)
    ours, fitted = _fit(settings, robot, data, log, bars, n_jobs)
    trained = time.perf_counter()
    # the figures of the networks show each kind's median seed on that split
    figures += [predictions_figure(split, {kind: ours[kind][split]["seeds"] for kind in ours}) for split in SPLITS]
    results = _results(settings, robot, trajectories, ours, floors, lagged_reference, figures,
                       {"simulate": simulated - started, "train_and_evaluate": trained - simulated})
    table = table2_text(results)
    log.start(_PAPER_STAGES[2][0])
    _plot_predictions(figures, fitted, data, floor_predictions, out, n_jobs)
    beyond_text = ""
    if settings.beyond is not None:
        results["beyond"] = _run_beyond(robot, settings.beyond, n_jobs, log, bars)
        beyond_text = beyond_markdown(results["beyond"])
        entries = beyond_figures(results["beyond"])
        figures += entries
        plot_beyond(results["beyond"], entries, out)
    log.start(_LAST_STAGE[0][0])
    _check_figures(figures, out)
    report = report_markdown(results, table, more=beyond_text)
    text = dumps_json(results, indent=2)
    atomic_write(out / "results.json", lambda f: f.write(text), text=True)
    atomic_write(out / "report.md", lambda f: f.write(report), text=True)
    log.finish()
    return {"results": results, "table": table}


def _simulate(robot, trajectories: dict, settings: ReproductionSettings, figures: list[dict], out: Path,
              n_jobs: int | None) -> dict:
    """The paper's train and test records (saved, and their figures drawn, as they come)."""
    def simulate_split(split: str):
        trajectory = trajectories[split]
        controller = controller_from_name(settings.controller, robot)
        # half a second each, run side by side: no progress bars to interleave
        dataset = simulate(robot, trajectory, controller, Tp=TP, T=DURATION, progress=False,
                           meta={"preset": f"paper-{split}", "controller_name": settings.controller})
        dataset.save(out / f"{split}.npz")
        entry = figures[SPLITS.index(split)]
        plot_dataset(dataset, trajectory, out / entry["file"], title=entry["title"])
        return dataset

    # the two simulations are independent: one process each where there are two cores
    return dict(zip(SPLITS, parallel_map(simulate_split, SPLITS, n_jobs=n_jobs)))


def _floors(robot, trajectories: dict, data: dict) -> tuple[dict, dict, dict]:
    """The naive, oracle and lagged floors of each split, the lag of the reference itself,
    and the floors' predictions (for the figures)."""
    floors: dict = {"naive": {}, "oracle": {}, "lagged": {}}
    lagged_reference = {}
    floor_predictions: dict = {}
    for split, dataset in data.items():
        q_true = dataset.q[2:]
        floor_predictions[split] = {"naive floor": naive_prediction(dataset),
                                    "oracle floor": oracle_prediction(dataset, robot)}
        floors["naive"][split] = quality_indexes(floor_predictions[split]["naive floor"], q_true)
        floors["oracle"][split] = quality_indexes(floor_predictions[split]["oracle floor"], q_true)
        floors["lagged"][split] = quality_indexes(lagged_prediction(dataset), q_true)
        # the same misalignment on the reference trajectory itself (no tracking error)
        q_ref = trajectories[split].evaluate(dataset.t)[0]
        lagged_reference[split] = quality_indexes(q_ref[:-2], q_ref[2:])
    return floors, lagged_reference, floor_predictions


def _fit(settings: ReproductionSettings, robot, data: dict, log: StageLog, bars: bool,
         n_jobs: int | None) -> tuple[dict, dict]:
    """Train NIIM and IIM over the seeds and score them: the medians and runs per kind and
    split, and the fitted models by (kind, seed)."""
    def fit_and_score(task: tuple) -> tuple:
        cls, seed = task
        # one process a fit: the fits themselves run side by side (here, or on a cluster's
        # workers, where a fit must not spread again); results do not depend on it
        model = cls(hidden=settings.hidden, epochs=settings.epochs, seed=seed, progress=False, n_jobs=1)
        model.fit(data["train"])
        runs = {}
        for split in SPLITS:
            scores = evaluate(model, data[split], robot=robot, free_run=False)
            runs[split] = {
                "seed": seed,
                "Qav_deg": scores["Qav_deg"],
                "Qmax_deg": scores["Qmax_deg"],
                "target_error": scores["target_error"],
                "condition_number": scores["condition_number"],
                "beats_naive_Qav": scores["beats_naive_Qav"],
                "fit_time_s": model.fit_time_,
                "n_epochs": model.n_iter_.tolist(),
                "stop_reason": list(model.stop_reason_),
                "warnings": scores["warnings"],
            }
        return model, runs

    # Every (model, seed) fit is independent: one per worker process. Whole fits in
    # parallel measured faster than splitting each fit's joints over the cores.
    tasks = [(cls, seed) for cls in (NIIM, IIM) for seed in range(settings.seeds)]
    log.start(_PAPER_STAGES[1][0], f"{_PAPER_STAGES[1][0]} ({len(tasks)} fits)")
    with progress_bar(total=len(tasks), desc="train NIIM and IIM", unit="fit", leave=False,
                      disable=not bars) as bar:
        def advance(finished: int) -> None:
            bar.update(finished - bar.n)
            log.advance(finished, len(tasks))

        outcomes = parallel_map(fit_and_score, tasks, n_jobs=n_jobs, poll=advance)
    ours: dict = {}
    fitted: dict = {}
    for (cls, seed), (model, runs) in zip(tasks, outcomes):
        fitted[cls.kind, seed] = model
        for split in SPLITS:
            ours.setdefault(cls.kind, {s: [] for s in SPLITS})[split].append(runs[split])
    ours = {kind: {split: _median_and_runs(per_split[split]) for split in SPLITS}
            for kind, per_split in ours.items()}
    return ours, fitted


def _results(settings: ReproductionSettings, robot, trajectories: dict, ours: dict, floors: dict,
             lagged_reference: dict, figures: list[dict], timing: dict) -> dict:
    """The content of ``results.json`` for the paper part."""
    lag_check = {"reference": _lag_check(lagged_reference), "measured": _lag_check(floors["lagged"]),
                 "lagged_reference": lagged_reference}
    return {
        "paper": TABLE2,
        "robodyn": ours,
        "floors": floors,
        "findings": {"iim_rows_equal_lagged_error": lag_check},
        "settings": {
            **dataclasses.asdict(settings),
            "Tp": TP,
            "T": DURATION,
            "robot": robot.describe(),
            "controller_settings": controller_from_name(settings.controller, robot).describe(),
            "trajectories": {split: tr.describe() for split, tr in trajectories.items()},
            "protocol": "one-step prediction, k = 1..N-2; Qav/Qmax in degrees (paper eqs. 17-19)",
            "robodyn_version": __version__,
            "python": platform.python_version(),
            "numpy": np.__version__,
        },
        "timing_s": timing,
        "figures": figures,
        "environment": environment(),
    }


def _plot_predictions(figures: list[dict], fitted: dict, data: dict, floor_predictions: dict, out: Path,
                      n_jobs: int | None) -> None:
    """The networks' figures (each kind's median seed beside the floors), one per split."""
    def plot_split(split: str) -> None:
        entry = figures[len(SPLITS) + SPLITS.index(split)]
        predictions = {entry["labels"][kind]: fitted[kind, seed].predict(data[split])
                       for kind, seed in entry["seeds"].items()}
        predictions.update(floor_predictions[split])
        plot_predictions(data[split], predictions, out / entry["file"], title=entry["title"])

    parallel_map(plot_split, SPLITS, n_jobs=n_jobs)


def _run_beyond(robot, settings: BeyondSettings, n_jobs: int | None, log: StageLog, bars: bool) -> dict:
    """The second part, its stages announced; its bar counts the finished fits only."""
    bar = None

    def stage(key: str, text: str | None = None) -> None:
        log.start(f"second part: {key}", None if text is None else f"second part: {text}")

    def advance(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:  # made when the fits begin: the stages before are not fits
            bar = progress_bar(total=total, desc="beyond the paper", unit="fit", leave=False, disable=not bars)
        bar.update(done - bar.n)
        log.advance(done, total)

    try:
        return run_beyond(robot, settings, n_jobs=n_jobs, progress=advance, stage=stage)
    finally:
        if bar is not None:
            bar.close()


def _check_figures(figures: list[dict], out: Path) -> None:
    """The figures listed are the PNG files written, no more and no fewer."""
    listed = sorted(entry["file"] for entry in figures)
    written = sorted(p.name for p in out.glob("*.png"))
    if listed != written:
        # robodyn's own inconsistency, not the user's: an internal error
        raise RuntimeError(f"{out}: the figures written {written} are not those described {listed}")


def _lag_check(lagged: dict) -> dict:
    """Compare the paper's IIM rows with the error of predicting q(k−1), entry by entry."""
    differences = {}
    within = total = 0
    for split in SPLITS:
        for index in INDEXES:
            paper = np.asarray(TABLE2["IIM"][split][index])
            ours = np.asarray(lagged[split][index])
            diff = np.abs(paper - ours)
            differences[f"{split}/{index}"] = diff.tolist()
            within += int(np.sum(diff <= LAG_MATCH_TOL_DEG))
            total += diff.size
    return {"tolerance_deg": LAG_MATCH_TOL_DEG, "entries_within": within, "entries": total,
            "abs_difference_deg": differences}
