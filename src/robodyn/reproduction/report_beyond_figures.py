"""The figures of the reproduction's second part (:mod:`robodyn.reproduction.beyond`): the skill of every
model kind per joint beside the floors, and the closed-loop deviation against time.

Units: skill dimensionless (Qav / naive Qav), deviations in degrees.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .report_plots import ERROR_CEILING_DEG, error_floor, mark_floor, pyplot, save

__all__ = ["beyond_figures", "plot_beyond"]


def beyond_figures(beyond: dict) -> list[dict]:
    """The figures' entries (file, title, caption, seeds) for ``results["figures"]``."""
    ctrl = next(iter(beyond["models"]))
    tests = " and ".join(beyond["floors"][ctrl])
    return [
        {"file": "beyond_skill.png", "seeds": None,
         "title": f"one-step skill per joint, controller {ctrl}: every model kind beside the floors",
         "caption": (f"One-step skill (Qav / naive Qav, log scale; below 1 beats the naive predictor) per joint "
                     f"on {tests} under the controller `{ctrl}`: each model kind and discretisation (median "
                     "over its seeds) as a marker, the oracle floor of each discretisation as a wide line "
                     "under them, the naive floor at 1.")},
        {"file": "beyond_closed_loop.png", "seeds": None,
         "title": f"closed loop, controller {ctrl}: the model as the plant, worst joint against time",
         "caption": (f"Closed loop on {tests} under the controller `{ctrl}`: the largest deviation over the "
                     "joints (deg, log scale, the peak of each window) of each model as the plant from the "
                     "record, against time, for seed 0 of the networks; the true robot's largest deviation "
                     f"(the floor) as a wide line; a run that diverged is drawn at {ERROR_CEILING_DEG:g}° "
                     "from then on.")},
    ]


def _medians(runs: list[dict], test: str, key: str) -> np.ndarray | None:
    values = [run[test][key] for run in runs if run.get(test, {}).get(key) is not None]
    if not values:
        return None
    return np.median(np.array([[np.nan if v is None else v for v in row] for row in values], dtype=float), axis=0)


def _skill_panel(ax, beyond: dict, ctrl: str, test: str) -> None:
    floor = beyond["floors"][ctrl][test]
    naive = np.asarray(floor["naive"], dtype=float)
    n = len(naive)
    joints = np.arange(1, n + 1)
    drawn = []
    for index, name in enumerate(k for k in floor if k.startswith("oracle_")):
        oracle = np.asarray(floor[name], dtype=float) / naive
        ax.step(joints, oracle, where="mid", lw=6, alpha=0.3, color=f"C{index}",
                label=f"oracle floor, {name[len('oracle_'):]}")
        drawn.append(oracle)
    ax.axhline(1.0, color="0.4", lw=1.2, ls="--", label="naive floor (1)")
    markers = "os^vDP*Xh"
    series = [(f"{kind}, {d}", _medians(runs, test, "skill"))
              for d, kinds in beyond["models"][ctrl].items() for kind, runs in kinds.items()]
    series = [(label, values) for label, values in series if values is not None]
    width = 0.6 / max(1, len(series))
    for index, (label, values) in enumerate(series):
        offset = (index - (len(series) - 1) / 2) * width
        ax.plot(joints + offset, values, ls="none", marker=markers[index % len(markers)], ms=5,
                color=f"C{index + 2}", label=label)
        drawn.append(values)
    ax.set_yscale("log")
    low = error_floor(drawn)
    top = max([1.0] + [float(np.nanmax(v[np.isfinite(v)])) for v in drawn if np.isfinite(v).any()])
    mark_floor(ax, low, top)
    ax.set_xticks(joints, [f"q{j}" for j in joints])
    ax.set_title(test)
    ax.set_ylabel("skill (Qav / naive Qav)")
    ax.grid(alpha=0.3, axis="y")


def _loop_panel(ax, beyond: dict, ctrl: str, test: str) -> None:
    floor_deg = float(np.max(beyond["floors"][ctrl][test]["closed_loop_true_deg"]))
    curves = []
    for d, kinds in beyond["models"][ctrl].items():
        for kind, runs in kinds.items():
            found = runs[0].get(test, {}).get("closed_loop_worst_series")
            if found:
                deg = np.array([np.nan if v is None else v for v in found["deg"]], dtype=float)
                curves.append((f"{kind}, {d}", np.asarray(found["t_s"], dtype=float), deg))
    low = error_floor([c[2] for c in curves] + [[floor_deg]])
    t_end = max([float(c[1][-1]) for c in curves if len(c[1])] + [1.0])
    ax.plot([0.0, t_end], [max(floor_deg, low)] * 2, lw=6, alpha=0.3, color="0.3", label="the true robot (floor)")
    for index, (label, t, deg) in enumerate(curves):
        shown = np.clip(np.nan_to_num(deg, nan=ERROR_CEILING_DEG), low, ERROR_CEILING_DEG)
        ax.plot(t, shown, lw=1.0, color=f"C{index + 2}", label=label)
    ax.set_yscale("log")
    mark_floor(ax, low, ERROR_CEILING_DEG)
    ax.set_title(test)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("worst joint |q − q_rec| (deg)")
    ax.grid(alpha=0.3)


def plot_beyond(beyond: dict, entries: list[dict], folder) -> None:
    """Draw the figures of :func:`beyond_figures` (``entries``) into ``folder``."""
    plt = pyplot()
    ctrl = next(iter(beyond["models"]))
    tests = list(beyond["floors"][ctrl])
    for entry, panel in zip(entries, (_skill_panel, _loop_panel)):
        fig, axes = plt.subplots(1, len(tests), figsize=(6 * len(tests) + 1, 4.8), squeeze=False)
        for ax, test in zip(axes[0], tests):
            panel(ax, beyond, ctrl, test)
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=min(len(handles), 4), fontsize=8, frameon=False)
        fig.suptitle(entry["title"])
        fig.subplots_adjust(left=0.07, right=0.98, top=0.86, bottom=0.22, wspace=0.22)
        save(fig, Path(folder) / entry["file"])
        plt.close(fig)
