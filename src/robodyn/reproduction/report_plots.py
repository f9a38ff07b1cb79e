"""Figures of errors for people: the one-step and multi-step errors, the inertia's error, a
model's torque against a log's measured effort.

Units: inputs in SI/rad; angles shown in degrees, the inertia as a relative error.

How they are drawn (issue 21, item 6): floors first (wide, light) and the model on top, so a
model at a floor's level stays visible; log axes start at a floor taken from the data and
say so on the axis ("below: drawn at 1e-9"); legends sit above the panels, outside the data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path

__all__ = ["error_floor", "plot_evaluation", "plot_predictions", "plot_torque"]

#: Largest error drawn in :func:`plot_evaluation`, degrees (beyond it the model is lost).
ERROR_CEILING_DEG = 360.0
#: Lowest log-axis floor: errors are never drawn below it (exact zeros are drawn at it).
SMALLEST_FLOOR = 1e-15
#: Style of a floor's line (under the models) and of a model's (over the floors).
FLOOR_STYLE = {"lw": 2.2, "alpha": 0.45}
MODEL_STYLE = {"lw": 0.7, "alpha": 1.0}


def pyplot():
    """matplotlib's pyplot on the Agg backend (files only, no display), imported on first use."""
    import matplotlib  # deferred: matplotlib, only when a figure is drawn

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt  # deferred: matplotlib, only when a figure is drawn

    return plt


def layout(fig, top_in: float = 0.75) -> None:
    """Fixed margins for the n×columns panel grids (tight_layout costs ~0.7 s a figure)."""
    height = fig.get_figheight()
    fig.subplots_adjust(left=0.08, right=0.985, bottom=0.55 / height, top=1 - top_in / height,
                        wspace=0.25, hspace=0.18)


def save(fig, path) -> None:
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def align_ylabels(fig, axes) -> None:
    """Line up the y labels of ``axes`` (one column) left of the widest tick labels among
    them, as ``fig.align_ylabels`` does, in one pass: matplotlib's own alignment measures
    every sibling's tick labels again for each label while drawing (the panels' labels are
    then n² measurements, about a quarter of a figure's time). Call after the limits and
    the margins are final."""
    renderer = fig.canvas.get_renderer()
    left = min(ax.get_window_extent(renderer).x0 for ax in axes)
    for ax in axes:
        for label in ax.get_yticklabels(which="both"):
            if label.get_visible() and label.get_text():
                left = min(left, label.get_window_extent(renderer).x0)
    for ax in axes:
        # in the axes' own coordinates, which do not depend on the dpi the file is written at
        x = left - ax.yaxis.labelpad * fig.dpi / 72
        ax.yaxis.set_label_coords(ax.transAxes.inverted().transform((x, 0.0))[0], 0.5)


def finish(plt, fig, axes, column_titles: tuple[str, ...], title: str, path, *, legends: bool = False) -> None:
    """Column titles (with each column's legend above its top panel when ``legends``), time
    labels, the figure title, margins; write the PNG and close.

    Each panel is drawn once, when the file is written: the titles are placed (``y=1``, where
    matplotlib's automatic placement puts them over panels with their ticks below, without
    measuring each panel's axes again) and the labels aligned before it."""
    for column, text in enumerate(column_titles):
        top = axes[0, column]
        handles, labels = top.get_legend_handles_labels()
        if legends and handles:
            top.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=min(len(handles), 3),
                       fontsize=7, frameon=False)
            top.set_title(text, pad=12 + 11 * ((len(handles) + 2) // 3), y=1.0)
        else:
            top.set_title(text, y=1.0)
        axes[-1, column].set_xlabel("t (s)")
    if title:
        fig.suptitle(title)
    layout(fig, top_in=1.3 if legends else 0.75)
    align_ylabels(fig, axes[:, 0])
    save(fig, path)
    plt.close(fig)


def error_floor(series) -> float:
    """The bottom of a log axis of errors: a power of ten at or below the 2nd percentile of
    every series' positive values (the dips of an error through zero are clipped to it, a
    floor's 1e-12 is not), never below :data:`SMALLEST_FLOOR`; 1e-7 with nothing positive."""
    lows = []
    for values in series:
        values = np.asarray(values, dtype=float)
        positive = values[np.isfinite(values) & (values > 0)]
        if positive.size:
            lows.append(np.percentile(positive, 2))
    if not lows:
        return 1e-7
    return max(SMALLEST_FLOOR, 10.0 ** np.floor(np.log10(min(lows))))


def mark_floor(ax, floor: float, top: float) -> None:
    """Limits of a log axis from ``floor`` to ``top`` (the largest value drawn), saying on
    the axis that what lies below ``floor`` is drawn at it."""
    ax.set_ylim(floor / 1.5, max(top, floor * 10) * 1.5)
    ax.axhline(floor, color="0.3", lw=0.6, ls=":")
    ax.text(0.005, floor, f" below: drawn at {floor:.0e}", transform=ax.get_yaxis_transform(), fontsize=6,
            va="bottom", ha="left", color="0.3")


def _draw_errors(ax, t, errors: dict, floors: set) -> None:
    """|e| (deg) of each label on a log axis: floors first, the models on top."""
    floor = error_floor(errors.values())
    order = [label for label in errors if label in floors] + [label for label in errors if label not in floors]
    top = floor
    for label in order:
        index, error = list(errors).index(label), np.asarray(errors[label], dtype=float)
        style = FLOOR_STYLE if label in floors else MODEL_STYLE
        ax.plot(t[: len(error)], np.maximum(error, floor), color=f"C{index}", label=label, **style)
        finite = error[np.isfinite(error)]
        top = max(top, float(finite.max())) if finite.size else top
    ax.set_yscale("log")
    mark_floor(ax, floor, top)


def window_mean(values: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Means of consecutive windows of ``width`` samples of (K,) ``values``: (centre
    indexes, means); a last partial window is dropped."""
    count = len(values) // width
    if count == 0:
        return np.array([(len(values) - 1) / 2]), np.array([np.mean(values)])
    means = np.asarray(values[: count * width], dtype=float).reshape(count, width).mean(axis=1)
    return np.arange(count) * width + (width - 1) / 2, means


def plot_predictions(dataset, predictions: dict, path, *, title: str = "", window_s: float = 0.1):
    """Per joint, the one-step errors |q̂(k+1) − q(k+1)| (deg, log) of each model and floor:
    sample by sample (left) and averaged over windows of ``window_s`` s (right: Qav of each
    window), floors drawn first and the models over them.

    Parameters
    ----------
    dataset : Dataset
    predictions : dict
        label -> (N−2, n) predicted q(k+1), rad (models and floors alike). The labels are
        the legend's: name the run shown (e.g. ``"NIIM (median seed 2)"``); a label that
        ends with "floor" is drawn as a floor.
    path : str or Path
        PNG file, written atomically.
    window_s : float
        Width of the right column's windows, s.

    Returns
    -------
    matplotlib.figure.Figure
        The figure as written (already closed), for inspection.
    """
    plt = pyplot()
    n = dataset.n
    t = dataset.t[2:]
    q_true = dataset.q[2:]
    width = max(1, int(round(window_s / dataset.Tp)))
    floors = {label for label in predictions if label.endswith("floor")}
    fig, axes = plt.subplots(n, 2, figsize=(11, 1.9 * n + 0.8), sharex=True, squeeze=False)
    for j in range(n):
        errors = {label: np.abs(np.rad2deg(q_pred[:, j] - q_true[:, j])) for label, q_pred in predictions.items()}
        _draw_errors(axes[j, 0], t, errors, floors)
        _, centres = window_mean(t, width)  # the windows' mean times
        means = {label: window_mean(error, width)[1] for label, error in errors.items()}
        _draw_errors(axes[j, 1], centres, means, floors)
        axes[j, 0].set_ylabel(f"|e{j + 1}| (deg)")
        axes[j, 1].set_ylabel(f"mean |e{j + 1}| (deg)")
        for ax in axes[j]:
            ax.grid(alpha=0.3)
    finish(plt, fig, axes, ("one-step absolute error, per sample (log)",
                            f"one-step absolute error, mean over {width * dataset.Tp:g} s (log)"),
           title, path, legends=True)
    return fig


def plot_evaluation(model, dataset, scores: dict, path, *, robot=None, title: str = "") -> None:
    """What ``robodyn evaluate --plot`` draws, per joint: the one-step error against time
    beside the naive and oracle floors (deg, log; floors under the model); the multi-step
    errors (free run, closed loop, computed torque) against time (deg, log); and, where the
    robot is known, the relative error of the learned inertia |M̂_jj − M_jj| / M_jj along the
    data (log), else the learned M_jj (kg·m²).

    ``scores`` is :func:`robodyn.evaluation.evaluate`'s result with ``keep_series=True``.
    """
    plt = pyplot()
    n = dataset.n
    series = scores.get("series", {})
    fig, axes = plt.subplots(n, 3, figsize=(15, 1.9 * n + 0.8), sharex=True, squeeze=False)
    one = series.get("one_step", {})
    M_hat = np.asarray(model.inertia(dataset.q), dtype=float)
    M_true = np.asarray(robot.inertia(dataset.q)) if robot is not None else None
    for j in range(n):
        ax_one, ax_multi, ax_m = axes[j]
        names = {"model": "model", "naive": "naive floor", "oracle": "oracle floor"}
        errors = {names[key]: np.rad2deg(np.abs(one[key][:, j] - one["q"][:, j])) for key in names if key in one}
        if errors:
            _draw_errors(ax_one, one["t"], errors, {"naive floor", "oracle floor"})
        _draw_multi_step(ax_multi, series, j)
        if M_true is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                relative = np.abs(M_hat[:, j, j] - M_true[:, j, j]) / np.abs(M_true[:, j, j])
            _draw_errors(ax_m, dataset.t, {"learned vs true": relative}, set())
            ax_m.set_ylabel(f"|ΔM{j + 1}{j + 1}| / M{j + 1}{j + 1}")
        else:
            ax_m.plot(dataset.t, M_hat[:, j, j], color="C0", lw=1.0, label="learned")
            ax_m.ticklabel_format(axis="y", useOffset=False)
            ax_m.set_ylabel(f"M{j + 1}{j + 1} (kg·m²)")
        ax_one.set_ylabel(f"|e{j + 1}| (deg)")
        ax_multi.set_ylabel(f"|e{j + 1}| (deg)")
        for ax in (ax_one, ax_multi, ax_m):
            ax.grid(alpha=0.3)
    inertia_title = "inertia, diagonal: relative error (log)" if M_true is not None else "inertia, diagonal (learned)"
    finish(plt, fig, axes, ("one-step error (log)", "multi-step error (log)", inertia_title), title, path,
           legends=True)


def _draw_multi_step(ax, series: dict, j: int) -> None:
    errors, t_of = {}, {}
    for key, label in (("free_run", "free run"), ("closed_loop", "closed loop"), ("control", "computed torque")):
        part = series.get(key)
        if part is not None:
            t, error = _multi_step_error(part, j)
            if t is not None:
                errors[label], t_of[label] = error, t
    if not errors:
        ax.set_yscale("log")
        return
    # one time axis per protocol: drawn one by one, on the floor of them all
    floor = error_floor(errors.values())
    for index, (label, error) in enumerate(errors.items()):
        shown = np.clip(np.nan_to_num(error, nan=ERROR_CEILING_DEG, posinf=ERROR_CEILING_DEG), floor,
                        ERROR_CEILING_DEG)
        ax.plot(t_of[label][: len(shown)], shown, lw=0.8, color=f"C{index + 3}", label=label)
    ax.set_yscale("log")
    mark_floor(ax, floor, ERROR_CEILING_DEG)


def _multi_step_error(part: dict, j: int):
    """(t, |error| deg) of joint j from a protocol's series, or (None, None)."""
    if isinstance(part.get("model"), dict):
        part = part["model"]  # computed torque: the run with this model
    t, error = part.get("t"), part.get("error_deg")
    if t is None or error is None:
        return None, None
    error = np.asarray(error)
    return np.asarray(t), error[:, j] if error.ndim == 2 else error


def plot_torque(t: np.ndarray, tau_hat: np.ndarray, tau: np.ndarray, names: list[str], path, *,
                title: str = "", unit: str = "N·m") -> np.ndarray:
    """Per joint, the measured effort and the model's torque against time (left; the measured
    drawn first, wide and light, the model over it) and their difference (right), the
    relative RMS error in each panel's label; a row of NaN (an episode's edge, a gap)
    breaks the lines.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time, s (the log's own clock).
    tau_hat, tau : ndarray, shape (N, m)
        The model's torque and the measured effort of the m joints drawn, in ``unit``.
    names : list of str
        The m joints' names.
    path : str or Path
        PNG file, written atomically.

    Returns
    -------
    ndarray, shape (m,)
        The relative RMS error per joint shown, 100 ‖τ̂ − τ‖ / ‖τ‖ over the rows where both
        are finite, %.
    """
    plt = pyplot()
    m = len(names)
    fig, axes = plt.subplots(m, 2, figsize=(11, 1.9 * m + 0.8), sharex=True, squeeze=False)
    both = np.isfinite(tau_hat).all(axis=1) & np.isfinite(tau).all(axis=1)
    error = tau_hat - tau
    relative = 100 * np.linalg.norm(error[both], axis=0) / np.linalg.norm(tau[both], axis=0)
    for j, name in enumerate(names):
        left, right = axes[j]
        left.plot(t, tau[:, j], color="0.45", label="measured", **FLOOR_STYLE)
        left.plot(t, tau_hat[:, j], color="C0", label="model", **MODEL_STYLE)
        right.plot(t, error[:, j], color="C3", label="model − measured", **MODEL_STYLE)
        right.axhline(0.0, color="0.6", lw=0.6)
        left.set_ylabel(f"{name[:18]} ({unit})")
        right.set_ylabel(f"error, {relative[j]:.3g} % RMS")
        for ax in axes[j]:
            ax.grid(alpha=0.3)
    finish(plt, fig, axes, ("measured effort and the model's torque", "the model's torque − the measured effort"),
           title, path, legends=True)
    return relative
