"""One family of checks for settings and arrays, in the manner of scikit-learn's
``check_scalar``/``check_array``.

Every setting and array that enters robodyn from a user (an estimator's hyperparameter, a
CLI option, a log's mapping, an argument) is checked by one of these, so that "an integer"
means the same thing everywhere: a bool is never a number (``True`` is not ``1`` here), a
NaN is never inside a range, and a failed check raises the caller's one-line error
(``"<source>: <problem>; fix: <what to do>"``, see :mod:`robodyn.errors`), of the
caller's exception type.

Predicates (:func:`is_int`, :func:`is_real`, :func:`finite_positive`) answer without
raising; the ``check_*`` functions raise ``error(message)`` and return the value as given,
so a caller keeps its own conversion (``float(value)``) and its own message. Every
``check_*`` takes ``value`` (the setting as given), ``message`` (the one-line error, naming
the setting, the problem and the fix) and ``error`` (the exception type, a
:class:`~robodyn.errors.RobodynError`; default :class:`~robodyn.errors.SettingsError`).

This module sits low in the import graph: it imports :mod:`robodyn.errors` and numpy only.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Union

import numpy as np
from numpy.typing import NDArray

from .errors import SettingsError, check_choice

__all__ = [
    "is_int",
    "is_real",
    "finite_positive",
    "in_range",
    "check_int",
    "check_real",
    "check_bool",
    "check_choice",
    "check_array",
]

#: a message, or a function of the converted array that writes one
Message = Union[str, Callable[[NDArray[np.float64]], str]]


def is_int(value: Any, *, numpy: bool = True) -> bool:
    """True for an integer that is not a bool (``numpy``: numpy integers count too)."""
    kinds = (int, np.integer) if numpy else int
    return isinstance(value, kinds) and not isinstance(value, bool)


def is_real(value: Any, *, numpy: bool = False) -> bool:
    """True for a real number that is not a bool: an ``int`` or ``float`` (``numpy``: numpy
    integers and floats too). NaN and infinities are real numbers here; see :func:`in_range`."""
    kinds = (int, float, np.integer, np.floating) if numpy else (int, float)
    return isinstance(value, kinds) and not isinstance(value, bool)


def finite_positive(value: Any) -> bool:
    """True for a real, finite number > 0 (not a bool; numpy numbers count)."""
    return is_real(value, numpy=True) and math.isfinite(value) and value > 0


def in_range(value: float, low: float | None = None, high: float | None = None, *,
             low_open: bool = False, high_open: bool = False, finite: bool = False) -> bool:
    """True if ``low <= value <= high`` (``<`` at an open end; ``None``: no bound there).

    A NaN is inside no range (every comparison with it is false), and with ``finite`` the
    infinities are outside too.
    """
    if finite and not math.isfinite(value):
        return False
    if low is not None and not (value > low if low_open else value >= low):
        return False
    if high is not None and not (value < high if high_open else value <= high):
        return False
    return value == value  # NaN, where no bound has refused it


def check_int(value: Any, message: str, *, low: int | None = None, high: int | None = None,
              numpy: bool = True, error: type[Exception] = SettingsError) -> Any:
    """``value`` if it is an integer (not a bool) in ``[low, high]`` (inclusive bounds,
    ``None`` for none); else raise ``error(message)``. ``numpy``: whether numpy integers
    count (``False`` for settings stored as JSON)."""
    if not is_int(value, numpy=numpy) or not in_range(value, low, high):
        raise error(message)
    return value


def check_real(value: Any, message: str, *, low: float | None = None, high: float | None = None,
               low_open: bool = False, high_open: bool = False, finite: bool = True,
               numpy: bool = False, error: type[Exception] = SettingsError) -> Any:
    """``value`` if it is a real number (not a bool) in the range; else raise ``error(message)``.

    The bounds ``low``/``high`` (``None`` for none) are inclusive unless ``low_open``/
    ``high_open``; ``finite`` refuses the infinities too (a NaN is refused always);
    ``numpy``: whether numpy numbers count beside ``int`` and ``float``.
    """
    if not is_real(value, numpy=numpy) or not in_range(value, low, high, low_open=low_open,
                                                       high_open=high_open, finite=finite):
        raise error(message)
    return value


def check_bool(value: Any, message: str, *, error: type[Exception] = SettingsError) -> Any:
    """``value`` if it is ``True`` or ``False`` (numpy's too); else raise ``error(message)``."""
    if not isinstance(value, (bool, np.bool_)):
        raise error(message)
    return value


def _say(message: Message, array: NDArray[np.float64]) -> str:
    return message(array) if callable(message) else message


def check_array(value: Any, message: Message, *, shape_message: Message | None = None,
                type_message: str | None = None, ndim: int | None = None,
                shape: tuple[int | None, ...] | None = None, nonempty: bool = False,
                finite: bool = True, nonnegative: bool = False, copy: bool = False,
                error: type[Exception] = SettingsError) -> NDArray[np.float64]:
    """``value`` as a float array of the shape asked for, with finite (and non-negative) values.

    Parameters
    ----------
    value
        Array-like input.
    message
        The one-line error for every failure not given a message of its own; a string, or a
        function of the converted array (to name its shape or values).
    shape_message
        The error for a wrong ``ndim``/``shape`` or an empty array (else ``message``).
    type_message
        The error when ``value`` does not convert to floats; without it the conversion's own
        ``TypeError``/``ValueError`` is the check's (as ``np.asarray`` raises it).
    ndim, shape
        The dimensions asked for; in ``shape`` a ``None`` takes any length.
    nonempty
        Refuse an array with no elements.
    finite, nonnegative
        What the values must be.
    copy
        Return a copy (``np.array``) rather than a view where possible (``np.asarray``).
    error
        The exception type to raise.

    Returns
    -------
    numpy.ndarray
        The float64 array.
    """
    try:
        array = np.array(value, dtype=float) if copy else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        if type_message is None:
            raise
        raise error(type_message) from None
    wrong = (ndim is not None and array.ndim != ndim) or (nonempty and array.size == 0) or (
        shape is not None and (array.ndim != len(shape)
                               or any(s is not None and s != a for s, a in zip(shape, array.shape))))
    if wrong:
        raise error(_say(message if shape_message is None else shape_message, array))
    if (finite and not np.all(np.isfinite(array))) or (nonnegative and np.any(array < 0)):
        raise error(_say(message, array))
    return array
