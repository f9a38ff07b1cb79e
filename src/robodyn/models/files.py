"""Model files: ``.npz`` holding the SI weights and a ``meta`` JSON string.

Format version 1::

    weights          (n, P) float64  SI weights (scaling folded in), one row per joint
    weights_scaled   (n, P) float64  the weights as trained, on scaled signals
    meta             0-d str         JSON: format_version, kind, n, Tp, architecture,
                                     scaling, training summary, robodyn_version

Files are read with ``allow_pickle=False`` and written atomically.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import ModelFileError
from ..io.atomic import atomic_write
from .network import StructuredNetwork
from .structured import MODEL_KINDS, StructuredModel

__all__ = ["FORMAT_VERSION", "save_model", "load_model"]

FORMAT_VERSION = 1


def save_model(model: StructuredModel, path) -> None:
    """Write a fitted NIIM or IIM to ``path`` (must end in .npz), atomically."""
    model._check_fitted()
    path = Path(path)
    if path.suffix != ".npz":
        raise ModelFileError(f"{path}: model files are .npz; name the output with a .npz extension")
    meta = {
        "format_version": FORMAT_VERSION,
        "kind": model.kind,
        "n": model.n_,
        "Tp": model.Tp_,
        "architecture": {"hidden": list(model.hidden), "activation": model.activation,
                         "n_params": model.network_.n_params},
        "hyperparameters": {"epochs": model.epochs, "seed": model.seed, "scaling": model.scaling},
        "scaling": model.scaling_,
        "training": model._summary(),
        "robodyn_version": __version__,
    }
    buffer = io.BytesIO()
    np.savez(buffer, weights=model.weights_, weights_scaled=model.weights_scaled_,
             meta=np.array(json.dumps(meta)))

    def write(handle) -> None:
        handle.write(buffer.getvalue())

    atomic_write(path, write)


def load_model(path) -> StructuredModel:
    """Read a model written by :func:`save_model`.

    Raises
    ------
    ModelFileError
        If the file is missing, not an npz, of an unknown format version or kind, or its
        arrays do not fit its metadata.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such model file; check the path")
    try:
        with np.load(path, allow_pickle=False) as archive:
            contents = {key: archive[key] for key in archive.files}
    except Exception as exc:  # zipfile/pickle/ValueError: all mean "not a model file"
        raise ModelFileError(f"{path}: not a robodyn model file ({type(exc).__name__}); "
                             "pass a .npz written by 'robodyn train'") from None
    for key in ("weights", "meta"):
        if key not in contents:
            raise ModelFileError(f"{path}: key {key!r} missing; this is not a robodyn model file")
    try:
        meta = json.loads(str(contents["meta"]))
    except json.JSONDecodeError:
        raise ModelFileError(f"{path}: 'meta' is not valid JSON; the file is damaged") from None
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise ModelFileError(f"{path}: model format version {version!r} is not supported "
                             f"(this robodyn reads version {FORMAT_VERSION}); retrain the model")
    kind = meta.get("kind")
    if kind not in MODEL_KINDS:
        raise ModelFileError(f"{path}: unknown model kind {kind!r}; expected one of {sorted(MODEL_KINDS)}")
    try:
        n = int(meta["n"])
        Tp = float(meta["Tp"])
        arch = meta["architecture"]
        hidden = tuple(int(h) for h in arch["hidden"])
        activation = arch["activation"]
        hyper = meta.get("hyperparameters", {})
        model = MODEL_KINDS[kind](hidden=hidden, activation=activation,
                                  epochs=int(hyper.get("epochs", 1000)), seed=int(hyper.get("seed", 0)),
                                  scaling=bool(hyper.get("scaling", True)))
        network = StructuredNetwork(n, n, n, 2 * n, hidden, activation)
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{path}: damaged metadata ({exc}); retrain the model") from None
    weights = np.asarray(contents["weights"], dtype=float)
    if weights.shape != (n, network.n_params) or not np.all(np.isfinite(weights)):
        raise ModelFileError(f"{path}: weights have shape {weights.shape}, expected ({n}, {network.n_params}) "
                             "finite numbers; the file is damaged")
    training = meta.get("training", {})
    model.network_ = network
    model.weights_ = weights
    model.weights_scaled_ = np.asarray(contents.get("weights_scaled", weights), dtype=float)
    model.scaling_ = meta.get("scaling", {})
    model.n_ = n
    model.Tp_ = Tp
    model.n_iter_ = np.asarray(training.get("n_epochs", [0] * n))
    model.stop_reason_ = tuple(training.get("stop_reason", ["unknown"] * n))
    model.loss_ = np.asarray(training.get("loss_scaled", [np.nan] * n), dtype=float)
    model.loss_history_ = None
    model.fit_time_ = float(training.get("fit_time_s", float("nan")))
    model.training_data_meta_ = training.get("training_data", {})
    return model
