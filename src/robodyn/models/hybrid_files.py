"""Model files of the hybrid model: its settings, its rigid-body part and its network.

A hybrid model file is an ordinary model file (:mod:`robodyn.io.model_files`, kind
``"Hybrid"``). Its settings hold the rigid-body estimator's as ``{"RigidBody": {...}}``; its
arrays are the rigid-body part's (named ``rb_<name>``, read back by
:meth:`RigidBody.from_state <robodyn.models.rigid_body.RigidBody.from_state>`, which finds a
URDF only beside the model file) and the network's; its state holds the rigid-body part's
state under ``"rigid_body"`` and the network's under ``"residual"``. Every array is written
as float64 and read back as it was, so a reloaded model computes bit for bit what the saved
one did.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ModelFileError, SettingsError
from ..io.meta import get
from .base import finite_positive, is_int
from .residual import features
from .rigid_body import RigidBody

__all__ = ["HybridFiles", "RB_PREFIX"]

#: Prefix of the rigid-body part's arrays in a hybrid model file.
RB_PREFIX = "rb_"
_TAG = "RigidBody"


class HybridFiles:
    """Mixin of :class:`~.hybrid.Hybrid` (listed first in its bases): files in and out."""

    def stored_params(self) -> dict[str, Any]:
        stored = super().stored_params()  # type: ignore[misc]
        if isinstance(self.rigid_body, RigidBody):  # type: ignore[attr-defined]
            stored["rigid_body"] = {_TAG: self.rigid_body.stored_params()}  # type: ignore[attr-defined]
        return stored

    @classmethod
    def params_from_json(cls, stored: dict[str, Any], source: str) -> dict[str, Any]:
        value = stored.get("rigid_body")
        if value is not None:
            if not (isinstance(value, dict) and set(value) == {_TAG} and isinstance(value[_TAG], dict)):
                raise ModelFileError(f"{source}: setting 'rigid_body' is {str(value)[:60]}, not rigid-body "
                                     "settings; fix: retrain the model")
            stored = {**stored, "rigid_body": RigidBody(**RigidBody.params_from_json(value[_TAG], source))}
        return super().params_from_json(stored, source)  # type: ignore[misc]

    def to_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        rb_arrays, rb_state = self.rigid_body_.to_state()  # type: ignore[attr-defined]
        arrays = {f"{RB_PREFIX}{k}": v for k, v in rb_arrays.items()}
        arrays.update(weights=self.weights_, bound=self.bound_, target_scale=self.target_scale_,  # type: ignore[attr-defined]
                      input_centre=self.input_centre_, input_inverse_scale=self.input_inverse_scale_)  # type: ignore[attr-defined]
        state = {"rigid_body": rb_state,
                 "residual": {"effort_joints": self.effort_joints_.tolist(),  # type: ignore[attr-defined]
                              "n_params": int(np.size(self.weights_))},  # type: ignore[attr-defined]
                 "training": {"loss_scaled": self.loss_, "val_loss_scaled": self.val_loss_,  # type: ignore[attr-defined]
                              "val_loss_rigid_body": self.val_loss_rigid_body_,  # type: ignore[attr-defined]
                              "n_epochs": self.n_iter_, "stop_reason": self.stop_reason_,  # type: ignore[attr-defined]
                              "fit_time_s": self.fit_time_, "residual_fit_time_s": self.residual_fit_time_,  # type: ignore[attr-defined]
                              "episodes": self.n_episodes_, "samples": self.n_samples_,  # type: ignore[attr-defined]
                              "training_data": self.training_data_meta_}}  # type: ignore[attr-defined]
        return arrays, state

    @classmethod
    def from_state(cls, params, arrays, state, *, n, Tp, source):
        def fail(problem: str) -> ModelFileError:
            return ModelFileError(f"{source}: {problem}; fix: the file is damaged, retrain the model")

        model = cls(**params)
        estimator = model.rigid_body_estimator()
        rb_arrays = {k[len(RB_PREFIX):]: v for k, v in arrays.items() if k.startswith(RB_PREFIX)}
        rb_state = get(state, "rigid_body", dict, required=True, source=source, error=ModelFileError)
        rb_params = {k: v for k, v in estimator.get_params(deep=False).items() if k not in RigidBody.runtime_params}
        rb = RigidBody.from_state(rb_params, rb_arrays, rb_state, n=n, Tp=Tp, source=source)
        joints = get(state, "residual.effort_joints", "int-list", required=True, minimum=0, maximum=n - 1,
                     increasing=True, source=source, error=ModelFileError)
        if not joints:
            raise fail("its residual acts on no joint")
        m = len(joints)
        d = features(np.zeros((1, n)), np.zeros((1, n)), model.inputs, np.asarray(joints)).shape[1]
        try:
            net = model._network(n, m)
        except SettingsError as exc:
            raise fail(str(exc)) from None
        shapes = {"weights": (m, net.n_params) if model.inputs == "joint" else (net.n_params,), "bound": (m,), "target_scale": (m,), "input_centre": (d,),
                  "input_inverse_scale": (d,)}
        for name, shape in shapes.items():
            a = arrays.get(name)
            if a is None or np.shape(a) != shape or not np.all(np.isfinite(a)):
                raise fail(f"array {name!r} is missing, not finite or of shape "
                           f"{None if a is None else np.shape(a)}, expected {shape}")
        if np.any(arrays["bound"] <= 0) or np.any(arrays["target_scale"] <= 0):
            raise fail("its output bounds or target scales are not positive")
        model._net, model.rigid_body_, model.effort_joints_ = net, rb, np.asarray(joints, dtype=np.int64)
        model._n_joints = n
        model.weights_, model.bound_, model.target_scale_ = arrays["weights"], arrays["bound"], arrays["target_scale"]
        model.input_centre_, model.input_inverse_scale_ = arrays["input_centre"], arrays["input_inverse_scale"]
        training = get(state, "training", dict, default={}, source=source, error=ModelFileError)
        _read_training(model, training)
        model.Tp_, model.n_ = Tp, n
        return model


def _number(value: Any) -> float:
    return float(value) if finite_positive(value) or value == 0 else float("nan")


def _read_training(model: Any, training: dict[str, Any]) -> None:
    """The training summary of a file (what it lacks or mangles reads as nan / 0 / unknown)."""
    model.loss_, model.val_loss_ = _number(training.get("loss_scaled")), _number(training.get("val_loss_scaled"))
    model.val_loss_rigid_body_ = _number(training.get("val_loss_rigid_body"))
    model.fit_time_ = _number(training.get("fit_time_s"))
    model.residual_fit_time_ = _number(training.get("residual_fit_time_s"))
    epochs, episodes, samples = (training.get(k) for k in ("n_epochs", "episodes", "samples"))
    model.n_iter_ = int(epochs) if is_int(epochs) else 0
    model.n_episodes_ = int(episodes) if is_int(episodes) else 0
    model.n_samples_ = int(samples) if is_int(samples) else 0
    model.stop_reason_ = str(training.get("stop_reason", "unknown"))[:20]
    model.loss_history_ = model.val_loss_history_ = None
    meta = training.get("training_data", {})
    model.training_data_meta_ = meta if isinstance(meta, dict) else {}
