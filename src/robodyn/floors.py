"""Quality indexes of one-step prediction (paper eqs. 17–19) and the floors beside them.

Units: predictions and data in rad; Qav and Qmax reported in degrees (where a person reads).

Every score is reported beside two floors (``docs/paper.md``, finding 1):

- naive: ``q(k+1) = 2q(k) − q(k−1)``, i.e. γ = 0; a model that does not beat it has learnt
  nothing usable for one-step prediction;
- oracle: the same one-step formula with the true M and H of the robot that made the data
  (velocity estimated by the backward difference ``(q(k) − q(k−1))/Tp``, as the discrete
  model (1) has it); it shows what the discrete model itself allows (finding 4).

The oracle's robot is rebuilt from the data's ``meta`` only for robodyn's built-in robots.
A data file never makes robodyn open another file: a URDF named in ``meta`` is used only
when the caller allows a folder (the data file's own, from the command line) and the file
lies inside it, is a regular file under :data:`MAX_URDF_BYTES` and has the SHA-256 the
meta records (:mod:`robodyn.io.named_files`, the one policy for files that name files);
otherwise the oracle floor is "not available", with the reason.

:mod:`robodyn.evaluation` scores a model beside these floors (and re-exports them).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .data import Dataset
from .errors import RobodynError, SettingsError
from .io.named_files import MAX_URDF_BYTES, urdf_named_inside
from .signals.discretisation import check_discretisation, predict_gamma, torque_input

__all__ = [
    "MAX_URDF_BYTES",
    "lagged_prediction",
    "naive_prediction",
    "oracle_gamma",
    "oracle_prediction",
    "oracle_robot",
    "quality_indexes",
    "robot_from_meta",
]

_BUILT_IN = ("puma560", "planar2")


def quality_indexes(q_pred: np.ndarray, q_true: np.ndarray) -> dict:
    """Qav,i = mean_k |e_i(k)| and Qmax,i = max_k |e_i(k)|, e = q_pred − q_true, in degrees.

    Parameters
    ----------
    q_pred, q_true : ndarray, shape (K, n)
        Predicted and measured positions, rad.

    Returns
    -------
    dict
        ``{"Qav_deg": [n], "Qmax_deg": [n]}`` (lists of float; inf or nan where the
        prediction overflowed).
    """
    q_pred, q_true = np.asarray(q_pred, dtype=float), np.asarray(q_true, dtype=float)
    if q_pred.shape != q_true.shape or q_pred.ndim != 2:
        raise SettingsError(f"q_pred and q_true must be equal (K, n) arrays, got {q_pred.shape} and {q_true.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        error = np.rad2deg(np.abs(q_pred - q_true))
        return {"Qav_deg": error.mean(axis=0).tolist(), "Qmax_deg": error.max(axis=0).tolist()}


def naive_prediction(dataset: Dataset) -> np.ndarray:
    """``q(k+1) ≈ 2q(k) − q(k−1)`` for k = 1 … N−2, (N−2, n) rad."""
    q = dataset.q
    return 2.0 * q[1:-1] - q[:-2]


def lagged_prediction(dataset: Dataset) -> np.ndarray:
    """``q(k−1)`` offered as a prediction of ``q(k+1)``, (N−2, n) rad.

    Not a predictor: the two-sample misalignment that reproduces the paper's IIM rows of
    Table 2 (``docs/paper.md``, finding 2). Kept so the report can compute that claim.
    """
    return dataset.q[:-2]


def oracle_gamma(dataset: Dataset, robot, discretisation: str = "paper") -> np.ndarray:
    """γ(k) by the true robot's dynamics in the discrete model (:mod:`robodyn.signals.discretisation`):
    "paper": forward dynamics at q(k), the backward-difference q̇ and τ(k); "zoh": the
    held-torque model, (τ(k−1) + τ(k))/2 and the velocity that goes with it."""
    q, tau = dataset.q, dataset.tau
    if robot.n != dataset.n:
        raise SettingsError(f"the robot has {robot.n} joints but the data have {dataset.n}; "
                            "fix: name the robot that recorded the data")
    discretisation = check_discretisation(discretisation)
    if discretisation == "paper":
        qd = (q[1:-1] - q[:-2]) / dataset.Tp
        return np.asarray(robot.forward_dynamics(q[1:-1], qd, tau[1:-1]))
    return predict_gamma(robot.inertia, robot.bias,
                         q[1:-1], q[:-2], torque_input(tau, discretisation), dataset.Tp, discretisation)


def oracle_prediction(dataset: Dataset, robot, discretisation: str = "paper") -> np.ndarray:
    """One-step prediction (7) with the true M and H of ``robot``, (N−2, n) rad."""
    q = dataset.q
    return dataset.Tp**2 * oracle_gamma(dataset, robot, discretisation) + 2.0 * q[1:-1] - q[:-2]


def oracle_robot(meta: Any, *, base_dir: str | os.PathLike | None = None) -> tuple[Any, str]:
    """The robot that made a dataset, rebuilt from ``meta["robot"]``, and why not if not.

    Parameters
    ----------
    meta : dict
        The dataset's metadata (untrusted).
    base_dir : path, optional
        A folder whose URDF files may be opened (the data file's own folder); without it a
        URDF robot in meta is never loaded.

    Returns
    -------
    (robot or None, reason)
        ``reason`` is "" when a robot is returned, else one sentence for the text output.
    """
    from . import robots  # deferred: pinocchio (through robodyn.robots)

    description = meta.get("robot") if isinstance(meta, dict) else None
    if not isinstance(description, dict) or not isinstance(description.get("name"), str):
        return None, "the data name no robot"
    name = description["name"]
    if name == "urdf":
        if base_dir is None:
            return None, "the data name a URDF robot; pass the robot (--robot PATH) to use it"
        description, reason = urdf_named_inside(description, Path(base_dir))
        if description is None:
            return None, reason + "; pass the robot (--robot PATH) to use it"
    elif name not in _BUILT_IN:
        return None, f"the data name a robot robodyn does not know ({name[:40]!r})"
    settings = {k: v for k, v in description.items() if k != "name"}
    try:
        return robots.get(name, **settings), ""
    except (RobodynError, TypeError, ValueError, OSError, MemoryError, RecursionError):
        return None, "the robot the data name cannot be rebuilt from its settings"


def robot_from_meta(meta: Any):
    """The built-in robot a dataset's meta names, or None (never opens a file)."""
    return oracle_robot(meta)[0]
