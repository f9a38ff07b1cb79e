"""A model's scores: one-step Qav/Qmax beside the naive and oracle floors
(:mod:`robodyn.floors`, re-exported here), the torque error and the protocols beyond one
step (:mod:`robodyn.protocols`), with the advice a person should read before trusting it.

Units: predictions and data in rad; Qav and Qmax reported in degrees (where a person reads).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .data import Dataset
from .errors import check_fitted
from .floors import (MAX_URDF_BYTES, lagged_prediction, naive_prediction, oracle_gamma, oracle_prediction,
                     oracle_robot, quality_indexes, robot_from_meta)

# the floors (robodyn.floors) stay importable from here, as they were before they moved
__all__ = ["MAX_URDF_BYTES", "evaluate", "lagged_prediction", "naive_prediction", "oracle_gamma", "oracle_prediction",
           "oracle_robot", "quality_indexes", "robot_from_meta"]


def _torque_text(model) -> str:
    """The torque a model's discretisation feeds it, as the protocol line names it."""
    if getattr(model, "discretisation", "paper") == "zoh":
        return "(tau(k-1) + tau(k))/2"
    return "tau(k)"


def _pop_series(out: dict):
    """Remove every ``"series"`` from a protocol's result (nested too, e.g. computed
    torque's per-controller runs); return them (one, or a dict by run), or None."""
    if "series" in out:
        return out.pop("series")
    nested = {k: v.pop("series") for k, v in out.items() if isinstance(v, dict) and "series" in v}
    return nested or None


def _spd_fraction(model, q: np.ndarray, most: int = 5000) -> float:
    """The fraction of (at most ``most``, evenly spread) samples where the model's M is
    symmetric positive definite (no true robot needed)."""
    sample = q[np.unique(np.linspace(0, len(q) - 1, min(most, len(q))).astype(int))]
    with np.errstate(all="ignore"):
        M = np.asarray(model.inertia(sample), dtype=float)
        finite = np.all(np.isfinite(M), axis=(1, 2))
        symmetric = finite & np.all(np.isclose(M, M.transpose(0, 2, 1), rtol=1e-8, atol=1e-12), axis=(1, 2))
        positive = np.zeros(len(M), dtype=bool)
        if symmetric.any():
            positive[symmetric] = np.linalg.eigvalsh(M[symmetric])[:, 0] > 0
    return float(np.mean(symmetric & positive))


def advice(scores: dict) -> list[str]:
    """The warnings a person should read before trusting a model (one line each): it loses
    to the naive predictor, its M is not positive definite, or its torque error exceeds
    the torque itself."""
    lines = []
    skill = np.asarray([np.nan if v is None else v for v in scores.get("skill", [])], dtype=float)
    losing = [j + 1 for j, v in enumerate(skill) if v >= 1]  # NaN: a joint not scored (no effort)
    if losing:
        shown = ", ".join(f"q{j} ({skill[j - 1]:.3g})" for j in losing)
        near = all(skill[j - 1] < 2 for j in losing)
        lines.append(f"the model loses to the naive predictor 2q(k) - q(k-1) on {shown} "
                     "(skill = Qav / naive Qav >= 1): " + (
                         "its one-step acceleration is no nearer the measured one than 0 is; on a measured log "
                         "that means a torque error larger than the inertial torque (docs/real_robots.md): read "
                         "the torque error" if near else "it has learnt nothing usable there"))
    spd = scores.get("spd_fraction")
    if spd is not None and spd < 1:
        lines.append(f"the identified M is not symmetric positive definite at {100 * (1 - spd):.3g}% "
                     "of the samples: it is no inertia matrix there")
    torque = np.asarray([np.nan if v is None else v for v in scores.get("torque_rel_rms_pct", [])], dtype=float)
    recorded = scores.get("torque", {}).get("recorded") or [True] * len(torque)
    large = [j + 1 for j, (v, r) in enumerate(zip(torque, recorded)) if r and not v <= 100]
    if large:
        lines.append("the torque error exceeds the torque itself on " + ", ".join(f"q{j}" for j in large)
                     + " (torque_rel_rms_pct > 100)")
    return lines


def _check_model(model) -> None:
    if isinstance(model, (str, bytes)) or hasattr(model, "__fspath__"):
        raise TypeError(f"model must be a fitted robodyn model, got {type(model).__name__}; "
                        "load a model file first with rd.load_model(path)")
    if not hasattr(model, "predict") or not hasattr(model, "kind"):
        raise TypeError(f"model must be a fitted robodyn model (NIIM, IIM, ...), got {type(model).__name__}")
    check_fitted(model)


def _run_protocols(result: dict, series: dict, unavailable: dict, model, dataset: Dataset, robot,
                   options: dict) -> None:
    """The protocols beyond one step (see :func:`evaluate`), into ``result``; their time
    series into ``series`` and the reasons a protocol could not run into ``unavailable``."""
    from . import protocols  # deferred: scipy.linalg, tqdm (through robodyn.protocols)

    keep_series, floors = options["keep_series"], options["floors"]
    reference, controller = options["reference"], options["controller"]

    def protocol(key: str, run) -> None:
        # NumPy's floating-point errors on the way to a divergence are expected: the
        # protocols detect and report it. Warnings are not silenced: they reach the caller.
        with np.errstate(all="ignore"):
            out = run()
        found = _pop_series(out)
        if keep_series and found is not None:
            series[key] = found
        result[key] = out

    protocol("torque", lambda: protocols.torque_error(model, dataset, keep_series=keep_series, robot=robot))
    result["torque_rel_rms_pct"] = result["torque"]["torque_rel_rms_pct"]
    if "oracle_torque_rel_rms_pct" in result["torque"]:  # the true model through the model's pipeline
        result["oracle_torque_rel_rms_pct"] = result["torque"]["oracle_torque_rel_rms_pct"]
    if options["free_run"]:
        protocol("free_run", lambda: protocols.free_run(model, dataset, keep_series=keep_series))
    if options["closed_loop"]:
        if reference is None:
            reference, why = protocols.reference_from_meta(dataset.meta, n=dataset.n)
            unavailable["closed_loop"] = "" if reference is not None else why
        if controller is None and reference is not None:
            if robot is None:
                unavailable["closed_loop"] = "the data's controller needs the robot; pass --robot"
            else:
                controller, why = protocols.controller_from_meta(dataset.meta, robot)
                if controller is None:
                    unavailable["closed_loop"] = why
        if reference is not None and controller is not None:
            protocol("closed_loop", lambda: protocols.closed_loop(model, dataset, reference, controller,
                                                                  robot=robot if floors else None,
                                                                  keep_series=keep_series))
    if options["computed_torque"]:
        if robot is None:
            unavailable["control"] = "computed torque runs the true robot; pass --robot"
        else:
            ref = reference
            if ref is None:
                ref, why = protocols.reference_from_meta(dataset.meta, n=dataset.n)
            if ref is None:
                unavailable["control"] = why
            else:
                protocol("control", lambda: protocols.computed_torque_tracking(
                    robot, model, ref, duration=float(dataset.t[-1] - dataset.t[0]), Tp=dataset.Tp,
                    keep_series=keep_series, floors=floors))
    if options["inertia"] and robot is not None:
        protocol("inertia", lambda: protocols.inertia_errors(model, robot, dataset))


def evaluate(model, dataset: Dataset, *, robot=None, oracle_reason: str = "", free_run: bool = True,
             closed_loop: bool = False, computed_torque: bool = False, inertia: bool = True,
             controller=None, reference=None, keep_series: bool = False, floors: bool = True) -> dict:
    """Qav/Qmax of ``model`` on ``dataset`` beside the naive and oracle floors, and the
    protocols beyond one step (:mod:`robodyn.protocols`).

    Parameters
    ----------
    model : a fitted robodyn model (NIIM, IIM, RigidBody, ...)
    dataset : Dataset
    robot : Robot, optional
        The true robot (oracle floor, inertia errors, computed torque); default a built-in
        robot named in ``dataset.meta``. Where none is known, ``"oracle"`` is absent and
        ``"oracle_unavailable"`` says why.
    oracle_reason : str
        Why no robot is given, when the caller already knows (shown as is).
    free_run : bool
        The model integrated open loop with the recorded torques (default on).
    closed_loop : bool
        The model as the plant under the data's controller along its reference.
    computed_torque : bool
        The true robot under computed torque with the model's M and H (needs the robot).
    inertia : bool
        The model's M against the true M (where the robot is known; default on).
    controller, reference : optional
        For ``closed_loop``: default rebuilt from the data's meta (with the true robot as
        the controller's model).
    keep_series : bool
        Keep the protocols' time series (for figures) under ``"series"``.
    floors : bool
        Also run the multi-step protocols' floors (the true robot as the plant in closed
        loop; computed torque with the true model and PD only). They do not depend on the
        model: a caller comparing many models on the same data runs them once.

    Returns
    -------
    dict
        ``Qav_deg``, ``Qmax_deg`` (lists, n); ``naive`` and, where known, ``oracle`` in the
        same shape; ``skill`` (Qav / naive Qav); ``torque_rel_rms_pct``; ``free_run``,
        ``closed_loop``, ``control``, ``inertia`` as asked and possible (with a reason
        under ``"unavailable"`` where not); ``target_error`` and ``condition_number`` for
        the paper's networks; ``warnings`` (the model's own, raised while it predicted, also
        under ``model_warnings``); ``protocol``, ``N``, ``model``. Non-finite
        numbers are left as they are here (``robodyn.io.meta.dumps_json`` writes null).
    """
    from . import protocols  # deferred: scipy.linalg, tqdm (through robodyn.protocols)
    from .models.base import check_dataset  # deferred: scipy.linalg, pinocchio, tqdm (through robodyn.models.base)

    _check_model(model)
    dataset = check_dataset(dataset)
    model.check_compatible(dataset)
    if len(dataset.episode_starts) > 1:
        return _evaluate_episodes(model, dataset, robot=robot, oracle_reason=oracle_reason, inertia=inertia)
    q_true = dataset.q[2:]
    effort = np.asarray(dataset.effort_joints, dtype=int)
    partial = len(effort) < dataset.n  # efforts on some joints: predict those rows only
    q_pred, messages, model_warnings = _one_step(model, dataset, effort, partial)
    result: dict[str, Any] = quality_indexes(q_pred, q_true)
    result["naive"] = quality_indexes(naive_prediction(dataset), q_true)
    series: dict[str, Any] = {}
    if keep_series:
        series["one_step"] = {"t": dataset.t[2:], "model": q_pred, "naive": naive_prediction(dataset), "q": q_true}
    robot = _oracle_floor(result, series, model, dataset, robot, oracle_reason, partial)
    result["skill"] = protocols.skill(result, result["naive"])["skill"]
    unavailable: dict[str, str] = {}
    _run_protocols(result, series, unavailable, model, dataset, robot, dict(
        free_run=free_run, closed_loop=closed_loop, computed_torque=computed_torque, inertia=inertia,
        controller=controller, reference=reference, keep_series=keep_series, floors=floors))
    unavailable = {k: v for k, v in unavailable.items() if v}
    if unavailable:
        result["unavailable"] = unavailable
    _model_scores(result, model, dataset)
    _describe_run(result, model, dataset, effort, partial, messages, model_warnings)
    if keep_series:
        result["series"] = series
    return result


def _one_step(model, dataset: Dataset, effort: np.ndarray, partial: bool) -> tuple[np.ndarray, list[str], list[str]]:
    """The model's one-step prediction (N-2, n) rad, the warnings to show and the model's own."""
    from . import protocols  # deferred: scipy.linalg, tqdm (through robodyn.protocols)

    with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
        warnings.simplefilter("always")
        q_pred = protocols.partial_prediction(model, dataset) if partial else model.predict(dataset)
    messages = list(dict.fromkeys(str(w.message) for w in caught))
    model_warnings = list(messages)
    if not np.all(np.isfinite(q_pred[:, effort])):
        messages.append("the model's prediction overflowed (non-finite values); its scores are null")
    return q_pred, messages, model_warnings


def _oracle_floor(result: dict, series: dict, model, dataset: Dataset, robot, oracle_reason: str, partial: bool):
    """Score the oracle floor where the robot is known (given, or rebuilt from the data's
    meta), else say why not; the robot (or None)."""
    from . import protocols  # deferred: scipy.linalg, tqdm (through robodyn.protocols)

    if robot is None:
        robot, reason = oracle_robot(dataset.meta)
        oracle_reason = oracle_reason or reason
    discretisation = getattr(model, "discretisation", "paper")
    if robot is not None:
        q_oracle = (protocols.partial_prediction(robot, dataset, discretisation) if partial
                    else oracle_prediction(dataset, robot, discretisation))
        result["oracle"] = quality_indexes(q_oracle, dataset.q[2:])
        result["oracle"]["discretisation"] = discretisation
        if "one_step" in series:
            series["one_step"]["oracle"] = q_oracle
    else:
        result["oracle_unavailable"] = oracle_reason or "the data name no robot"
    return robot


def _model_scores(result: dict, model, dataset: Dataset) -> None:
    """What only some kinds have: the error of their own target, the condition number of
    their inertia, and (every kind) the share of samples where M is positive definite."""
    if hasattr(model, "predict_target"):
        with np.errstate(all="ignore"):
            target_error = model.predict_target(dataset) - model.true_target(dataset)
            if model.target_name == "tau" and len(dataset.effort_joints) < dataset.n:  # not recorded: not scored
                target_error[:, np.setdiff1d(np.arange(dataset.n), dataset.effort_joints)] = np.nan
            result["target_error"] = {
                "quantity": model.target_name,
                "unit": model.target_unit,
                "rms": np.sqrt(np.mean(target_error**2, axis=0)).tolist(),
                "max": np.abs(target_error).max(axis=0).tolist(),
            }
    if hasattr(model, "condition_number"):
        with np.errstate(all="ignore"):
            cond = model.condition_number(dataset.q[1:-1])
        result["condition_number"] = {"max": float(np.max(cond)), "median": float(np.median(cond))}
    result["spd_fraction"] = _spd_fraction(model, dataset.q[1:-1])


def _describe_run(result: dict, model, dataset: Dataset, effort: np.ndarray, partial: bool, messages: list[str],
                  model_warnings: list[str]) -> None:
    """The warnings (with the advice), the protocol line, N, the kind and where it beats the naive floor."""
    messages += advice(result)
    result["warnings"] = messages
    result["model_warnings"] = model_warnings
    result["protocol"] = f"one-step: q(k+1) predicted from measured q(k), q(k-1), {_torque_text(model)}, k = 1..N-2"
    if partial:
        result["protocol"] += ("; efforts on joints " + ",".join(str(j + 1) for j in effort) + " only: their rows "
                               "predicted with the other joints' acceleration from the past, the others not recorded")
        result["one_step_recorded"] = np.isin(np.arange(dataset.n), effort).tolist()
    result["N"] = int(len(dataset.q[2:]))
    result["model"] = model.kind
    ours = np.asarray(result["Qav_deg"], dtype=float)
    result["beats_naive_Qav"] = (np.isfinite(ours) & (ours < np.asarray(result["naive"]["Qav_deg"]))).tolist()


def _pooled(parts: list[dict], weights: np.ndarray) -> dict:
    """Qav (sample-weighted mean) and Qmax (max) of the episodes' scores ``parts``."""
    qav = np.array([p["Qav_deg"] for p in parts], dtype=float)
    qmax = np.array([p["Qmax_deg"] for p in parts], dtype=float)
    return {"Qav_deg": (weights @ qav / weights.sum()).tolist(), "Qmax_deg": qmax.max(axis=0).tolist()}


def _evaluate_episodes(model, dataset: Dataset, *, robot, oracle_reason: str, inertia: bool) -> dict:
    """:func:`evaluate` of a dataset that joins several episodes: the one-step and torque
    scores of each episode (γ never across a seam), pooled over all samples; the protocols
    that follow a reference (free run, closed loop, computed torque) need one record."""
    from . import protocols  # deferred: scipy.linalg, tqdm (through robodyn.protocols)

    if robot is None:
        robot, reason = oracle_robot(dataset.meta)
        oracle_reason = oracle_reason or reason
    parts = [evaluate(model, episode, robot=robot, oracle_reason=oracle_reason, free_run=False, inertia=False)
             for episode in dataset.episodes()]
    N = np.array([p["N"] for p in parts], dtype=float)
    result: dict[str, Any] = _pooled(parts, N)
    result["naive"] = _pooled([p["naive"] for p in parts], N)
    if all("oracle" in p for p in parts):
        result["oracle"] = _pooled([p["oracle"] for p in parts], N)
        result["oracle"]["discretisation"] = parts[0]["oracle"]["discretisation"]
    else:
        result["oracle_unavailable"] = parts[0].get("oracle_unavailable", "the data name no robot")
    with np.errstate(all="ignore"):
        result["skill"] = (np.array(result["Qav_deg"]) / np.array(result["naive"]["Qav_deg"])).tolist()
        # pooled relative RMS torque error: 100·sqrt(Σ‖e‖²)/sqrt(Σ‖τ‖²) over all episodes
        rms = np.array([p["torque"]["torque_rms_error"] for p in parts], dtype=float)
        trms = np.array([p["torque"]["torque_rms"] for p in parts], dtype=float)
        rows = np.array([p["torque"]["N"] for p in parts], dtype=float)[:, None]
        tau2 = (rows * trms**2).sum(0)
        pooled = 100.0 * np.sqrt((rows * rms**2).sum(0) / tau2)
    result["torque"] = {"torque_rel_rms_pct": pooled.tolist(),
                        "torque_rms_error": np.sqrt((rows * rms**2).sum(0) / rows.sum()).tolist(),
                        "torque_rms": np.sqrt(tau2 / rows.sum()).tolist(),
                        "discretisation": parts[0]["torque"]["discretisation"],
                        "filter": parts[0]["torque"].get("filter", "none"), "N": int(rows.sum()),
                        "recorded": parts[0]["torque"].get("recorded")}
    if all("filtered_torque_rms" in p["torque"] for p in parts):  # the filtered figure, pooled the same way
        with np.errstate(all="ignore"):
            frms = np.array([p["torque"]["filtered_torque_rms_error"] for p in parts], dtype=float)
            ftau = np.array([p["torque"]["filtered_torque_rms"] for p in parts], dtype=float)
            result["torque"]["filtered_torque_rel_rms_pct"] = (
                100.0 * np.sqrt((rows * frms**2).sum(0) / (rows * ftau**2).sum(0))).tolist()
    result["torque_rel_rms_pct"] = result["torque"]["torque_rel_rms_pct"]
    if all("oracle_torque_rel_rms_pct" in p for p in parts):  # pooled as the model's, same τ
        with np.errstate(all="ignore"):
            orms = np.array([p["torque"]["oracle_torque_rms_error"] for p in parts], dtype=float)
            result["oracle_torque_rel_rms_pct"] = (100.0 * np.sqrt((rows * orms**2).sum(0) / tau2)).tolist()
        result["torque"]["oracle_torque_rel_rms_pct"] = result["oracle_torque_rel_rms_pct"]
    result["spd_fraction"] = float(N @ np.array([p["spd_fraction"] for p in parts], dtype=float) / N.sum())
    result["unavailable"] = {"multi_step": f"the data join {len(parts)} episodes; free run, closed loop and "
                                           "computed torque follow one reference: evaluate one record"}
    result["episodes"] = [{"N": p["N"], "skill": p["skill"], "torque_rel_rms_pct": p["torque_rel_rms_pct"]}
                          for p in parts]
    # what needs configurations only, not q̇ or γ, runs on all samples at once
    if inertia and robot is not None:
        with np.errstate(all="ignore"):  # a model's M may overflow; the errors report it
            result["inertia"] = protocols.inertia_errors(model, robot, dataset)
    if hasattr(model, "condition_number"):
        with np.errstate(all="ignore"):
            cond = model.condition_number(dataset.q)
        result["condition_number"] = {"max": float(np.max(cond)), "median": float(np.median(cond))}
    result["warnings"] = sorted({w for p in parts for w in p["warnings"]})
    result["model_warnings"] = sorted({w for p in parts for w in p["model_warnings"]})
    result["protocol"] = (f"one-step: q(k+1) predicted from measured q(k), q(k-1), {_torque_text(model)}, "
                          f"k = 1..N_e-2 within "
                          f"each of {len(parts)} episodes, pooled")
    result["N"] = int(N.sum())
    result["model"] = model.kind
    ours_q = np.asarray(result["Qav_deg"], dtype=float)
    result["beats_naive_Qav"] = (np.isfinite(ours_q) & (ours_q < np.asarray(result["naive"]["Qav_deg"]))).tolist()
    return result
