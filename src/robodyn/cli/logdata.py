"""What the command line does to loaded data before a verb uses it: effort joints, time
windows, decimation (:mod:`robodyn.cli.data` reads the files).

Units: windows and Tp in s; q rad, q̇ rad/s, τ N·m.

Order: the episodes as read (a log's own time), then ``--window``, then ``--decimate`` /
``--Tp`` (each episode on its own), then the episodes are joined into one Dataset
(:func:`robodyn.data.join_episodes`). For robodyn's own dataset files ``--effort-joints``
names joints by number (1-based), by ``q<j>``, or by the names in ``meta["joints"]``.
"""

from __future__ import annotations

import numpy as np

from ..checks import is_real
from ..data import Dataset, join_episodes
from ..errors import SettingsError

__all__ = ["check_windows", "dataset_episodes", "finish"]


def dataset_episodes(data, args, path: str | None = None) -> list:
    """A dataset file's episodes, with ``--effort-joints`` applied (the others' τ set to 0.0)."""
    from ..logs.resolve import effort_indices  # deferred: scipy.linalg, scipy.optimize, scipy.interpolate (robodyn.logs.resolve), only for this verb

    names = getattr(args, "effort_joints", None)
    episodes = data.episodes()
    if names is None:
        return episodes
    labels = data.meta.get("joints")
    labels = labels if isinstance(labels, list) and len(labels) == data.n else [f"q{j + 1}" for j in range(data.n)]
    effort = list(effort_indices(names, labels, str(args.data if path is None else path)[:80]))
    out = []
    for e in episodes:
        tau = np.zeros_like(e.tau)
        tau[:, effort] = e.tau[:, effort]
        out.append(Dataset(e.t, e.q, tau, {**e.meta, "effort_joints": effort}, e.qd))
    return out


def finish(episodes: list, args, window: str | None, model=None):
    """``--window`` and ``--decimate``/``--Tp`` on the episodes, then one joined Dataset.

    With ``model`` (evaluate, predict) and neither option given, data sampled a whole number
    of times finer than the model's Tp (a model trained with ``--decimate``) are decimated to
    it, as the model's own training data were."""
    from ..logs.windows import decimate, parse_window, target_factor, time_window  # deferred: scipy.linalg, scipy.optimize, scipy.interpolate (robodyn.logs.windows), only for this verb

    if window is not None:
        episodes = time_window(episodes, *parse_window(window), option="--window")
    # each episode's first stamp on the log's own clock (joining puts them on one grid)
    episodes = [Dataset(e.t, e.q, e.tau, {**e.meta, "t_start": _offset(e) + float(e.t[0])}, e.qd)
                for e in episodes]
    factor, target = getattr(args, "decimate", None), getattr(args, "target_tp", None)
    if factor is not None and target is not None:
        raise SettingsError("--decimate and --Tp both set the decimation; fix: give one of them")
    if target is not None:
        if not target > 0:
            raise SettingsError(f"--Tp {target!r} is not a positive step in s; fix: e.g. --Tp 0.01")
        factor = target_factor(episodes[0].Tp, target)
    asked = f"--decimate {factor}" if target is None else f"--Tp {target:g}"
    if factor is None and model is not None:
        factor = _model_factor(episodes[0].Tp, float(model.Tp_))
        asked = f"the model's Tp ({float(model.Tp_):g} s, {factor} x the data's)"
    if factor is not None and factor != 1:
        before = episodes[0].Tp
        episodes = [decimate(e, factor) for e in episodes if e.N >= 3 * max(factor, 1)]
        if not episodes:
            need = 3 * factor
            raise SettingsError(f"{asked}: no episode has {need if need < 10**9 else f'{need:.3g}'} samples; fix: "
                                "decimate less, or give longer data")
        print(f"decimated by {factor}: Tp {before:g} s -> {episodes[0].Tp:g} s (zero-phase low-pass at "
              f"{episodes[0].meta['decimation']['cutoff_hz']:.3g} Hz first)")
    return join_episodes(episodes)


def _model_factor(Tp: float, model_Tp: float) -> int | None:
    """K where ``model_Tp`` = K ``Tp`` (K >= 2 whole, to the models' own Tp tolerance), else
    None (the model's check of the data's Tp then speaks)."""
    from ..models.base import TP_RTOL  # deferred: scipy.linalg, pinocchio, tqdm (robodyn.models.base), only for this verb

    ratio = model_Tp / Tp
    K = round(ratio)
    return K if K >= 2 and abs(ratio - K) <= TP_RTOL * K else None


def _offset(episode) -> float:
    """The log's first stamp on its own clock, s (a log's t counts from it), or 0."""
    offset = episode.meta.get("t_offset")
    return float(offset) if is_real(offset) and np.isfinite(offset) else 0.0


def check_windows(args) -> None:
    """``--val-window`` needs ``--window`` for the training part, and the two must not overlap."""
    from ..logs.windows import parse_window  # deferred: scipy.linalg, scipy.optimize, scipy.interpolate (robodyn.logs.windows), only for this verb

    val = getattr(args, "val_window", None)
    if val is None:
        return
    if getattr(args, "window", None) is None:
        raise SettingsError("--val-window takes validation data out of --data, and without --window the training "
                            "data would hold them too; fix: give --window for the training part (e.g. --window 0:60 "
                            "--val-window 60:)")
    (a, b), (c, d) = parse_window(args.window), parse_window(val, "--val-window")
    if a < d and c < b:
        raise SettingsError(f"--window {args.window} and --val-window {val} overlap: the model would be validated on "
                            "its training data; fix: choose disjoint windows")
