"""The Markdown of the reproduction's second part (:mod:`robodyn.reproduction.beyond`): tables for people.

Units as in the tables' headers: skill dimensionless, torque error in percent, angles in
degrees, times in s. Medians over the networks' seeds, with the range beside where there is
more than one seed.

Every table is built from what the results hold: one row per model kind present (new kinds
appear without a change here) and one oracle row per ``oracle_<discretisation>`` floor.
"""

from __future__ import annotations

import numpy as np

from .report_format import number_format

__all__ = ["beyond_markdown"]


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _array(values) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in values], dtype=float)


def _median_cells(runs: list[dict], test: str, key: str) -> list[tuple]:
    """Per joint (median,) or (median, min, max) over the runs; [] where none measured it."""
    values = [run.get(test, {}).get(key) for run in runs if run.get(test, {}).get(key) is not None]
    if not values:
        return []
    stack = _array(values)
    median = np.median(stack, axis=0)
    if len(values) == 1:
        return [(m,) for m in median]
    return list(zip(median, stack.min(axis=0), stack.max(axis=0)))


def _formatted(rows: list[list]) -> list[list[str]]:
    """Rows of (label, numbers or tuples of them, or text) -> Markdown cells, every number of
    the table in one format (:func:`robodyn.reproduction.report_format.number_format`)."""
    numbers = [v for row in rows for cell in row[1:] if not isinstance(cell, str)
               for v in (cell if isinstance(cell, tuple) else (cell,))]
    fmt = number_format(numbers, digits=3)

    def cell(value) -> str:
        if isinstance(value, str):
            return value
        if isinstance(value, tuple):
            return fmt(value[0]) if len(value) == 1 else f"{fmt(value[0])} [{fmt(value[1])}–{fmt(value[2])}]"
        return fmt(value)

    return [[row[0]] + [cell(value) for value in row[1:]] for row in rows]


def _worst(run: dict, test: str, key: str, pick=np.nanmax) -> float | str:
    values = run.get(test, {}).get(key)
    if values is None:
        return "–"
    return float(pick(np.array([np.nan if v is None else v for v in values], dtype=float)))


def _per_joint_table(beyond: dict, ctrl: str, test: str, key: str, n: int, floors: bool) -> str:
    header = ["model"] + [f"q{j + 1}" for j in range(n)]
    rows = []
    for d, kinds in beyond["models"][ctrl].items():
        for kind, runs in kinds.items():
            cells = _median_cells(runs, test, key)
            if cells:
                rows.append([f"{kind}, {d}"] + cells)
    if floors:
        floor = beyond["floors"][ctrl][test]
        naive = np.asarray(floor["naive"], dtype=float)
        rows.append(["naive floor"] + [1.0] * n)
        for name, values in floor.items():
            if name.startswith("oracle_"):
                rows.append([f"oracle floor, {name[len('oracle_'):]}"]
                            + list(np.asarray(values, dtype=float) / naive))
    return _table(header, _formatted(rows))


def _multi_step_table(beyond: dict, ctrl: str, test: str) -> str:
    header = ["model", "M error, data (median)", "M error, random (median)", "M SPD at random q (%)",
              "free run: first joint past 1° (s)", "closed loop: worst joint (deg)",
              "computed torque: worst joint (deg)"]
    rows = []
    floors = beyond["floors"][ctrl][test]
    for d, kinds in beyond["models"][ctrl].items():
        for kind, runs in kinds.items():
            first = runs[0]
            m_data = [r.get(test, {}).get("M_rel_error_median") for r in runs]
            m_rand = [r.get(test, {}).get("M_rel_error_random_median") for r in runs]
            spd = first.get(test, {}).get("M_spd_fraction_random")
            diverged = first.get(test, {}).get("closed_loop_diverged_at_s")
            rows.append([
                f"{kind}, {d}" + (f" (closed loop diverged at {diverged:.2f} s)" if diverged is not None else ""),
                float(np.median(m_data)) if None not in m_data else "–",
                float(np.median(m_rand)) if None not in m_rand else "–",
                "–" if spd is None else 100 * spd,
                _worst(first, test, "free_run_s", np.nanmin),
                _worst(first, test, "closed_loop_max_deg"),
                _worst(first, test, "computed_torque_max_deg"),
            ])
    rows.append(["the true robot (floor)", 0.0, 0.0, 100.0, "–", _worst({test: floors}, test, "closed_loop_true_deg"),
                 _worst({test: floors}, test, "computed_torque_true_deg")])
    rows.append(["PD only, no model", "–", "–", "–", "–", "–", _worst({test: floors}, test, "pd_only_deg")])
    return _table(header, _formatted(rows))


def _kinds(beyond: dict) -> dict[str, list[int]]:
    """The model kinds the results hold (in their first order of appearance) -> their seeds."""
    kinds: dict[str, set[int]] = {}
    for by_discretisation in beyond["models"].values():
        for by_kind in by_discretisation.values():
            for kind, runs in by_kind.items():
                kinds.setdefault(kind, set()).update(int(run.get("seed", 0)) for run in runs)
    return {kind: sorted(seeds) for kind, seeds in kinds.items()}


def _models_text(beyond: dict) -> str:
    """"NIIM (seeds 0…2), RigidBody (least squares, no seed), ..." for the kinds present."""
    parts = []
    for kind, seeds in _kinds(beyond).items():
        if kind == "RigidBody":
            parts.append(f"{kind} (least squares, no seed)")
        elif len(seeds) == 1:
            parts.append(f"{kind} (seed {seeds[0]})")
        elif seeds == list(range(seeds[0], seeds[-1] + 1)):
            parts.append(f"{kind} (seeds {seeds[0]}…{seeds[-1]})")
        else:
            parts.append(f"{kind} (seeds {', '.join(map(str, seeds))})")
    return ", ".join(parts)


def beyond_markdown(beyond: dict) -> str:
    """The second part's section of ``report.md``.

    Parameters
    ----------
    beyond : dict
        The ``beyond`` entry of ``results.json`` (:func:`robodyn.reproduction.beyond.run_beyond`).
    """
    ex = beyond["excitation"]
    settings = beyond["settings"]
    any_ctrl = next(iter(beyond["floors"].values()))
    n = len(next(iter(any_ctrl.values()))["naive"])
    lines = [
        "## Beyond the paper: identification that generalises",
        "",
        f"Protocol: {beyond['protocol']} Models: {_models_text(beyond)}; the paper's networks with "
        f"{settings['epochs']} LM epochs. Cells are medians over a kind's seeds with [min–max] where it has "
        "more than one.",
        "",
        "### Excitation",
        "",
        f"2-norm condition number (σ_max/σ_min) of the {ex['matrix']} ({ex['base_parameters']} base "
        "parameters). Rows: the paper's training line, sampled at the paper's Tp over its first 1000 "
        "samples (it has no period); each optimised excitation; and, for each, the random start it was "
        "optimised from, before optimisation:",
        "",
        _table(["trajectory", "condition number", "its random start", "optimiser"], _formatted([
            ["paper-train (the paper's line)", ex["paper_train_line"], "–", "–"],
            [f"excitation, seed {ex['train']['seed']} (training)", ex["train"]["condition_number"],
             ex["train"]["random_start"],
             f"{ex['train']['starts']} starts, {ex['train']['wall_time_s']:.1f} s ({ex['train']['stopped']})"],
            [f"excitation, seed {ex['held_out']['seed']} (held out)", ex["held_out"]["condition_number"],
             ex["held_out"]["random_start"],
             f"{ex['held_out']['starts']} starts, {ex['held_out']['wall_time_s']:.1f} s ({ex['held_out']['stopped']})"],
        ])),
        "",
    ]
    for ctrl in beyond["models"]:
        for test in beyond["floors"][ctrl]:
            lines += [f"### {test}, controller `{ctrl}`", "",
                      "One-step skill (Qav / naive Qav; below 1 beats the naive predictor):", "",
                      _per_joint_table(beyond, ctrl, test, "skill", n, floors=True), "",
                      "Torque error (%, 100·‖τ̂ − τ‖/‖τ‖ per joint):", "",
                      _per_joint_table(beyond, ctrl, test, "torque_rel_rms_pct", n, floors=False), "",
                      "Inertia and multi-step protocols (seed 0 for the networks' multi-step columns):", "",
                      _multi_step_table(beyond, ctrl, test), ""]
    return "\n".join(lines)
