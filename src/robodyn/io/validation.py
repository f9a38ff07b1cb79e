"""The one validation of a dataset's arrays: :func:`validate_arrays` (and the measured velocity's).

Units: ``t`` in s, ``q`` in rad, ``qd`` in rad/s (m/s for a prismatic joint), ``tau`` in N·m.

:class:`~robodyn.data.Dataset` and the loaders call it. It refuses, with a one-line
:class:`~robodyn.errors.DataError` naming the source, the key or column, the first bad
sample and the fix: non-numeric arrays; ``t`` not 1-D; ``q`` or ``tau`` not 2-D; n = 0; n
differing between ``q`` and ``tau``; lengths differing; fewer than 3 samples; NaN or Inf;
``t`` not strictly increasing; ``t`` not uniform. Uniform means every step
``t[k] - t[k-1]`` is within ``1e-6 * Tp + 1e-9 s`` of the median step ``Tp``.
:func:`validate_velocity` checks an optional measured velocity against ``q``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import DataError

__all__ = ["UNIFORM_ATOL", "UNIFORM_RTOL", "validate_arrays", "validate_velocity"]

#: Relative tolerance on each time step against the median step (uniform-time check).
UNIFORM_RTOL: float = 1e-6
#: Absolute tolerance on each time step, s (uniform-time check).
UNIFORM_ATOL: float = 1e-9

_DESCRIPTION = {
    "t": "the time stamps, shape (N,) in s",
    "q": "the joint positions, shape (N, n) in rad",
    "tau": "the joint torques, shape (N, n) in N·m",
    "qd": "the measured joint velocities, shape (N, n) in rad/s",
}


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _numeric(x: ArrayLike, name: str, source: str) -> np.ndarray:
    try:
        a = np.asarray(x)
    except (ValueError, TypeError) as exc:
        raise DataError(
            f"{source}: '{name}' is not an array ({_one_line(exc)}); "
            f"fix: give {_DESCRIPTION[name]} as a rectangular array of numbers"
        ) from None
    if a.dtype.kind not in "iuf":
        raise DataError(
            f"{source}: '{name}' has dtype {a.dtype}, not a real number type; "
            f"fix: give {_DESCRIPTION[name]} as float values"
        )
    return a


def _column(name: str, j: int) -> str:
    return f"{name}{j + 1}"


def validate_arrays(t: ArrayLike, q: ArrayLike, tau: ArrayLike, *, source: str) -> None:
    """Check that ``t, q, tau`` form a valid dataset; raise :class:`DataError` if not.

    The one validation helper: :class:`Dataset` and the loaders call it.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time stamps, s: finite, strictly increasing and uniform, i.e. every step
        ``t[k] - t[k-1]`` within ``UNIFORM_RTOL * Tp + UNIFORM_ATOL`` (1e-6 · Tp + 1e-9 s)
        of the median step ``Tp``.
    q : array_like, shape (N, n)
        Joint positions, rad; finite, n ≥ 1.
    tau : array_like, shape (N, n)
        Joint torques, N·m; finite, same n as `q`.
    source : str
        What the arrays came from, for messages: a file name, or ``"<array>"``.

    Raises
    ------
    DataError
        One line ``"<source>: <problem>; fix: <fix>"`` naming the key (``t``, ``q``, ``tau``)
        or column (``q2``, ``tau1``) and, for bad values, the first bad 0-based sample index.
        N ≥ 3 is required because γ needs q(k−1), q(k), q(k+1).
    """
    t_a = _numeric(t, "t", source)
    q_a = _numeric(q, "q", source)
    tau_a = _numeric(tau, "tau", source)
    _check_shapes(t_a, q_a, tau_a, source)
    _check_finite(t_a, q_a, tau_a, source)
    _check_uniform_time(t_a, source)


def _check_shapes(t_a: np.ndarray, q_a: np.ndarray, tau_a: np.ndarray, source: str) -> None:
    """t (N,), q and tau (N, n) with n >= 1 and N >= 3."""
    if t_a.ndim != 1:
        raise DataError(
            f"{source}: 't' must be 1-D with shape (N,) in s, got shape {t_a.shape}; "
            "fix: store the time stamps as a flat vector"
        )
    for name, a in (("q", q_a), ("tau", tau_a)):
        if a.ndim != 2:
            raise DataError(
                f"{source}: '{name}' must be 2-D with shape (N, n), got shape {a.shape}; "
                f"fix: stack the joints as columns (for one joint use {name}.reshape(-1, 1))"
            )
    for name, a in (("q", q_a), ("tau", tau_a)):
        if a.shape[1] == 0:
            raise DataError(
                f"{source}: '{name}' has n = 0 joint columns (shape {a.shape}); "
                "fix: give at least one joint"
            )
    if q_a.shape[1] != tau_a.shape[1]:
        raise DataError(
            f"{source}: n mismatch: 'q' has {q_a.shape[1]} joint columns but 'tau' has "
            f"{tau_a.shape[1]}; fix: give one torque column per joint position column"
        )
    lengths = (t_a.shape[0], q_a.shape[0], tau_a.shape[0])
    if len(set(lengths)) != 1:
        raise DataError(
            f"{source}: length mismatch: 't' has {lengths[0]} samples, 'q' has {lengths[1]}, "
            f"'tau' has {lengths[2]}; fix: give every array one row per sample"
        )
    n_samples = lengths[0]
    if n_samples < 3:
        raise DataError(
            f"{source}: only {n_samples} samples; at least 3 are needed (γ uses q(k-1), q(k), "
            "q(k+1)); fix: record a longer log"
        )


def _check_finite(t_a: np.ndarray, q_a: np.ndarray, tau_a: np.ndarray, source: str) -> None:
    """Every value finite; else the first bad sample (and column) is named."""
    for name, a in (("t", t_a), ("q", q_a), ("tau", tau_a)):
        finite = np.isfinite(a)
        if not finite.all():
            bad = np.argwhere(~finite)[0]
            k = int(bad[0])
            where = f"sample {k}"
            if a.ndim == 2:
                where += f", column '{_column(name, int(bad[1]))}'"
            raise DataError(
                f"{source}: '{name}' has a non-finite value ({float(a[tuple(bad)])}) at {where}; "
                "fix: remove or interpolate the bad samples so that every value is finite"
            )


def _check_uniform_time(t_a: np.ndarray, source: str) -> None:
    """t strictly increasing and uniform: every step within the tolerance of the median step."""
    t_f = t_a.astype(np.float64, copy=False)
    dt = np.diff(t_f)
    not_increasing = np.flatnonzero(dt <= 0.0)
    if not_increasing.size:
        k = int(not_increasing[0]) + 1
        raise DataError(
            f"{source}: 't' is not strictly increasing at sample {k} "
            f"(t[{k - 1}] = {float(t_f[k - 1])!r} s, t[{k}] = {float(t_f[k])!r} s); "
            "fix: sort the samples by time and drop repeated time stamps"
        )
    tp = float(np.median(dt))
    tol = UNIFORM_RTOL * tp + UNIFORM_ATOL
    uneven = np.flatnonzero(np.abs(dt - tp) > tol)
    if uneven.size:
        k = int(uneven[0]) + 1
        raise DataError(
            f"{source}: 't' is not uniform at sample {k}: t[{k}] - t[{k - 1}] = "
            f"{float(dt[k - 1])!r} s differs from the median step Tp = {tp!r} s by more than "
            f"the tolerance {UNIFORM_RTOL:g}*Tp + {UNIFORM_ATOL:g} s; "
            "fix: resample the log onto a uniform time grid (e.g. numpy.interp) "
            "or split it at the gap"
        )


def validate_velocity(qd: ArrayLike, n_samples: int, n: int, *, source: str) -> None:
    """Check a measured velocity: real numbers, shape (N, n) as ``q``'s, finite.

    Raises
    ------
    DataError
        One line naming ``qd`` (or its column ``qd2``) and the first bad sample.
    """
    a = _numeric(qd, "qd", source)
    if a.shape != (n_samples, n):
        raise DataError(f"{source}: 'qd' has shape {a.shape} but 'q' has ({n_samples}, {n}); fix: give one "
                        "measured velocity per joint position, or leave qd out")
    finite = np.isfinite(a)
    if not finite.all():
        k, j = (int(v) for v in np.argwhere(~finite)[0])
        raise DataError(f"{source}: 'qd' has a non-finite value ({float(a[k, j])}) at sample {k}, column "
                        f"'{_column('qd', j)}'; fix: remove or interpolate the bad samples, or leave qd out")
