"""What ``train``, ``evaluate`` and ``predict`` say about the data and the fit, beyond the scores:
the training torque error, efforts implausible against the robot's gravity, ``predict --torque``.

Units: torques in N·m, errors in % of each joint's measured RMS torque, t in s.

- :func:`training_error_lines`: the torque error per joint (against the measured torque, and
  the filtered one beside it where the model filters) on the training data, and on the
  validation data where given; joints without a recorded effort say so.
- :func:`effort_scale_warnings`: at low speed the measured torque is mostly gravity. Over
  the :data:`SLOW_SHARE` slowest samples, per joint whose measured torque follows the
  URDF's gravity torque there (correlation at least :data:`MIN_CORRELATION` in magnitude,
  or, where gravity barely changes, a prismatic lift say, both keeping one sign), the
  least-squares slope of the measured torque on the gravity torque, through the origin; a
  slope below 0 (sign flipped) or off 1 by more than a factor :data:`SCALE_FACTOR` (another
  unit: current, per mille of the rated torque, …) is a warning naming the joint, the
  slope and the fix. Scale-free: a torque in the wrong unit is judged as one in the right.
- :func:`write_torque_predictions`: ``t,tau_hat1,…,tau_hatn`` (the log's effort units: a
  rigid-body model's effort gain × N·m, N·m where the gain is 1), one row per sample of
  the data, ``t`` the log's own time; the first and last sample of each episode, where the
  model's signals (γ needs k−1 and k+1) do not exist, hold ``nan``. Given the log's own
  stamps (a log resampled or decimated onto the model's grid), one row per stamp inside the
  data's time instead, τ̂ interpolated linearly between the grid's two nearest samples
  (:func:`at_stamps`: ``nan`` where either is ``nan``, so across an episode's edge or a gap).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from ..io.atomic import atomic_write
from ..logs.mapping import UNITS
from ..reproduction.report_plots import plot_torque
from .data import log_samples

__all__ = ["MIN_CORRELATION", "SCALE_FACTOR", "SLOW_SHARE", "acceleration_line", "at_stamps", "effort_delay_line", "velocity_line",
           "effort_scale_warnings",
           "predict_torque_command", "torque_predictions", "training_error_lines", "write_torque_predictions"]

#: Share of samples, the slowest, on which efforts are compared with gravity.
SLOW_SHARE = 0.25
#: A joint is judged where its measured torque correlates with gravity at least this much.
MIN_CORRELATION = 0.5
#: A slope outside [1/SCALE_FACTOR, SCALE_FACTOR] is implausible.
SCALE_FACTOR = 2.0


def _names(model: Any, n: int) -> list[str]:
    robot = getattr(model, "robot_", None)
    names = list(getattr(robot, "joint_names", None) or [])
    return names if len(names) == n else [f"q{j + 1}" for j in range(n)]


def _row(names: list[str], values: list, recorded: list) -> str:
    return ", ".join(f"{name} {float(v):.3g}" if r else f"{name} not recorded"
                     for name, v, r in zip(names, values, recorded))


def training_error_lines(model: Any, data: Any, validation: Any = None) -> list[str]:
    """Lines of the torque error per joint on the training (and validation) data."""
    from ..protocols import torque_error  # deferred: scipy.linalg, tqdm (robodyn.protocols), only for this verb

    lines = []
    for which, part in (("training", data), ("validation", validation)):
        if part is None:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # overflow of a diverged network: shown as inf
            result = torque_error(model, part)
        names, recorded = _names(model, part.n), result["recorded"]
        lines.append(f"{which} torque error (% of the measured torque): "
                     + _row(names, result["torque_rel_rms_pct"], recorded))
        if "filtered_torque_rel_rms_pct" in result:
            lines.append(f"{which} torque error, filtered ({result['filter']}, % of the filtered torque): "
                         + _row(names, result["filtered_torque_rel_rms_pct"], recorded))
    return lines


def velocity_line(model: Any) -> str | None:
    """The note that a log's measured velocity was not used (``velocity="auto"``), with why; None otherwise."""
    check = getattr(model, "velocity_check_", None)
    if not check or getattr(model, "velocity_", "measured") != "positions":
        return None
    share = [100 * x for x in check["disagreement"] if x is not None]
    lags = [1e3 * x for x in check["lag_s"]]
    return (f"velocity from the positions (auto): the log's velocity differs from the positions' derivative by "
            f"{min(share):.3g}-{max(share):.3g} % (more than 5 %) and lags them by {min(lags):.3g}-{max(lags):.3g} ms; "
            "--velocity measured uses it anyway")


def acceleration_line(model: Any) -> str | None:
    """The line that says which source of γ ``acceleration="auto"`` chose, with both scores; None otherwise."""
    scores = getattr(model, "acceleration_scores_", None) or {}
    if len(scores) < 2:
        return None
    chosen = model.acceleration_
    other = next(s for s in scores if s != chosen)
    return (f"acceleration from the {'measured velocity' if chosen == 'velocity' else 'positions'} (auto): "
            f"torque error on the last 20 % of the data {100 * scores[chosen]:.3g} % against {100 * scores[other]:.3g} % "
            f"from the {'measured velocity' if other == 'velocity' else 'positions'} (--acceleration {other} to use it)")


def effort_delay_line(model: Any) -> str | None:
    """The line that names each joint's identified effort delay (ms), None where every one is 0."""
    delay = getattr(model, "effort_delay_", None)
    if delay is None or not np.any(delay):
        return None
    names = _names(model, len(delay))
    shown = ", ".join(f"{name} {1e3 * d:.3g}" for name, d in zip(names, delay))
    return (f"effort delay behind the motion (ms): {shown}; the model's torque for the log is delayed by it "
            "(--effort-delay none fits without)")


def effort_scale_warnings(robot: Any, data: Any, model: Any = None) -> list[str]:
    """Warnings for efforts whose scale or sign contradicts the robot's gravity (module docstring);
    none for a joint whose effort gain the ``model`` holds (``effort_gain_`` ≠ 1: it models the
    effort as gain × N·m, and its fit warned about the gain itself)."""
    gains = getattr(model, "effort_gain_", None)
    if robot is None or getattr(robot, "n", None) != data.n or not hasattr(robot, "gravity"):
        return []
    speed = np.linalg.norm(data.qd if data.qd is not None else np.gradient(data.q, data.Tp, axis=0), axis=1)
    slow = np.flatnonzero(speed <= np.quantile(speed, SLOW_SHARE))
    slow = slow[:: max(1, len(slow) // 2000)]  # a few thousand samples tell a slope
    g = np.asarray(robot.gravity(data.q[slow]), dtype=float)
    tau = data.tau[slow]
    names = list(getattr(robot, "joint_names", None) or [f"q{j + 1}" for j in range(data.n)])
    out = []
    for j in data.effort_joints:
        if gains is not None and len(gains) == data.n and gains[j] != 1.0:
            continue
        gj, tj = g[:, j], tau[:, j]
        steady = np.std(gj) <= 0.2 * abs(np.mean(gj)) and np.std(tj) <= 0.5 * abs(np.mean(tj))
        with np.errstate(all="ignore"):
            follows = abs(np.corrcoef(gj, tj)[0, 1]) >= MIN_CORRELATION
        if not (gj @ gj > 0 and (steady or follows)):
            continue
        slope = float(g[:, j] @ tau[:, j] / (g[:, j] @ g[:, j]))
        if slope < 0 or not 1.0 / SCALE_FACTOR <= slope <= SCALE_FACTOR:
            what = "its sign is flipped" if slope < 0 else "it is not in N·m (N for a prismatic joint)"
            out.append(f"joint {names[j]}: at low speed the measured effort is {slope:.3g} x the URDF's gravity "
                       f"torque ({what}, or the URDF's masses are wrong); fix: check the effort's unit and sign, "
                       "and scale it per joint (--effort-scale)")
    return out


def torque_predictions(model: Any, data: Any) -> tuple[np.ndarray, np.ndarray]:
    """The model's torque τ̂ at every sample of ``data``: t (N,) s in the log's own time and
    τ̂ (N, n) in the log's effort units (``predict_torque``'s), NaN at the first and last sample of each episode."""
    from ..protocols import torque_error  # deferred: scipy.linalg, tqdm (robodyn.protocols), only for this verb

    with np.errstate(all="ignore"):
        series = torque_error(model, data, keep_series=True)["series"]
    bounds = [*data.episode_starts, data.N]
    tau_hat = np.full((data.N, data.n), np.nan)
    inner = np.concatenate([np.arange(a + 1, b - 1) for a, b in zip(bounds[:-1], bounds[1:])])
    tau_hat[inner] = series["tau_hat"]
    t = np.array(data.t, dtype=float)
    per_episode = data.meta.get("episode_meta") or [data.meta]
    for (a, b), meta in zip(zip(bounds[:-1], bounds[1:]), per_episode):
        start = meta.get("t_start", data.meta.get("t_start"))
        if isinstance(start, (int, float)):  # the episode's first stamp on the log's own clock
            t[a:b] = float(start) + data.Tp * np.arange(b - a)
    return t, tau_hat


def at_stamps(t: np.ndarray, values: np.ndarray, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (N, n) on the increasing grid ``t`` (N,) at the ``stamps`` inside
    [t[0], t[-1]] (s): linear between the two grid samples around each, ``nan`` where either
    is ``nan``; a stamp on a grid sample takes that sample. Returns (stamps kept, (M, n))."""
    # "on a grid sample": within a thousandth of a step (a log's clock may count from 1.7e9 s)
    span = 1e-3 * float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    kept = stamps[(stamps >= t[0] - span) & (stamps <= t[-1] + span)]
    right = np.clip(np.searchsorted(t, kept), 1, len(t) - 1)
    left = right - 1
    w = np.clip((kept - t[left]) / (t[right] - t[left]), 0.0, 1.0)[:, None]
    with np.errstate(invalid="ignore"):
        out = (1.0 - w) * values[left] + w * values[right]
    on_left, on_right = np.abs(kept - t[left]) <= span, np.abs(kept - t[right]) <= span
    out[on_left] = values[left[on_left]]
    out[on_right] = values[right[on_right]]
    return kept, out


def write_torque_predictions(path: str, t: np.ndarray, tau_hat: np.ndarray) -> int:
    """Write ``t,tau_hat1..tau_hatn`` (see the module docstring) atomically; the rows predicted."""
    header = "t," + ",".join(f"tau_hat{j + 1}" for j in range(tau_hat.shape[1]))

    def write(f) -> None:
        f.write(header + "\n")
        np.savetxt(f, np.column_stack([t, tau_hat]), fmt="%.17g", delimiter=",")

    atomic_write(path, write, text=True)
    return int(np.isfinite(tau_hat).all(axis=1).sum())


def predict_torque_command(args: Any, model: Any, data: Any) -> None:
    """``robodyn predict --torque [--plot FIG]``: the file, at the log's own stamps where
    ``data`` were resampled or decimated onto the model's grid, the line that says what it
    holds, and the figure of the torque against the measured effort (the torque computed once)."""
    resampling = data.meta.get("resampling")
    resampled = (isinstance(resampling, dict) and resampling.get("resampled")) or data.meta.get("decimation")
    raw = log_samples(args.data, args, model) if resampled else None
    t, tau_hat = torque_predictions(model, data)
    if raw is not None:
        t, tau_hat = at_stamps(t, tau_hat, raw[0])
    unit, factor = _declared_effort_unit(data)
    rows = write_torque_predictions(args.out, t, tau_hat / factor)
    where = (f"the log's own stamps (interpolated from the model's grid, Tp = {data.Tp:g} s)" if raw is not None
             else f"{data.N} samples")
    declared = f", {unit} as the mapping declares" if factor != 1.0 else ""
    print(f"wrote {args.out}: the model's torque at {where}, {rows} rows predicted (nan at the first and last "
          f"sample of each episode), in the log's effort units (the model's effort gain x N·m{declared})")
    if getattr(args, "plot", None):
        _plot_torque(args, model, data, t, tau_hat, raw)


def _declared_effort_unit(data: Any) -> tuple[str, float]:
    """The effort unit a log's mapping declares and its factor to N·m (("N.m", 1.0) if none): the
    readers convert the efforts to N·m, and ``predict --torque`` writes them back in the log's unit."""
    units = data.meta.get("units") if isinstance(data.meta, dict) else None
    unit = units.get("tau") if isinstance(units, dict) else None
    factor = UNITS["tau"].get(unit) if isinstance(unit, str) else None
    return (unit, float(factor)) if factor else ("N.m", 1.0)


def _plot_torque(args: Any, model: Any, data: Any, t: np.ndarray, tau_hat: np.ndarray, raw) -> None:
    """The figure of ``predict --torque --plot``: the joints with an effort, at the rows written."""
    if raw is None:
        tau = data.tau
    else:
        stamps, efforts = raw
        tau = efforts[(np.searchsorted(stamps, t, side="right") - 1).clip(0, len(stamps) - 1)]  # a stamp's last row
    joints = list(data.effort_joints)
    names = [_names(model, data.n)[j] for j in joints]
    rigid = getattr(model, "rigid_body_", model)  # a hybrid's gains are its rigid part's
    gains = np.asarray(getattr(rigid, "effort_gain_", np.ones(data.n)), dtype=float)
    unit = "N·m" if np.all(gains == 1.0) else "effort units"
    relative = plot_torque(t, tau_hat[:, joints], tau[:, joints], names, args.plot,
                           title=f"{getattr(model, 'kind', 'model')} on {str(args.data)[-60:]}", unit=unit)
    print(f"wrote {args.plot}: the torque against the measured effort on {len(joints)} joint(s) "
          f"({', '.join(f'{v:.3g} %' for v in relative)} RMS error)")
