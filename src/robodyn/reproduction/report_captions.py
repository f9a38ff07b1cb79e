"""What the reproduction's figures show, in words: titles, captions, the seed a figure shows.

Units: as the figures draw them, angles in degrees, torques in N·m, times in s.

A figure of a trained network shows one run; the one shown is the *median seed*
(:func:`median_seed`), and its title, legend and caption say so. Each figure is described by
one entry (a JSON-ready dict), made before it is drawn:

``{"file": <PNG name>, "title": <figure title>, "caption": <one paragraph>, "seeds": {kind: seed} or None}``

``robodyn reproduce`` writes the list into ``results.json`` (key ``"figures"``) and lists it
in ``report.md`` (:func:`figures_markdown`), beside the provenance (:func:`environment_markdown`).
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import SettingsError

__all__ = ["dataset_figure", "environment_markdown", "figures_markdown", "median_seed", "predictions_figure"]


def _overall(run: dict, index: str) -> float:
    values = [float("nan") if v is None else float(v) for v in run[index]]
    mean = math.fsum(values) / len(values) if values else float("nan")
    return mean if math.isfinite(mean) else math.inf


def median_seed(runs: list[dict], index: str = "Qav_deg") -> int:
    """The seed of the median run of one model on one split.

    Parameters
    ----------
    runs : list of dict
        One entry per seed, each with ``"seed"`` and ``index`` (per-joint values, deg), as
        ``results.json`` holds them under ``robodyn/<kind>/<split>/seeds``.
    index : str
        The per-joint quality index to rank by (default the paper's Qav, deg).

    Returns
    -------
    int
        The seed whose joint-averaged ``index`` is the median of the runs'. With an even
        number of runs, the lower of the two middle ones (the mean of two runs, which is what
        ``numpy.median`` gives, is no run a figure could show); ties go to the lower seed; a
        run with a NaN or infinite value (a diverged fit) ranks last.

    Notes
    -----
    The tables print per-joint medians over the seeds; a figure shows all joints of one run,
    so its seed is chosen by the joints' average: on a given joint the run shown can differ
    from that joint's table entry.
    """
    if not runs:
        raise SettingsError("no runs to choose the median seed from; fix: train at least one seed")
    ranked = sorted(runs, key=lambda run: (_overall(run, index), int(run["seed"])))
    return int(ranked[(len(ranked) - 1) // 2]["seed"])


def _seed_range(runs: list[dict]) -> str:
    seeds = sorted(int(run["seed"]) for run in runs)
    if seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"seeds {seeds[0]}…{seeds[-1]}"
    return "seed " + str(seeds[0]) if len(seeds) == 1 else "seeds " + ", ".join(map(str, seeds))


def dataset_figure(split: str, controller: str, Tp: float, T: float) -> dict[str, Any]:
    """The entry of the paper's Fig. 2 for one split (:func:`robodyn.reproduction.report.plot_dataset`).

    Parameters
    ----------
    split : {"train", "test"}
    controller : str
        The controller's CLI name (e.g. ``"smc-sign"``).
    Tp, T : float
        Sampling period and simulated time, s.
    """
    return {
        "file": f"fig2_{split}.png",
        "title": f"paper-{split}, {controller} (cf. the paper's Fig. 2)",
        "caption": (f"The PUMA 560 simulated along paper-{split} under `{controller}` (Tp = {Tp:g} s, "
                    f"{T:g} s): per joint the measured q and the reference q_d (deg), the tracking error "
                    "q − q_d (deg; each panel's legend gives its largest |q − q_d|) and the controller's "
                    "torque τ (N·m); cf. the paper's Fig. 2. Simulation only: no model, no seed."),
        "seeds": None,
    }


def predictions_figure(split: str, runs: dict[str, list[dict]], *, floors: tuple[str, ...] = ("naive", "oracle"),
                       index: str = "Qav_deg") -> dict[str, Any]:
    """The entry of the one-step prediction figure of one split, naming the seed shown.

    Parameters
    ----------
    split : {"train", "test"}
    runs : dict
        Model kind -> its per-seed runs on this split (see :func:`median_seed`).
    floors : tuple of str
        The floors drawn beside the models.
    index : str
        The index the median seed is ranked by.

    Returns
    -------
    dict
        The figure's entry; ``"seeds"`` maps each kind to its median seed, and ``"labels"``
        each kind to its legend label.
    """
    seeds = {kind: median_seed(kind_runs, index) for kind, kind_runs in runs.items()}
    pool = "; ".join(f"{kind} {_seed_range(kind_runs)}" for kind, kind_runs in runs.items())
    shown = " and ".join(f"{kind} seed {seed}" for kind, seed in seeds.items())
    name = index.split("_")[0]
    return {
        "file": f"predictions_{split}.png",
        "title": (f"one-step prediction, paper-{split}: {shown} (each network's median seed "
                  f"by {name} averaged over the joints)"),
        "caption": (f"One-step prediction on paper-{split}: per joint the absolute one-step error "
                    f"|q̂(k+1) − q(k+1)| (deg, log scale; what lies below the floor marked on each axis is drawn "
                    f"at it) sample by sample (left) and its mean over 0.1 s windows (right), of {shown} over "
                    f"the {' and '.join(floors)} floors (wide, light lines). Each network is shown by its "
                    f"median seed: its runs ({pool}) ranked by {name} averaged over the joints on "
                    f"paper-{split}, the middle one (the lower middle one for an even number of runs). The "
                    "tables give per-joint medians, so on one joint the run drawn may differ from its entry."),
        "seeds": seeds,
        "labels": {kind: f"{kind} (median seed {seed})" for kind, seed in seeds.items()},
    }


def figures_markdown(figures: list[dict]) -> str:
    """The ``## Figures`` section: every figure written, by file, with its caption."""
    if not figures:
        return "## Figures\n\nNo figures were written."
    lines = ["## Figures", ""]
    for entry in figures:
        lines.append(f"- `{entry['file']}`: {entry['caption']}")
    return "\n".join(lines)


#: environment key -> how the provenance section names it
_ENVIRONMENT_LABELS = {"robodyn": "robodyn", "python": "Python", "numpy": "NumPy", "scipy": "SciPy",
                       "pinocchio": "Pinocchio", "matplotlib": "matplotlib", "platform": "platform"}


def environment_markdown(env: dict) -> str:
    """The ``## Provenance`` section from :func:`robodyn.reproduction.provenance.environment`'s dict."""
    commit = env.get("commit")
    if commit is None:
        where = "not known (not run from a git checkout of robodyn's source, or git unavailable)"
    else:
        dirty = env.get("dirty")
        state = {True: "with uncommitted changes to tracked files (dirty)", False: "clean"}.get(
            dirty, "state of the work tree unknown")
        where = f"`{commit}`, {state}"
    lines = ["## Provenance", "", f"- git commit: {where}"]
    for key, label in _ENVIRONMENT_LABELS.items():
        if key in env:
            lines.append(f"- {label}: {env[key] if env[key] is not None else 'not importable'}")
    return "\n".join(lines)
