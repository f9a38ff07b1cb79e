"""Robot plants behind one interface: the PUMA 560, a closed-form planar arm, any URDF.

Units: SI and radians (rad, rad/s, rad/s², N·m, kg, kg·m², m/s²). Every method takes one
state ``(n,)`` or a time-major batch ``(N, n)``; see :class:`Robot`.

>>> import robodyn.robots as robots
>>> robot = robots.puma560()                 # Corke & Armstrong-Hélouvry, motor inertia on
>>> robot.inertia([0.0] * 6).shape
(6, 6)
>>> robots.get(**robot.describe()).describe() == robot.describe()
True
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from .base import Robot, RobotError
from .locking import reduce_model
from .pinocchio_robot import PinocchioRobot
from .planar2 import Planar2, planar2
from .puma560 import PUMA560_LINKS, DHLink, Puma560, dh_model, puma560
from .urdf import URDFRobot, from_urdf, to_urdf

__all__ = [
    "DHLink",
    "PUMA560_LINKS",
    "PinocchioRobot",
    "Planar2",
    "Puma560",
    "Robot",
    "RobotError",
    "URDFRobot",
    "dh_model",
    "from_urdf",
    "get",
    "planar2",
    "puma560",
    "reduce_model",
    "to_urdf",
]

_FACTORIES: dict[str, Callable[..., Robot]] = {
    "puma560": puma560,
    "planar2": planar2,
    "urdf": from_urdf,
}


def get(name: str, **kwargs: Any) -> Robot:
    """Build a robot by name; ``get(**robot.describe())`` rebuilds ``robot``.

    Parameters
    ----------
    name : str
        ``"puma560"``, ``"planar2"`` or ``"urdf"`` (which needs ``path=``).
    **kwargs
        The factory's keyword arguments (see :func:`puma560`, :func:`planar2`,
        :func:`from_urdf`).

    Returns
    -------
    robot : Robot

    Raises
    ------
    RobotError (a ValueError)
        Unknown name (the message lists the known ones) or bad keyword arguments.
    """
    try:
        factory = _FACTORIES[name]
    except (KeyError, TypeError):
        known = ", ".join(repr(k) for k in _FACTORIES)
        raise RobotError(f"<robot>: unknown robot {name!r}; fix: use one of {known}") from None
    params = inspect.signature(factory).parameters
    unknown = sorted(set(kwargs) - set(params))
    if unknown:
        accepted = ", ".join(params)
        raise RobotError(f"<robot>: {name} has no setting(s) {unknown}; fix: use {accepted}")
    missing = sorted(
        key for key, p in params.items()
        if p.default is inspect.Parameter.empty and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
        and key not in kwargs
    )
    if missing:
        raise RobotError(f"robot {name!r}: missing setting(s) {missing}; pass them, e.g. {missing[0]}=...")
    return factory(**kwargs)
