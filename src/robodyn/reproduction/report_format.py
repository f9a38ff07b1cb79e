"""One number format per table of ``report.md``, and the summary that opens it.

A table's numbers are all fixed point with the same decimals, or all in exponent form with
three significant digits when fixed point would lose one of them (a floor of 1e-5 deg beside a
network's 0.8 deg): never "0.838 [0.50–1.05]" beside "4.2e-02" (issue 21, item 7).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["number_format", "summary_markdown", "summary_numbers"]


def number_format(values, digits: int = 4) -> Callable[[float], str]:
    """The formatter of a table whose numbers are ``values``: fixed with ``digits``
    decimals if every finite non-zero value lies in [10^(1−digits), 1e5), else ``.2e`` (three
    significant digits, as the paper prints).
    Non-finite values read "–" (not measured) or "inf"."""
    finite = np.array([abs(float(v)) for v in values if v is not None and np.isfinite(float(v)) and v != 0])
    fixed = finite.size == 0 or (finite.min() >= 10.0 ** (1 - digits) and finite.max() < 1e5)

    def fmt(v) -> str:
        if v is None or np.isnan(float(v)):
            return "–"
        if not np.isfinite(float(v)):
            return "inf" if float(v) > 0 else "-inf"
        return f"{float(v):.{digits}f}" if fixed else f"{float(v):.2e}"

    return fmt


def _mean(values) -> float:
    return float(np.mean(np.asarray(values, dtype=float)))


def summary_numbers(results: dict) -> list[dict]:
    """The summary's figures, each beside its floors (means over the joints, degrees or
    skill): the paper part's Qav on paper-test, and per model kind of the second part its
    one-step skill and closed-loop deviation on the held-out excitation under the first
    controller and its first discretisation."""
    rows = []
    floors = results["floors"]
    for kind in ("NIIM", "IIM"):
        rows.append({"part": "paper", "what": f"{kind} Qav on paper-test (deg, mean over joints; median over seeds)",
                     "value": _mean(results["robodyn"][kind]["test"]["Qav_deg"]),
                     "floors": {"paper's Table 2": _mean(results["paper"][kind]["test"]["Qav_deg"]),
                                "naive floor": _mean(floors["naive"]["test"]["Qav_deg"]),
                                "oracle floor": _mean(floors["oracle"]["test"]["Qav_deg"])}})
    beyond = results.get("beyond")
    if not beyond:
        return rows
    ctrl = next(iter(beyond["models"]))
    test = "held-out excitation"
    floor = beyond["floors"][ctrl][test]
    for d, kinds in beyond["models"][ctrl].items():
        oracle = np.asarray(floor[f"oracle_{d}"], dtype=float) / np.asarray(floor["naive"], dtype=float)
        for kind, runs in kinds.items():
            skills = [run[test]["skill"] for run in runs if run.get(test, {}).get("skill") is not None]
            if not skills:
                continue
            skill = np.median(np.array([[np.nan if v is None else v for v in s] for s in skills], dtype=float), axis=0)
            rows.append({"part": "beyond", "what": f"{kind}, {d}: one-step skill on the {test}, `{ctrl}` "
                                                    "(Qav / naive Qav, mean over joints; median over seeds)",
                         "value": float(np.mean(skill)),
                         "floors": {"naive floor": 1.0, "oracle floor": float(np.mean(oracle))}})
            loop = runs[0].get(test, {}).get("closed_loop_max_deg")
            if loop is not None:
                rows.append({"part": "beyond", "what": f"{kind}, {d}: closed loop on the {test}, worst joint "
                                                        "(deg, seed 0)",
                             "value": float(np.nanmax(np.asarray(loop, dtype=float))),
                             "floors": {"the true robot": float(np.max(floor["closed_loop_true_deg"]))}})
    return rows


def summary_markdown(results: dict) -> str:
    """``## Summary``: a few bullets with the numbers that matter, each beside its floors."""
    rows = summary_numbers(results)
    lines = ["## Summary", ""]
    for part, heading in (("paper", "The paper's part (Table 2 below):"),
                          ("beyond", "Beyond the paper (its section below):")):
        chosen = [row for row in rows if row["part"] == part]
        if not chosen:
            continue
        lines.append(f"{heading}")
        lines.append("")
        for row in chosen:
            fmt = number_format([row["value"], *row["floors"].values()])
            beside = "; ".join(f"{name} {fmt(value)}" for name, value in row["floors"].items())
            lines.append(f"- {row['what']}: **{fmt(row['value'])}** ({beside})")
        lines.append("")
    return "\n".join(lines)
