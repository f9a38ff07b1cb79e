"""robodyn: identify a manipulator's Lagrange–Euler model from joint data.

Units: SI and radians everywhere inside the package; degrees only in reports.

>>> import robodyn as rd
>>> robot = rd.robots.puma560()
>>> train = rd.simulate(robot, rd.paper.train_trajectory(), rd.SlidingMode(robot))  # doctest: +SKIP
>>> model = rd.NIIM(seed=0).fit(train)                                              # doctest: +SKIP

The names below are imported on first use (PEP 562), so ``import robodyn`` and the
command line start quickly and do not load Pinocchio, SciPy or matplotlib before they are
needed.
"""

from __future__ import annotations

import importlib
from typing import Any

from ._version import __version__

#: public name -> (module, attribute or None for the module itself)
_EXPORTS: dict[str, tuple[str, str | None]] = {
    "robots": ("robodyn.robots", None),
    "paper": ("robodyn.paper", None),
    "SlidingMode": ("robodyn.control", "SlidingMode"),
    "ComputedTorque": ("robodyn.control", "ComputedTorque"),
    "Dataset": ("robodyn.data", "Dataset"),
    "FilterSettings": ("robodyn.signals.filtering", "FilterSettings"),
    "load_dataset": ("robodyn.data", "load_dataset"),
    "join_episodes": ("robodyn.data", "join_episodes"),
    "RobodynError": ("robodyn.errors", "RobodynError"),
    "DataError": ("robodyn.errors", "DataError"),
    "ModelFileError": ("robodyn.errors", "ModelFileError"),
    "SettingsError": ("robodyn.errors", "SettingsError"),
    "NotFittedError": ("robodyn.errors", "NotFittedError"),
    "evaluate": ("robodyn.evaluation", "evaluate"),
    "LMSettings": ("robodyn.lm", "LMSettings"),
    "levenberg_marquardt": ("robodyn.lm", "levenberg_marquardt"),
    "NIIM": ("robodyn.models", "NIIM"),
    "IIM": ("robodyn.models", "IIM"),
    "RigidBody": ("robodyn.models.rigid_body", "RigidBody"),
    "Hybrid": ("robodyn.models.hybrid", "Hybrid"),
    "Lagrangian": ("robodyn.models.lagrangian", "Lagrangian"),
    "PDNIIM": ("robodyn.models.cholesky", "PDNIIM"),
    "PDIIM": ("robodyn.models.cholesky", "PDIIM"),
    "load_model": ("robodyn.models", "load_model"),
    "Measurement": ("robodyn.simulation", "Measurement"),
    "simulate": ("robodyn.simulation", "simulate"),
    "CosineTrajectory": ("robodyn.trajectories", "CosineTrajectory"),
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name: str) -> Any:
    try:
        module_name, attribute = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'robodyn' has no attribute {name!r}") from None
    module = importlib.import_module(module_name)
    value = module if attribute is None else getattr(module, attribute)
    globals()[name] = value  # later look-ups are plain attribute reads
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
