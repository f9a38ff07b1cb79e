"""Rebuild a dataset's reference trajectory and controller from its (untrusted) meta.

Units: SI and radians, as the objects' ``describe()`` writes them: angles rad, ω rad/s,
period s, Fourier coefficients rad/s; Λ 1/s, K N·m, boundary layer φ rad/s.

``simulate`` records ``meta["trajectory"] = trajectory.describe()`` and
``meta["controller"] = controller.describe()``:

- cosine: ``{"kind": "cosine", "name", "q_min", "q_max", "omega", "phi"}`` (lists of n);
- fourier: ``{"kind": "fourier", "period", "q0": [n], "a": [[n] × L], "b": [[n] × L]}``;
- sliding mode: ``{"kind": "sliding_mode", "switching", "lam", "K", "boundary", "model"}``;
- computed torque: ``{"kind": "computed_torque", "omega_n", "zeta", "model"}``.

A plain string is accepted too: a preset name (``"paper-test"``) for the trajectory, a CLI
name (``"smc-sat"``) for the controller. Every value is checked with
:func:`robodyn.io.meta.get` (types, finiteness, lengths) before anything is built; a
failure is returned as ``(None, reason)``, never raised.
"""

from __future__ import annotations

import json
from typing import Any

from ..control import CONTROLLERS, ComputedTorque, SlidingMode, controller_from_name
from ..errors import RobodynError, SettingsError
from ..io.meta import get
from ..paper import PRESETS, preset_trajectory
from ..trajectories import CosineTrajectory

__all__ = ["controller_from_meta", "reference_from_meta", "MAX_HARMONICS", "MAX_JOINTS"]

#: Most joints, and most Fourier harmonics, accepted (as trajectory files).
MAX_JOINTS = 64
MAX_HARMONICS = 100
_SOURCE = "<dataset meta>"


def _numbers(doc: Any, key: str | None, root: str, n: int | None) -> list[float]:
    """``doc[key]`` (``doc`` itself for key None): a list of n (or 1 … MAX_JOINTS) finite
    numbers; its length is checked before its entries are."""
    path: list[str] = [] if key is None else [key]
    where = root if key is None else f"{root}.{key}"
    value = get(doc, path, list, source=_SOURCE, root=root, required=True)
    if not 1 <= len(value) <= MAX_JOINTS or (n is not None and len(value) != n):
        want = n if n is not None else f"1 … {MAX_JOINTS}"
        raise SettingsError(f"{_SOURCE}: {where} has {len(value)} entries, expected {want}")
    return get(doc, path, "number-list", source=_SOURCE, root=root, required=True)


def _rows(doc: dict, key: str, root: str, n: int) -> list[list[float]]:
    rows = get(doc, key, list, source=_SOURCE, root=root, required=True)
    if not 1 <= len(rows) <= MAX_HARMONICS:
        raise SettingsError(f"{_SOURCE}: {root}.{key} has {len(rows)} rows, expected 1 … {MAX_HARMONICS}")
    return [_numbers(row, None, f"{root}.{key}[{l}]", n) for l, row in enumerate(rows)]


def _section(meta: Any, key: str) -> tuple[Any, str]:
    if not isinstance(meta, dict):
        return None, "the data have no meta object"
    value = meta.get(key)
    if value is None:
        return None, f"the data's meta records no {key}"
    if not isinstance(value, (dict, str)):
        return None, f"the data's meta.{key} is neither an object nor a name"
    return value, ""


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())[:300]


def reference_from_meta(meta: Any, *, n: int | None = None) -> tuple[Any, str]:
    """The data's reference trajectory, rebuilt from ``meta["trajectory"]``.

    Parameters
    ----------
    meta : dict
        The dataset's meta (untrusted).
    n : int, optional
        The number of joints expected (the data's).

    Returns
    -------
    (Trajectory or None, reason)
        A :class:`~robodyn.trajectories.CosineTrajectory` or
        :class:`~robodyn.identification.fourier.FourierTrajectory` and ""; or None and one
        sentence saying why not.
    """
    description, reason = _section(meta, "trajectory")
    if description is None:
        return None, reason
    try:
        if isinstance(description, str):
            if description not in PRESETS:
                return None, f"the data's trajectory {description[:40]!r} is not a preset robodyn knows"
            trajectory = preset_trajectory(description)
        else:
            root = "meta.trajectory"
            kind = get(description, "kind", str, source=_SOURCE, root=root, required=True,
                       choices=("cosine", "fourier"))
            if kind == "cosine":
                q_min = _numbers(description, "q_min", root, n)
                values = {k: _numbers(description, k, root, len(q_min)) for k in ("q_max", "omega", "phi")}
                name = get(description, "name", str, source=_SOURCE, root=root, default="cosine")
                trajectory = CosineTrajectory(q_min=tuple(q_min), name=name[:100],
                                              **{k: tuple(v) for k, v in values.items()})
            else:
                from ..identification.fourier import FourierTrajectory  # deferred: scipy.optimize, pinocchio (through robodyn.identification.fourier)

                period = get(description, "period", float, source=_SOURCE, root=root, required=True,
                             positive=True)
                q0 = _numbers(description, "q0", root, n)
                a, b = (_rows(description, k, root, len(q0)) for k in ("a", "b"))
                if len(a) != len(b):
                    return None, f"{_SOURCE}: {root}.a has {len(a)} rows but .b has {len(b)}"
                trajectory = FourierTrajectory(period=period, q0=tuple(q0), a=a, b=b)  # type: ignore[arg-type]
    except RobodynError as exc:
        return None, _one_line(exc)
    if n is not None and trajectory.n != n:
        return None, f"the data's trajectory has {trajectory.n} joints, the data {n}"
    return trajectory, ""


def _same(description: Any, robot: Any) -> bool:
    try:
        return json.loads(json.dumps(robot.describe())) == description
    except (TypeError, ValueError, AttributeError):
        return False


def controller_from_meta(meta: Any, robot: Any) -> tuple[Any, str]:
    """The controller that recorded the data, rebuilt from ``meta["controller"]`` on ``robot``.

    Parameters
    ----------
    meta : dict
        The dataset's meta (untrusted).
    robot : Robot
        The controller's model of the robot (normally the data's robot, e.g.
        :func:`robodyn.evaluation.oracle_robot`); nothing is built from the meta's own
        ``controller.model``, which is only compared with ``robot.describe()``.

    Returns
    -------
    (Controller or None, reason)
        :class:`~robodyn.control.SlidingMode` (switching, lam, K, boundary as recorded) or
        :class:`~robodyn.control.ComputedTorque` (omega_n, zeta) and "" — or a note when the
        recorded controller model differs from ``robot``; None and why where it cannot be
        rebuilt.
    """
    if robot is None or not isinstance(getattr(robot, "n", None), int):
        return None, "no robot is known to build the data's controller on"
    description, reason = _section(meta, "controller")
    if description is None:
        return None, reason
    note = ""
    try:
        if isinstance(description, str):
            if description not in CONTROLLERS:
                return None, f"the data's controller {description[:40]!r} is not one robodyn knows"
            return controller_from_name(description, robot), ""
        root = "meta.controller"
        kind = get(description, "kind", str, source=_SOURCE, root=root, required=True,
                   choices=("sliding_mode", "computed_torque"))
        if kind == "sliding_mode":
            switching = get(description, "switching", str, source=_SOURCE, root=root, required=True,
                            choices=("sign", "saturation"))
            gains = {k: _numbers(description, k, root, robot.n) for k in ("lam", "K", "boundary")}
            controller: Any = SlidingMode(robot, switching=switching, **gains)
        else:
            settings = {k: get(description, k, float, source=_SOURCE, root=root, required=True, positive=True)
                        for k in ("omega_n", "zeta")}
            controller = ComputedTorque(robot, **settings)
        recorded = description.get("model")
        if recorded is not None and not _same(recorded, robot):
            note = "note: the controller's model recorded in the data differs from the robot used"
    except RobodynError as exc:
        return None, _one_line(exc)
    return controller, note
