"""Model files of the paper's networks (NIIM, IIM): what they write and how they read it back.

A NIIM or IIM model file is an ordinary model file (:mod:`robodyn.io.model_files`). Its arrays
are ``weights`` (n, P), the network on raw SI signals, and ``weights_scaled`` (n, P), the same
network as trained on scaled signals; its state holds the architecture (``hidden``,
``activation``, ``n_params``), the scaling and the training's record (scaled loss, epochs and
stop reason per joint, fit time, the training data's meta). Every entry is checked on reading
as any untrusted file's, and a file written by an earlier version loads as it did.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ModelFileError
from ..io.meta import get
from .base import finite_positive
from .network import StructuredNetwork

__all__ = ["StructuredFiles"]


class StructuredFiles:
    """Mixin of :class:`~.paper_networks.StructuredModel` (listed first in its bases): files in
    and out."""

    def to_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {"weights": self.weights_, "weights_scaled": self.weights_scaled_}  # type: ignore[attr-defined]
        state = {
            "architecture": {"hidden": [int(h) for h in self.hidden],  # type: ignore[attr-defined]
                             "activation": self.activation,  # type: ignore[attr-defined]
                             "n_params": self.network_.n_params},  # type: ignore[attr-defined]
            "scaling": self.scaling_,  # type: ignore[attr-defined]
            "training": {
                "loss_scaled": self.loss_.tolist(),  # type: ignore[attr-defined]
                "n_epochs": self.n_iter_.tolist(),  # type: ignore[attr-defined]
                "stop_reason": list(self.stop_reason_),  # type: ignore[attr-defined]
                "fit_time_s": self.fit_time_,  # type: ignore[attr-defined]
                "training_data": self.training_data_meta_,  # type: ignore[attr-defined]
            },
        }
        return arrays, state

    @classmethod
    def from_state(cls, params, arrays, state, *, n, Tp, source):
        model = cls(**params)
        network = StructuredNetwork(n, n, n, 2 * n, tuple(model.hidden), model.activation)  # type: ignore[attr-defined]
        weights = arrays.get("weights")
        if weights is None:
            raise ModelFileError(f"{source}: array 'weights' is missing; fix: pass a model file written by robodyn")
        if weights.shape != (n, network.n_params):
            raise ModelFileError(f"{source}: 'weights' has shape {weights.shape}, expected ({n}, {network.n_params}) "
                                 f"for hidden={tuple(model.hidden)}; fix: the file is damaged, retrain the model")
        scaled = arrays.get("weights_scaled", weights)
        if scaled.shape != weights.shape:
            raise ModelFileError(f"{source}: 'weights_scaled' has shape {scaled.shape}, expected {weights.shape}; "
                                 "fix: the file is damaged, retrain the model")
        training = get(state, "training", dict, default={}, source=source, error=ModelFileError)
        model.network_ = network
        model.weights_ = weights
        model.weights_scaled_ = scaled
        model.scaling_ = get(state, "scaling", dict, default={}, source=source, error=ModelFileError)
        model.n_ = n
        model.Tp_ = Tp
        epochs = get(training, "n_epochs", list, default=[0] * n, source=source, error=ModelFileError)
        model.n_iter_ = np.asarray([e if isinstance(e, int) and not isinstance(e, bool) else 0 for e in epochs[:n]])
        reasons = get(training, "stop_reason", list, default=["unknown"] * n, source=source, error=ModelFileError)
        model.stop_reason_ = tuple(str(r)[:20] for r in reasons[:n])
        losses = get(training, "loss_scaled", list, default=[None] * n, source=source, error=ModelFileError)
        model.loss_ = np.asarray([v if finite_positive(v) or v == 0 else np.nan for v in losses[:n]], dtype=float)
        model.loss_history_ = None
        fit_time = training.get("fit_time_s")
        model.fit_time_ = float(fit_time) if finite_positive(fit_time) else float("nan")
        data_meta = training.get("training_data", {})
        model.training_data_meta_ = data_meta if isinstance(data_meta, dict) else {}
        return model
