"""Derivatives that survive encoder noise: zero-phase low-pass filtering and Savitzky–Golay.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s, cut-offs in Hz, windows in
samples.

Why. γ(k) = (q(k+1) − 2q(k) + q(k−1))/Tp² amplifies measurement noise by √6/Tp²: an
encoder of 2¹⁸ counts per turn (quantum 24 µrad, noise 6.9 µrad RMS) gives 0.17 rad/s² of
noise at 100 Hz and 17 rad/s² at 1 kHz, and a light wrist joint accelerates by about
as much. The noise is white up to Nyquist while a manipulator's motion lies below about
5 Hz, so a low-pass filter removes most of it and little of the motion.

Filters (:class:`FilterSettings`):

- ``"none"``: the raw signals, exactly as :mod:`robodyn.signals.discretisation` forms them.
- ``"butterworth"``: q and τ are both filtered by the same Butterworth low-pass
  (``scipy.signal.butter``, second-order sections), run forward and backward
  (``sosfiltfilt``): zero phase, so nothing lags, and the magnitude is squared
  (1/(1 + (f/f_c)^(2·order))). τ is filtered too so that both sides of
  M q̈ + h = τ see the same filter: filtering q alone would attenuate q̈ where τ is not.
  The differences of :mod:`robodyn.signals.discretisation` are then taken of the filtered q and τ.
- ``"savgol"``: Savitzky–Golay (``scipy.signal.savgol_filter``): a polynomial of degree
  ``order`` fitted over ``window`` samples around each k gives q (deriv 0), q̇ (deriv 1)
  and γ = q̈ (deriv 2); τ gets the deriv-0 smoothing. To keep the discretisation's
  conventions, "paper" takes the velocity the backward difference estimates,
  q̇(k) − (Tp/2) q̈(k), and "zoh" the central one, q̇(k).

Default cut-off (:func:`default_cutoff`): min(10 Hz, 0.4 × Nyquist). 10 Hz is twice the
5 Hz a manipulator's motion reaches: the forward-backward 4th-order filter keeps 99.7 %
of a 5 Hz amplitude and 99.9998 % at 2 Hz, and removes the band where only noise is.
The 0.4 × Nyquist cap keeps it clear of Nyquist for slow logs (20 Hz: 4 Hz).
``cutoff_hz`` is the −3 dB frequency of one Butterworth pass (the filter run forward and
backward is −6 dB there). For Savitzky–Golay it picks the odd window whose *second
derivative* falls 3 dB below the exact q̈ there (found numerically from the
coefficients; the smoother's own −3 dB frequency is much higher, and γ is what counts):
at 100 Hz and 10 Hz, degree 4 (the default), 15 samples, passing 97 % of a 5 Hz γ; degree
2 or 3 would need 7 samples for the same γ band and keep 3 × more noise.
``benchmarks/noise_sensitivity.py`` measures the choices (``docs/noise.md``).

Edges. Before the Butterworth filter runs, each end of the signal is extended by
6/f_c s of a cubic least-squares fitted to its first (last) 1/f_c s of samples, and the
extension is cut off afterwards. ``sosfiltfilt``'s own odd padding (point reflection
about the end value, over 15 samples) keeps value and slope but forces γ to zero at the
ends, and is short of the filter's settling time at high sampling rates: on the PUMA
benchmark at 1 kHz its edge transients made the whole-log torque error 5–50 % where the
middle had 0.1 %; with the cubic extension the whole log was within 0.1 % of the middle.
The extension is 6/f_c long because the filter's transient from its far end must have
died out by the data (3/f_c left γ errors 3 to 6 times larger on short test signals).
``savgol_filter`` fits the window's polynomial to the first and last ``window`` samples
(``mode="interp"``). The first and last samples still carry larger errors than the
middle; the tests state the numbers.

Episodes. A :class:`~robodyn.data.Dataset` is one episode; a list of them is filtered
episode by episode and the rows concatenated, never filtered across a boundary.

Models. ``filter=`` of :class:`~robodyn.models.rigid_body.RigidBody` and of the physically
structured kinds (:mod:`robodyn.models.physical_networks`) runs these filters in the fit and in the
models' own predictions; the text form :meth:`FilterSettings.parse` (``"butterworth:8"``)
is the command line's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.polynomial import polynomial

from ..checks import check_choice
from ..data import Dataset
from .discretisation import check_discretisation, torque_input, velocity
from .filter_settings import (DEFAULT_CUTOFF_HZ, DEFAULT_ORDER, EDGE_DEGREE, EDGE_FIT, EDGE_PAD, FILTER_KINDS,
                              NO_FILTER, NYQUIST_FRACTION, FilterSettings, _bad, check_filter, default_cutoff)

__all__ = ["ACCELERATIONS", "DEFAULT_CUTOFF_HZ", "DEFAULT_ORDER", "FilterSettings", "FILTER_KINDS", "NO_FILTER",
           "NYQUIST_FRACTION", "check_acceleration", "check_filter", "default_cutoff", "filtered_signals", "smooth"]

#: Where γ(k) comes from (:func:`filtered_signals`): the positions or a measured velocity.
ACCELERATIONS = ("position", "velocity")


def check_acceleration(value: object) -> str:
    """``value`` if it names a source of γ (:data:`ACCELERATIONS`); else a one-line SettingsError."""
    return check_choice(value, ACCELERATIONS, "acceleration",
                        "'position' (the second difference of q) or 'velocity' (the difference of a measured q̇)")


def smooth(x: np.ndarray, Tp: float, settings: FilterSettings, deriv: int = 0) -> np.ndarray:
    """`x` (N, m) filtered along time (deriv 1, 2: Savitzky–Golay derivatives, /s, /s²)."""
    from scipy import signal  # deferred: scipy.signal, slow to import (1.2 s)

    s = settings.resolve(Tp, len(x))
    if s.kind == "none":
        return np.array(x, dtype=float)
    if s.kind == "butterworth":
        sos = signal.butter(s.order, s.cutoff_hz, btype="low", fs=1.0 / Tp, output="sos")
        fit = int(round(EDGE_FIT / (s.cutoff_hz * Tp)))  # samples per 1/f_c
        pad = int(math.ceil(EDGE_PAD / (s.cutoff_hz * Tp) - 1e-9))  # not one more for Tp's rounding
        extended = _extend(np.asarray(x, dtype=float), fit, pad)
        return signal.sosfiltfilt(sos, extended, axis=0, padtype=None)[pad:pad + len(x)]
    return signal.savgol_filter(x, s.window, s.order, deriv=deriv, delta=Tp, axis=0, mode="interp")


def _extend(x: np.ndarray, fit: int, pad: int) -> np.ndarray:
    """`x` (N, m) with `pad` samples added at each end by a cubic fitted to `fit` end samples."""
    n = len(x)
    fit = max(2, min(n, fit))
    degree = min(EDGE_DEGREE, fit - 1)
    k = np.arange(fit, dtype=float)
    head = polynomial.polyfit(k, x[:fit], degree)
    tail = polynomial.polyfit(k, x[n - fit:], degree)
    before = polynomial.polyval(np.arange(-pad, 0, dtype=float), head).T
    after = polynomial.polyval(np.arange(fit, fit + pad, dtype=float), tail).T
    return np.concatenate([before.reshape(pad, *x.shape[1:]), x, after.reshape(pad, *x.shape[1:])])


def _one(ds: Dataset, settings: FilterSettings, d: str, measured: bool = False,
         acceleration: str = "position") -> tuple[np.ndarray, ...]:
    q_k, qd, gamma, tau = _one_from_position(ds, settings, d, measured)
    if acceleration == "velocity" and measured and ds.qd is not None:
        s = settings.resolve(ds.Tp, ds.N)
        v = ds.qd if s.kind == "none" else smooth(ds.qd, ds.Tp, s)
        gamma = (v[2:] - v[:-2]) / (2.0 * ds.Tp)  # the measured velocity's central difference
    return q_k, qd, gamma, tau


def _one_from_position(ds: Dataset, settings: FilterSettings, d: str, measured: bool) -> tuple[np.ndarray, ...]:
    Tp = ds.Tp
    s = settings.resolve(Tp, ds.N)
    # the measured velocity, through the same filter as q (it is q̇(k) itself, for either discretisation)
    qd_m = ds.qd if measured and ds.qd is not None else None
    if qd_m is not None and d == "zoh":  # the window's triangle-weighted mean, as the torque input's
        qd_m = np.concatenate([qd_m[:1], (qd_m[:-2] + 4.0 * qd_m[1:-1] + qd_m[2:]) / 6.0, qd_m[-1:]])
    if s.kind == "none":
        qd = velocity(ds.q, Tp, d) if qd_m is None else qd_m[1:-1]
        return ds.q[1:-1], qd, ds.gamma(), torque_input(ds.tau, d)
    if s.kind == "butterworth":
        q, tau = smooth(ds.q, Tp, s), smooth(ds.tau, Tp, s)
        gamma = (q[2:] - 2.0 * q[1:-1] + q[:-2]) / Tp**2
        qd = velocity(q, Tp, d) if qd_m is None else smooth(qd_m, Tp, s)[1:-1]
        return q[1:-1], qd, gamma, torque_input(tau, d)
    q, qd, qdd = (smooth(ds.q, Tp, s, deriv)[1:-1] for deriv in (0, 1, 2))
    tau = smooth(ds.tau, Tp, s)
    if qd_m is not None:
        qd = smooth(qd_m, Tp, s)[1:-1]
    elif d == "paper":  # what the backward difference estimates: q̇(k) − (Tp/2) q̈(k)
        qd = qd - 0.5 * Tp * qdd
    return q, qd, qdd, torque_input(tau, d)


def filtered_signals(dataset: Dataset | Sequence[Dataset], settings: FilterSettings | None = None,
                     discretisation: str = "paper", *, measured_velocity: bool = False,
                     acceleration: str = "position") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The discrete model's signals for k = 1 … N−2, after filtering (see the module docstring).

    Parameters
    ----------
    dataset : Dataset or sequence of Dataset
        One episode, or several (each filtered on its own; rows concatenated in order).
    settings : FilterSettings, optional
        Default ``FilterSettings()`` (no filter: exactly :mod:`robodyn.signals.discretisation`).
    discretisation : {"paper", "zoh"}
        Velocity and torque input as :mod:`robodyn.signals.discretisation` defines them.
    measured_velocity : bool
        Where a dataset has a measured velocity (``Dataset.qd``), return it (through the
        same filter) as q̇(k) instead of the discretisation's difference of q.
    acceleration : {"position", "velocity"}
        γ(k): the second difference of the (filtered) q (default, the discrete model's own),
        or, with ``measured_velocity`` where a dataset has one, the central difference
        (q̇(k+1) − q̇(k−1)) / (2 Tp) of the (filtered) measured velocity: one difference of
        a sensor's velocity instead of two of the positions (:data:`ACCELERATIONS`).

    Returns
    -------
    q_k : ndarray, shape (M, n)
        q(k), rad.
    qd_k : ndarray, shape (M, n)
        The discretisation's velocity, rad/s.
    gamma_k : ndarray, shape (M, n)
        γ(k), rad/s².
    tau_k : ndarray, shape (M, n)
        The discretisation's torque input, N·m.
        M = N − 2 for one episode, Σ (N_e − 2) for several.

    Raises
    ------
    SettingsError
        Unknown discretisation, a cut-off at or above Nyquist, a window longer than an
        episode, episodes with different n.
    """
    settings = FilterSettings() if settings is None else settings
    if not isinstance(settings, FilterSettings):
        raise _bad(f"settings must be a FilterSettings, got {type(settings).__name__}",
                   "pass robodyn.signals.filtering.FilterSettings(kind=...)")
    d = check_discretisation(discretisation)
    check_acceleration(acceleration)
    if isinstance(dataset, Dataset):
        return _one(dataset, settings, d, measured_velocity, acceleration)  # type: ignore[return-value]
    parts = [_one(ds, settings, d, measured_velocity, acceleration) for ds in dataset]
    if not parts:
        raise _bad("no episodes given", "pass a Dataset or a non-empty list of them")
    if len({p[0].shape[1] for p in parts}) != 1:
        raise _bad("the episodes have different numbers of joints", "pass episodes of one robot")
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(4))  # type: ignore[return-value]
