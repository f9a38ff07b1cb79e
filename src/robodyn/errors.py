"""Typed exceptions of robodyn: one family, one line each.

Every exception robodyn raises on purpose derives from :class:`RobodynError`, and its
message is one line that names the source (a file, an option, ``<array>`` for in-memory
input), what is wrong and the fix, in the form ``"<source>: <problem>; fix: <what to do>"``.

The command line maps :class:`RobodynError` to exit status 2 and prints that one line;
anything else that escapes is an internal error (exit status 1), so a bug in robodyn is
never reported as the user's mistake.

Hierarchy
---------
- :class:`RobodynError` (``Exception``): base class.
- :class:`DataError` (also ``ValueError``): bad dataset input (arrays, ``.npz``/``.csv``
  files, dataset ``meta``, trajectory files).
- :class:`ModelFileError` (also ``ValueError``): bad model file, or a model that does not
  fit the data (n, Tp).
- :class:`SettingsError` (also ``ValueError``): a setting, option or argument that cannot
  be used as given (an estimator's hyperparameter, a CLI option, ``degrees=True`` for an
  ``.npz``). :data:`UsageError` is its older name.
- :class:`NotFittedError` (also ``ValueError`` and ``AttributeError``, as scikit-learn's):
  a model used before ``fit`` or ``load_model``; :func:`check_fitted` is the one check
  every function that takes a model calls.
- :class:`SimulationError` (also ``RuntimeError``): a simulation that cannot go on (the
  closed loop diverged).
- :class:`RobotError` (also ``ValueError``): bad input to a robot (array shapes, unknown
  robot, unusable robot file).
- :class:`OutputError` (also ``OSError``): an output path that cannot be written (missing
  or read-only directory, name too long, disk full). It is an ``OSError`` because the cause
  is the file system, not the values.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "check_choice",
    "check_fitted",
    "is_fitted",
    "RobodynError",
    "DataError",
    "ModelFileError",
    "SettingsError",
    "UsageError",
    "NotFittedError",
    "SimulationError",
    "RobotError",
    "OutputError",
]


class RobodynError(Exception):
    """Base class of every error robodyn raises on purpose (one-line message)."""


class DataError(RobodynError, ValueError):
    """Bad dataset input: missing key/column, wrong shape, NaN/Inf, non-uniform time, ..."""


class ModelFileError(RobodynError, ValueError):
    """Bad model file: missing weights, unknown format version, mismatch with the data."""


class SettingsError(RobodynError, ValueError):
    """A setting, option or argument that cannot be used as given."""


#: The older name of :class:`SettingsError` (kept: user code catches it).
UsageError = SettingsError


class NotFittedError(RobodynError, ValueError, AttributeError):
    """A model was asked for predictions or identified quantities before it was fitted."""


def is_fitted(model: Any) -> bool:
    """True once an estimator holds learned state: an attribute ending in ``_`` (scikit-learn's rule)."""
    learned = getattr(model, "__dict__", {})
    if "n_" in learned:  # every fitted kind sets n_: the answer without the scan (called per RK4 stage)
        return True
    return any(name.endswith("_") and not name.startswith("__") for name in learned)


def check_fitted(model: Any, what: str = "model") -> None:
    """Raise :class:`NotFittedError`, naming the fix, if ``model`` is an estimator not fitted yet.

    An estimator is an object whose class has ``fit``; anything else (a robot, which has
    its dynamics from the start) passes. Every function and method that takes or is a
    model calls this before using what the model has learned.
    """
    if callable(getattr(type(model), "fit", None)) and not is_fitted(model):
        raise NotFittedError(f"{what}: this {type(model).__name__} is not fitted yet; fix: call "
                             "fit(dataset) first, or load a fitted model with rd.load_model(path)")


class SimulationError(RobodynError, RuntimeError):
    """A simulation could not go on: the simulated state left the finite numbers."""


class RobotError(RobodynError, ValueError):
    """Bad input to a robot: wrong array shape, unknown robot, unusable robot file."""


class OutputError(RobodynError, OSError):
    """An output path that cannot be written (directory missing or read-only, disk full)."""


def check_choice(value: object, choices: tuple[str, ...], name: str, meanings: str) -> str:
    """``value`` if it is one of ``choices``; else a one-line SettingsError naming ``name``,
    the choices and, as the fix, what each means (``meanings``)."""
    if value not in choices:
        raise SettingsError(f"<settings>: {name} must be one of {list(choices)}, got {value!r}; fix: {meanings}")
    return str(value)
