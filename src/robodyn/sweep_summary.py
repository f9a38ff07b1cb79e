"""The summary of a sweep: median and range over seeds, per model kind and split.

Units: Qav and Qmax in degrees (as :func:`robodyn.evaluate` gives them), per joint.

``summary.json`` holds ``{"table": {kind: {split: {"Qav_deg": {"median": [n], "min": [n],
"max": [n], "per_seed": [[n] per seed]}, …, "seeds": [...]}, "Qmax_deg": {...}}}}, "cells": [names]}``; ``summary.md`` the
same as a table a person reads (each seed's mean over joints; their median and range).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .io.atomic import atomic_write
from .io.meta import dumps_json
from .sweep_spec import Cell

__all__ = ["format_summary", "summarise", "write_summary"]

_SPLITS = ("train", "validation")
_FIGURES = ("Qav_deg", "Qmax_deg")


def summarise(results: list[tuple[Cell, dict]]) -> dict:
    """Median, min and max over seeds of each joint's Qav and Qmax, per kind and split.

    Parameters
    ----------
    results : list of (Cell, scores)
        ``scores`` as :func:`robodyn.sweep.fit_cell` returns them.

    Returns
    -------
    dict
        ``{"table": …, "cells": […]}`` (see the module docstring); non-finite scores
        (a diverged fit) make the figures they enter NaN, written as null.
    """
    table: dict = {}
    for kind in dict.fromkeys(cell.kind for cell, _ in results):
        mine = [(cell, scores) for cell, scores in results if cell.kind == kind]
        table[kind] = {}
        for split in _SPLITS:
            entry = {}
            for figure in _FIGURES:
                values = np.array([np.asarray(scores[split][figure], dtype=float) for _, scores in mine])
                with np.errstate(all="ignore"):
                    entry[figure] = {"median": np.median(values, axis=0).tolist(),
                                     "min": values.min(axis=0).tolist(), "max": values.max(axis=0).tolist(),
                                     "per_seed": values.tolist()}
            entry["seeds"] = [cell.seed for cell, _ in mine]
            table[kind][split] = entry
    return {"table": table, "cells": [cell.name for cell, _ in results]}


def format_summary(summary: dict) -> str:
    """The summary as a Markdown table: each seed's mean over joints; their median, min and max."""
    lines = ["| model | split | seeds | Qav mean over joints, deg: median [min, max] | "
             "Qmax mean over joints, deg: median [min, max] |", "|---|---|---|---|---|"]
    for kind, splits in summary["table"].items():
        for split, entry in splits.items():
            cells = []
            for figure in _FIGURES:
                means = np.mean(np.asarray(entry[figure]["per_seed"], dtype=float), axis=1)  # one per seed
                cells.append(f"{np.median(means):.4g} [{means.min():.4g}, {means.max():.4g}]")
            lines.append(f"| {kind} | {split} | {len(entry['seeds'])} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def write_summary(out: Path, summary: dict) -> None:
    """``out/summary.json`` and ``out/summary.md``, each written atomically."""
    text = dumps_json(summary, indent=2)
    atomic_write(out / "summary.json", lambda f: f.write(text), text=True)
    table = "# Sweep summary\n\n" + format_summary(summary) + "\n\nPer joint: summary.json.\n"
    atomic_write(out / "summary.md", lambda f: f.write(table), text=True)
