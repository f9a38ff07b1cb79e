"""A rigid-body model's file: its arrays and JSON state, written and read back (checked).

Units: those of :class:`~robodyn.models.rigid_body.RigidBody` (SI, base parameters in the
units of their regressor columns). A file from before the consistent solve loads as
unconstrained (``consistent=False``); one from before effort scales, with gains 1;
one with effort scales (N·m per unit), with gains 1/scale.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..checks import finite_positive, is_real
from ..errors import ModelFileError, SettingsError
from ..identification.regressor import BaseParameters
from ..io.meta import get

__all__ = ["from_state", "to_state"]


def _summary(value: Any) -> dict[str, Any] | None:
    """The consistent solve's summary as the file has it, reduced to plain values (the file
    may come from anyone): prior and method (short strings), ρ and the validation scores."""
    if not isinstance(value, dict):
        return None
    rho = value.get("rho")
    scores = value.get("validation") if isinstance(value.get("validation"), dict) else {}
    return {"prior": str(value.get("prior", ""))[:20], "method": str(value.get("method", ""))[:60],
            "rho": float(rho) if is_real(rho) else float("nan"),
            "validation": {str(k)[:20]: float(v) for k, v in list(scores.items())[:20]
                           if is_real(v)}}


def to_state(self: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and JSON state of a fitted RigidBody's model file."""
    finite = np.isfinite(self.base_std_)
    arrays = {"base_parameters": self.base_parameters_, "full_parameters": self.full_parameters_,
              "base_std": np.where(finite, self.base_std_, 0.0), "base_beta": self.base_.beta,
              "joint_sigma": self.joint_sigma_, "effort_gain": self.effort_gain_}
    if np.any(self.effort_delay_):  # files of models without a delay stay as they were
        arrays["effort_delay"] = self.effort_delay_
    state = {"base": {"independent": list(self.base_columns_), "tol": self.base_.tol,
                      "names": list(self.base_names_), "unexcited": np.flatnonzero(~finite).tolist()},
             "robot": self.robot_.describe(), "rank": self.rank_, "condition_number": self.condition_number_,
             "training": {"residual_rms": self.residual_rms_.tolist(), "rows_used": self.rows_used_.tolist(),
                          "n_samples": self.n_samples_, "episodes": self.n_episodes_, "fit_time_s": self.fit_time_,
                          "training_data": self.training_data_meta_},
             "consistent": self.consistent_, "fitted_joints": self.fitted_joints_.tolist(),
             "acceleration": self.acceleration_, "velocity": self.velocity_, "velocity_check": self.velocity_check_}
    return arrays, state


def from_state(cls: Any, params: dict[str, Any], arrays: dict[str, np.ndarray], state: dict[str, Any], *, n: int,
               Tp: float, source: str) -> Any:
    """A fitted RigidBody from its model file's parts (checked: ModelFileError naming the file)."""

    def fail(problem: str) -> ModelFileError:
        return ModelFileError(f"{source}: {problem}; fix: the file is damaged, retrain the model")

    model = cls(**{"consistent": False, **cls.decode_filter(params, source)})  # older files: unconstrained
    try:
        model._validate_params()
    except SettingsError as exc:
        raise fail(f"its settings are not valid ({' '.join(str(exc).split())[:160]})") from None
    robot = model._make_robot(ModelFileError, source, Path(source).resolve().parent)
    if robot.n != n:
        raise fail(f"its robot has {robot.n} joints but the file says n = {n}")
    names = model._columns(robot)
    p, opts = len(names), dict(source=source, error=ModelFileError, root="state")
    cols = get(state, "base.independent", "int-list", required=True, minimum=0, maximum=p - 1,
               increasing=True, **opts)
    r = len(cols)
    shapes = {"base_parameters": (r,), "base_std": (r,), "base_beta": (r, p - r), "full_parameters": (p,),
              "joint_sigma": (n,)}
    for name, shape in shapes.items():
        a = arrays.get(name)
        if a is None or np.shape(a) != shape or r == 0:
            raise fail(f"array {name!r} has shape {None if a is None else np.shape(a)}, expected {shape}")
        if not np.all(np.isfinite(a)) or (name.endswith(("std", "sigma")) and np.any(a < 0)):
            raise fail(f"array {name!r} holds NaN, Inf or negative deviations")
    a = {name: np.asarray(arrays[name], dtype=float) for name in shapes}
    unexcited = get(state, "base.unexcited", "int-list", default=[], minimum=0, maximum=r - 1, **opts)
    base = BaseParameters(independent=tuple(cols), dependent=tuple(sorted(set(range(p)) - set(cols))),
                          beta=a["base_beta"], rank=r, p=p, r_diag=np.empty(0),
                          tol=get(state, "base.tol", float, default=0.0, minimum=0, **opts))
    labels = get(state, "base.names", list, default=[], **opts)
    training = get(state, "training", dict, default={}, **opts)
    residual = get(state, "training.residual_rms", "number-list", length=n, minimum=0,
                   default=[np.nan] * n, **opts)
    used = get(state, "training.rows_used", "int-list", length=n, minimum=0, default=[0] * n, **opts)
    model.robot_, model.base_, model.base_columns_, model.n_base_ = robot, base, tuple(cols), r
    model.base_parameters_, model.full_parameters_ = a["base_parameters"], a["full_parameters"]
    model.base_std_ = np.where(np.isin(np.arange(r), unexcited), np.inf, a["base_std"])
    model.base_names_ = [str(s)[:400] for s in labels] if len(labels) == r else base.describe(names)
    model.rank_ = get(state, "rank", int, default=r, minimum=0, maximum=r, **opts)
    model.condition_number_ = get(state, "condition_number", float, default=float("inf"), **opts)
    model.residual_rms_, model.rows_used_ = np.asarray(residual, dtype=float), np.asarray(used)
    model.joint_sigma_, model.n_, model.Tp_ = a["joint_sigma"], n, Tp
    model.n_samples_ = get(training, "n_samples", int, default=0, minimum=0, **opts)
    model.n_episodes_ = get(training, "episodes", int, default=1, minimum=1, **opts)
    fit_time, data_meta = training.get("fit_time_s"), training.get("training_data")
    model.fit_time_ = float(fit_time) if finite_positive(fit_time) else float("nan")
    model.training_data_meta_ = data_meta if isinstance(data_meta, dict) else {}
    summary = state.get("consistent")
    model.consistent_ = _summary(summary)
    name = "effort_gain" if "effort_gain" in arrays else "effort_scale"  # older files: N·m per effort unit
    gains = arrays.get(name)
    ok = gains is not None and np.shape(gains) == (n,) and np.all(np.isfinite(gains)) and np.all(gains != 0)
    if gains is not None and not ok:
        raise fail(f"array {name!r} is not n finite nonzero gains")
    gains = np.asarray(gains, dtype=float) if ok else np.ones(n)
    model.effort_gain_ = gains if name == "effort_gain" else 1.0 / gains
    model.effort_scale_ = 1.0 / model.effort_gain_
    used = state.get("acceleration", model.acceleration)  # older files: the setting (never "auto" there)
    if used not in ("position", "velocity"):
        raise fail(f"its acceleration {str(used)[:40]!r} is not 'position' or 'velocity'")
    model.acceleration_, model.acceleration_scores_ = used, {}
    velocity = state.get("velocity", "measured")  # older files: the measured velocity, where given
    if velocity not in ("measured", "positions"):
        raise fail(f"its velocity {str(velocity)[:40]!r} is not 'measured' or 'positions'")
    check = state.get("velocity_check")
    model.velocity_, model.velocity_check_ = velocity, check if isinstance(check, dict) else None
    delay = arrays.get("effort_delay")  # older files, and models without a delay: none
    if delay is not None and not (np.shape(delay) == (n,) and np.all(np.isfinite(delay)) and np.all(delay >= 0)):
        raise fail("array 'effort_delay' is not n finite delays >= 0 (s)")
    model.effort_delay_ = np.zeros(n) if delay is None else np.asarray(delay, dtype=float)
    model.fitted_joints_ = np.asarray(get(state, "fitted_joints", "int-list", default=list(range(n)), minimum=0,
                                          maximum=n - 1, increasing=True, **opts), dtype=int)
    model._set_weights()
    return model
