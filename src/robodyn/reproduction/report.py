"""Tables and figures for people: degrees, aligned columns, one panel per joint.

Units: inputs in SI/rad; everything shown is converted to degrees (angles) or N·m.
"""

from __future__ import annotations


import numpy as np

from .report_captions import environment_markdown, figures_markdown
from .report_format import number_format, summary_markdown
from .report_plots import finish, plot_evaluation, plot_predictions, pyplot

__all__ = ["CONDITION_MATRICES", "format_number", "format_scores", "format_table", "plot_dataset", "plot_evaluation",
           "plot_predictions", "report_markdown", "table2_text", "tracking_error_deg"]


def format_number(v: float, digits: int = 4) -> str:
    """Fixed point with ``digits`` decimals, or 2 significant digits in exponent form where
    fixed point would show fewer (floors of 1e-5 deg must not read 0.0000) or the number is
    too long to read (a diverged run's 1e200 deg)."""
    if v != 0 and np.isfinite(v) and (abs(v) < 10.0 ** (1 - digits) or abs(v) >= 1e5):
        return f"{v:.1e}"
    return f"{v:.{digits}f}"


def _fmt_value(v: float, width: int, digits: int) -> str:
    text = f"{format_number(v, digits):>{width}}"
    return text if text.startswith(" ") else " " + text  # wide values must not run together


def _fmt_row(label: str, values, width: int = 9, digits: int = 4) -> str:
    return f"{label:<28}" + "".join(_fmt_value(float(v), width, digits) for v in values)


def _header(n: int, width: int = 9) -> str:
    return f"{'(deg)':<28}" + "".join(f"{'q' + str(j + 1):>{width}}" for j in range(n))


def format_scores(scores: dict) -> str:
    """The per-joint Qav/Qmax of :func:`robodyn.evaluation.evaluate` beside its floors, as text."""
    n = len(scores["Qav_deg"])
    lines = [f"{scores.get('model', 'model')} one-step quality on {scores.get('N', '?')} samples", _header(n)]
    for index in ("Qav_deg", "Qmax_deg"):
        name = index.split("_")[0]
        lines.append(_fmt_row(f"{name} model", scores[index]))
        lines.append(_fmt_row(f"{name} naive floor", scores["naive"][index]))
        if "oracle" in scores:
            lines.append(_fmt_row(f"{name} oracle floor", scores["oracle"][index]))
    recorded = scores.get("one_step_recorded")
    if recorded is not None and not all(recorded):
        missing = ", ".join(f"q{j + 1}" for j, r in enumerate(recorded) if not r)
        lines.append(f"one step: not recorded on {missing} (no effort in the data: not predicted, not scored)")
    lines += _protocol_lines(scores)
    te = scores.get("target_error")
    if te:
        lines.append(_fmt_row(f"RMS {te['quantity']} error ({te['unit']})", te["rms"]))
    cond = scores.get("condition_number")
    if cond:
        lines.append(f"condition number of the identified matrix: max {cond['max']:.3g}, "
                     f"median {cond['median']:.3g}")
    if "oracle" not in scores:
        reason = scores.get("oracle_unavailable") or "the data name no robot robodyn can rebuild"
        lines.append(f"oracle floor: not available ({reason})")
    if scores.get("protocol"):
        lines.append(f"protocol: {scores['protocol']}")
    for message in scores.get("warnings", []):
        lines.append(f"warning: {message}")
    return "\n".join(lines)


def _values(values) -> list[float]:
    return [float("nan") if v is None else float(v) for v in values]


def _protocol_lines(scores: dict) -> list[str]:
    """The rows of the protocols beyond one step that ``scores`` holds."""
    lines = []
    if "skill" in scores:
        lines.append(_fmt_row("skill (Qav / naive Qav)", _values(scores["skill"])))
    if "torque_rel_rms_pct" in scores:
        torque = scores.get("torque", {})
        lines.append(_fmt_row("torque error (%)", _values(scores["torque_rel_rms_pct"]), digits=3))
        if torque.get("filtered_torque_rel_rms_pct") is not None:
            lines.append(_fmt_row("torque error, filtered (%)", _values(torque["filtered_torque_rel_rms_pct"]),
                                  digits=3))
        floor = torque.get("oracle_torque_rel_rms_pct")
        if floor is not None:
            lines.append(_fmt_row("torque error, true (%)", _values(floor), digits=3))
        filtered = torque.get("filter")
        if filtered and filtered != "none":
            lines.append(f"torque error: against the measured torque; 'filtered': against tau filtered "
                         f"({filtered}) as the model was trained")
        recorded = torque.get("recorded")
        if recorded is not None and not all(recorded):
            missing = ", ".join(f"q{j + 1}" for j, r in enumerate(recorded) if not r)
            lines.append(f"torque error: not recorded on {missing} (no effort in the data: not scored)")
    free = scores.get("free_run")
    if free:
        lines.append(_fmt_row("free run: s to 1 deg", _values(free["time_to_threshold_s"]), digits=2))
    loop = scores.get("closed_loop")
    if loop:
        lines.append(_fmt_row("closed loop: max dev (deg)", _values(loop["max_deviation_deg"])))
        if loop.get("diverged_at_s") is not None:
            lines.append(f"closed loop: the model as the plant diverged at t = {loop['diverged_at_s']:.2f} s")
    control = scores.get("control")
    if control:
        for key, label in (("model", "CT, this model (deg)"), ("true_model", "CT, true M, H (deg)"),
                           ("pd_only", "PD only (deg)")):
            if key in control:
                lines.append(_fmt_row(label, _values(control[key]["max_error_deg"])))
    inertia = scores.get("inertia")
    if inertia:
        for where in ("data", "random"):
            part = inertia.get(where)
            if part:
                err = part["rel_frobenius_error"]
                lines.append(f"M vs true M ({where}, {part['N']} configurations): relative Frobenius error "
                             f"median {err['median']:.3g}, max {err['max']:.3g}; SPD {100 * part['spd_fraction']:.4g}%; "
                             f"condition number median {part['condition_number']['median']:.3g}")
    for what, why in scores.get("unavailable", {}).items():
        lines.append(f"{what.replace('_', ' ')}: not available ({why})")
    return lines


def format_table(rows: list[tuple[str, list[float]]], n: int, digits: int = 4) -> str:
    """A plain-text table: one labelled row of n per-joint values per entry."""
    return "\n".join([_header(n)] + [_fmt_row(label, values, digits=digits) for label, values in rows])




def tracking_error_deg(dataset, trajectory) -> np.ndarray:
    """The tracking error q − q_d along the data, (N, n) degrees.

    Parameters
    ----------
    dataset : Dataset
        Measured q (N, n) rad at times t (N,) s.
    trajectory : Trajectory
        The reference q_d(t) the controller tracked (rad).
    """
    q_ref = np.asarray(trajectory.evaluate(dataset.t)[0], dtype=float)
    return np.rad2deg(dataset.q - q_ref)


def _headroom(ax, values, share: float = 0.3) -> None:
    """Leave the top ``share`` of a linear axis empty, for a legend that must cover no data."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size:
        low, high = float(values.min()), float(values.max())
        span = high - low or max(abs(high), 1e-12)
        ax.set_ylim(low - 0.05 * span, high + span * share / (1 - share))


def plot_dataset(dataset, trajectory, path, *, title: str = ""):
    """The paper's Fig. 2: per joint, measured and reference q (deg), the tracking error
    q − q_d (deg, its largest magnitude in the legend) and the torque τ (N·m).

    Parameters
    ----------
    dataset : Dataset
    trajectory : Trajectory or None
        Reference drawn beside the measured trajectory, and the tracking-error column,
        when given; without it the figure has the q and τ columns only.
    path : str or Path
        PNG file, written atomically.

    Returns
    -------
    matplotlib.figure.Figure
        The figure as written (already closed), for inspection: ``fig.axes`` row by row.
    """
    plt = pyplot()
    n = dataset.n
    columns = 3 if trajectory is not None else 2
    fig, axes = plt.subplots(n, columns, figsize=(4 * columns + 3, 1.9 * n + 0.8), sharex=True, squeeze=False)
    t = dataset.t
    q_ref = trajectory.evaluate(t)[0] if trajectory is not None else None
    error = tracking_error_deg(dataset, trajectory) if trajectory is not None else None
    for j in range(n):
        ax_q, ax_tau = axes[j, 0], axes[j, -1]
        if q_ref is not None:
            ax_q.plot(t, np.rad2deg(q_ref[:, j]), color="0.6", lw=2.5, label="reference q_d")
        ax_q.plot(t, np.rad2deg(dataset.q[:, j]), color="C0", lw=1.0, label="measured q")
        ax_q.set_ylabel(f"q{j + 1} (deg)")
        if error is not None:
            ax_e = axes[j, 1]
            ax_e.plot(t, error[:, j], color="C2", lw=0.8,
                      label=f"max |e{j + 1}| = {format_number(float(np.max(np.abs(error[:, j]))), 3)}°")
            ax_e.axhline(0.0, color="0.6", lw=0.6)
            ax_e.set_ylabel(f"e{j + 1} (deg)")
            _headroom(ax_e, error[:, j])
            ax_e.legend(loc="upper right", fontsize=7)
        ax_tau.plot(t, dataset.tau[:, j], color="C3", lw=0.6)
        ax_tau.set_ylabel(f"τ{j + 1} (N·m)")
        for ax in axes[j]:
            ax.grid(alpha=0.3)
    _headroom(axes[0, 0], np.rad2deg(dataset.q[:, 0]))
    axes[0, 0].legend(loc="upper right", fontsize=8, ncol=2)
    titles = ("joint positions", "tracking error q − q_d", "control signals")
    finish(plt, fig, axes, titles if columns == 3 else (titles[0], titles[2]), title, path)
    return fig


# ------------------------------------------------------------------ the reproduction's report

SPLITS = ("train", "test")
INDEXES = ("Qav_deg", "Qmax_deg")

#: The matrix behind the condition number the report prints for each of the paper's kinds
#: (``condition_number`` of :func:`robodyn.evaluation.evaluate`: the model's own
#: ``condition_number(q)``)
CONDITION_MATRICES = {
    "NIIM": "the inertia matrix M_NN(q) identified by NIIM (n×n, kg·m²)",
    "IIM": "the inverse inertia matrix M̄_NN(q) identified by IIM (its m̄_ij, n×n, 1/(kg·m²))",
}
#: How that condition number is taken
CONDITION_NOTE = ("2-norm condition number (largest over smallest singular value) in SI units with no scaling, "
                  "at every measured q(k), k = 1…N−2, of the split; the largest over the samples and the seeds")


def _table2_rows(results: dict, split: str, index: str) -> list[list[str]]:
    """One of Table 2's four blocks in Markdown rows, every number in the block's one format."""
    floors = (("naive", "naive floor 2q(k)−q(k−1)"), ("oracle", "oracle floor (true M, H)"),
              ("lagged", "error of predicting q(k−1)"))
    ours = {kind: results["robodyn"][kind][split] for kind in ("NIIM", "IIM")}
    numbers = [v for kind in ours for key in (index, f"{index}_min", f"{index}_max") for v in ours[kind][key]]
    numbers += [v for kind in ours for v in results["paper"][kind][split][index]]
    numbers += [v for floor, _ in floors for v in results["floors"][floor][split][index]]
    fmt = number_format(numbers)
    rows = []
    for kind, stats in ours.items():
        rows.append([f"{kind} paper"] + [fmt(v) for v in results["paper"][kind][split][index]])
        rows.append([f"{kind} robodyn"] + [f"{fmt(m)} [{fmt(lo)}–{fmt(hi)}]" for m, lo, hi in
                                           zip(stats[index], stats[f"{index}_min"], stats[f"{index}_max"])])
    for floor, label in floors:
        rows.append([label] + [fmt(v) for v in results["floors"][floor][split][index]])
    return rows


def table2_text(results: dict) -> str:
    """Table 2's layout: paper, ours (median over seeds), floors; per split and index."""
    blocks = []
    n = len(results["floors"]["naive"]["train"]["Qav_deg"])
    for index in INDEXES:
        for split in SPLITS:
            rows = []
            for kind in ("NIIM", "IIM"):
                rows.append((f"{kind} paper", results["paper"][kind][split][index]))
                rows.append((f"{kind} robodyn median", results["robodyn"][kind][split][index]))
            rows.append(("naive floor", results["floors"]["naive"][split][index]))
            rows.append(("oracle floor", results["floors"]["oracle"][split][index]))
            rows.append(("|q(k+1) - q(k-1)|", results["floors"]["lagged"][split][index]))
            blocks.append(f"{index.split('_')[0]}, {split}\n" + format_table(rows, n))
    return "\n\n".join(blocks)


def _markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def report_markdown(results: dict, table: str, *, more: str = "") -> str:
    """``report.md``: Table 2 beside ours and the floors, what the numbers say, ``more``
    (e.g. the part beyond the paper), then the figures written (``results["figures"]``,
    captioned) and the provenance (``results["environment"]``) where ``results`` holds them.

    Parameters
    ----------
    results : dict
        The content of ``results.json``.
    table : str
        :func:`table2_text` of the results.
    more : str, optional
        Markdown sections placed after the paper's and before the figures.
    """
    settings = results["settings"]
    n = len(results["floors"]["naive"]["train"]["Qav_deg"])
    header = ["row"] + [f"q{j + 1} (deg)" for j in range(n)]
    sections = [
        "# Możaryn & Kurek (ICANN 2005), Table 2, reproduced by robodyn",
        "",
        f"Protocol: {settings['protocol']}. Plant: {settings['robot']['name']}, controller "
        f"`{settings['controller']}`, Tp = {settings['Tp']} s, T = {settings['T']} s. "
        f"Models trained with seeds 0…{settings['seeds'] - 1}, {settings['epochs']} LM epochs; "
        "our rows are the median over seeds with [min–max].",
        "",
        summary_markdown(results),
    ]
    for index in INDEXES:
        for split in SPLITS:
            sections += [f"## {index.split('_')[0]}, {split}", "",
                         _markdown_table(header, _table2_rows(results, split, index)), ""]
    lag = results["findings"]["iim_rows_equal_lagged_error"]
    ref, measured = lag["reference"], lag["measured"]
    sections += [
        "## What the numbers say",
        "",
        f"- The paper's IIM rows match |q(k+1) − q(k−1)|, the error of predicting q(k−1) instead "
        f"of q(k+1), in {ref['entries_within']} of {ref['entries']} entries within "
        f"{ref['tolerance_deg']}° on the reference trajectories ({measured['entries_within']} of "
        f"{measured['entries']} on the measured, chattering q: row 'error of predicting q(k−1)' "
        "above). That is a two-sample misalignment (docs/paper.md, finding 2), not a model's error.",
        "- The naive predictor 2q(k) − q(k−1) scores below every entry of the paper's Table 2 "
        "(docs/paper.md, finding 1): a score means something only beside it.",
    ]
    for kind in ("NIIM", "IIM"):
        for split in SPLITS:
            runs = results["robodyn"][kind][split]["seeds"]
            beats_all = sum(all(run["beats_naive_Qav"]) for run in runs)
            beats_pairs = sum(sum(run["beats_naive_Qav"]) for run in runs)
            pairs = sum(len(run["beats_naive_Qav"]) for run in runs)
            worst_cond = max(run["condition_number"]["max"] for run in runs)
            sections.append(
                f"- {kind} on {split}: Qav below the naive floor's for {beats_pairs} of {pairs} "
                f"(seed, joint) pairs, on every joint for {beats_all} of {len(runs)} seeds; "
                f"condition number of {CONDITION_MATRICES.get(kind, 'the matrix the model identifies')}: "
                f"{worst_cond:.3g}.")
    sections += [f"- Condition numbers above: {CONDITION_NOTE}.",
                 "", "Plain-text table:", "", "```", table, "```", ""]
    if more:
        sections += [more.rstrip("\n"), ""]
    if "figures" in results:
        sections += [figures_markdown(results["figures"]), ""]
    if "environment" in results:
        sections += [environment_markdown(results["environment"]), ""]
    return "\n".join(sections)
