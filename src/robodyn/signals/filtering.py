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

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.polynomial import polynomial

from ..data import Dataset
from ..checks import check_choice, in_range, is_int, is_real
from ..errors import SettingsError
from ..io.meta import get
from .discretisation import check_discretisation, torque_input, velocity

__all__ = ["ACCELERATIONS", "FilterSettings", "FILTER_KINDS", "NO_FILTER", "check_acceleration", "check_filter",
           "default_cutoff", "filtered_signals", "smooth"]

#: Where γ(k) comes from (:func:`filtered_signals`): the positions or a measured velocity.
ACCELERATIONS = ("position", "velocity")


def check_acceleration(value: object) -> str:
    """``value`` if it names a source of γ (:data:`ACCELERATIONS`); else a one-line SettingsError."""
    return check_choice(value, ACCELERATIONS, "acceleration",
                        "'position' (the second difference of q) or 'velocity' (the difference of a measured q̇)")


#: The kinds of filter.
FILTER_KINDS = ("none", "butterworth", "savgol")
#: The default cut-off before the Nyquist cap, Hz.
DEFAULT_CUTOFF_HZ = 10.0
#: The default cut-off is at most this fraction of the Nyquist frequency.
NYQUIST_FRACTION = 0.4
#: Default Butterworth order and Savitzky–Golay polynomial degree.
DEFAULT_ORDER = {"butterworth": 4, "savgol": 4}
_ORDER_RANGE = {"butterworth": (1, 8), "savgol": (2, 6)}
MAX_WINDOW = 10_001
#: Butterworth edges: a polynomial of this degree, least-squares fitted to EDGE_FIT/f_c s of
#: samples at each end, extends the signal by EDGE_PAD/f_c s before filtering.
EDGE_DEGREE, EDGE_FIT, EDGE_PAD = 3, 1.0, 6.0
#: Longest edge extension, samples: the lowest cut-off accepted is EDGE_PAD/(Tp·this).
MAX_PAD_SAMPLES = 10**6
_SOURCE = "filter"


def default_cutoff(Tp: float) -> float:
    """The default cut-off for a sampling period `Tp` s: min(10 Hz, 0.4 × 1/(2 Tp)), Hz."""
    return min(DEFAULT_CUTOFF_HZ, NYQUIST_FRACTION * 0.5 / Tp)


@functools.lru_cache(maxsize=256)
def _savgol_f3db(window: int, order: int, Tp: float) -> float:
    """Where a Savitzky–Golay second derivative falls 3 dB below the exact one, Hz.

    The first frequency at which ``|H₂(f)| / (2πf)²`` (the γ it gives over the true q̈ of a
    sinusoid) drops below 1/√2; a γ filter, not the smoother, is what the window must fit.
    """
    from scipy import signal  # deferred: scipy.signal, slow to import (1.2 s)

    h = signal.savgol_coeffs(window, order, deriv=2, delta=Tp)
    size = 1 << max(13, (16 * window).bit_length())  # ≥ 16 frequencies per main-lobe width
    f = np.fft.rfftfreq(size, Tp)[1:]
    gain = np.abs(np.fft.rfft(h, size))[1:] / (2.0 * np.pi * f) ** 2
    below = np.flatnonzero(gain < 1.0 / math.sqrt(2.0))
    return float(f[below[0]]) if below.size else 0.5 / Tp


def _savgol_window(cutoff: float, Tp: float, order: int) -> int:
    """The odd window whose −3 dB frequency is nearest `cutoff` Hz (bisection: it falls as the
    window grows)."""
    lo = order + 2 if order % 2 else order + 3  # the shortest odd window longer than order + 1
    if _savgol_f3db(lo, order, Tp) <= cutoff:
        return lo
    hi = lo
    while hi < MAX_WINDOW and _savgol_f3db(hi, order, Tp) > cutoff:
        lo, hi = hi, min(MAX_WINDOW, 2 * hi + 1)
    while hi - lo > 2:  # invariant: f3(lo) > cutoff >= f3(hi) (or hi is the longest allowed)
        mid = (lo + hi) // 2 | 1
        mid = mid if lo < mid < hi else lo + 2
        if _savgol_f3db(mid, order, Tp) > cutoff:
            lo = mid
        else:
            hi = mid
    return min((lo, hi), key=lambda w: abs(_savgol_f3db(w, order, Tp) - cutoff))


def _bad(problem: str, fix: str) -> SettingsError:
    return SettingsError(f"{_SOURCE}: {problem}; fix: {fix}")


@dataclass(frozen=True)
class FilterSettings:
    """How q and τ are filtered before the differences (see the module docstring).

    Parameters
    ----------
    kind : {"none", "butterworth", "savgol"}
        The filter.
    cutoff_hz : float, optional
        Butterworth: the −3 dB frequency of one pass, Hz. Savitzky–Golay: picks the window
        (when `window` is not given). Default :func:`default_cutoff` of the data's Tp.
    order : int, optional
        Butterworth: the filter order, 1 … 8 (default 4). Savitzky–Golay: the polynomial
        degree, 2 … 6 (default 4). Both defaults: :data:`DEFAULT_ORDER`.
    window : int, optional
        Savitzky–Golay only: the window, odd, more than `order` + 1 samples, at most 10001.

    Raises
    ------
    SettingsError
        One line: unknown kind, a setting that does not apply to the kind, a value out of
        range. A cut-off at or above Nyquist is refused by :meth:`resolve` (it needs Tp).
    """

    kind: str = "none"
    cutoff_hz: float | None = None
    order: int | None = None
    window: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in FILTER_KINDS:
            raise _bad(f"kind = {self.kind!r} is not a filter", f"use one of {', '.join(FILTER_KINDS)}")
        given = [name for name in ("cutoff_hz", "order", "window") if getattr(self, name) is not None]
        if self.kind == "none" and given:
            raise _bad(f"{given[0]} does not apply to kind='none'", "drop it, or choose a filter kind")
        if self.kind == "butterworth" and self.window is not None:
            raise _bad("window applies to kind='savgol' only", "give cutoff_hz for a Butterworth filter")
        if self.kind == "savgol" and self.window is not None and self.cutoff_hz is not None:
            raise _bad("give either window or cutoff_hz for kind='savgol', not both",
                       "keep the window (samples) or the cut-off (Hz)")
        if self.cutoff_hz is not None:
            c = self.cutoff_hz
            if not (is_real(c) and in_range(c, 0, low_open=True, finite=True)):
                raise _bad(f"cutoff_hz = {c!r} is not a positive frequency", "give it in Hz, e.g. 10")
            object.__setattr__(self, "cutoff_hz", float(c))
        if self.order is not None:
            lo, hi = _ORDER_RANGE[self.kind]
            if not (is_int(self.order, numpy=False) and lo <= self.order <= hi):
                what = "filter order" if self.kind == "butterworth" else "polynomial degree"
                raise _bad(f"order = {self.order!r} is not a {what} {lo} … {hi}", f"give an integer "
                           f"in that range (default {DEFAULT_ORDER[self.kind]})")
        if self.window is not None:
            w, degree = self.window, self.order or DEFAULT_ORDER["savgol"]
            if not is_int(w, numpy=False) or w % 2 == 0 or not degree + 2 <= w <= MAX_WINDOW:
                raise _bad(f"window = {w!r} is not an odd number of samples from {degree + 2} to "
                           f"{MAX_WINDOW}", "give an odd window longer than the degree + 1, e.g. 17")

    def resolve(self, Tp: float, n_samples: int | None = None) -> FilterSettings:
        """These settings with every default made concrete for data sampled at `Tp` s.

        Raises
        ------
        SettingsError
            A cut-off at or above the Nyquist frequency 1/(2 Tp); a Savitzky–Golay window
            longer than the `n_samples` of an episode.
        """
        if self.kind == "none":
            return self
        nyquist = 0.5 / Tp
        cutoff = self.cutoff_hz if self.cutoff_hz is not None else default_cutoff(Tp)
        if self.window is None and cutoff >= nyquist * (1.0 - 1e-9):  # Tp = median(diff(t)) has rounding
            raise _bad(f"cutoff_hz = {cutoff:g} Hz is at or above the Nyquist frequency {nyquist:g} Hz "
                       f"of data sampled every {Tp:g} s", f"give a cut-off below {nyquist:g} Hz "
                       f"(default {default_cutoff(Tp):g} Hz)")
        # the edge extension is EDGE_PAD/f_c s long: bound it (memory, time)
        lowest = EDGE_PAD / (Tp * MAX_PAD_SAMPLES)
        if self.window is None and cutoff < lowest:
            raise _bad(f"cutoff_hz = {cutoff:g} Hz is below {lowest:.3g} Hz, where the filter's edge extension "
                       f"({EDGE_PAD:g}/cut-off s) would pass {MAX_PAD_SAMPLES} samples",
                       f"give a cut-off of at least {lowest:.3g} Hz (default {default_cutoff(Tp):g} Hz)")
        order = self.order if self.order is not None else DEFAULT_ORDER[self.kind]
        if self.kind == "butterworth":
            return replace(self, cutoff_hz=cutoff, order=order)
        window = self.window if self.window is not None else _savgol_window(cutoff, Tp, order)
        if n_samples is not None and window > n_samples:
            raise _bad(f"the Savitzky–Golay window of {window} samples is longer than an episode of "
                       f"{n_samples} samples", "give a shorter window, or a longer episode")
        return replace(self, cutoff_hz=None, order=order, window=window)

    @classmethod
    def parse(cls, text: str) -> FilterSettings:
        """Settings from their text form (the command line's): ``"none"``, ``"butterworth"``,
        ``"butterworth:8"`` (cut-off 8 Hz), ``"savgol"``, ``"savgol:8"`` (window for an 8 Hz
        γ band); case and spaces around the parts do not matter.

        Raises
        ------
        SettingsError
            One line naming the accepted forms, for any other text or a cut-off that is
            not a positive number of Hz (the Nyquist check needs the data: at fit time).
        """
        forms = "'none', 'butterworth', 'butterworth:HZ', 'savgol' or 'savgol:HZ' (e.g. 'butterworth:8')"
        if not isinstance(text, str):
            raise _bad(f"the filter must be given as text, got {type(text).__name__}", f"write {forms}")
        kind, sep, rest = (part.strip() for part in text.strip().lower().partition(":"))
        if kind not in FILTER_KINDS or (sep and (kind == "none" or not rest)):
            raise _bad(f"{text.strip()[:40]!r} is not a filter", f"write {forms}")
        if not sep:
            return cls(kind)
        try:
            cutoff = float(rest)
        except ValueError:
            cutoff = math.nan
        if not (math.isfinite(cutoff) and cutoff > 0):
            raise _bad(f"the cut-off {rest[:20]!r} in {text.strip()[:40]!r} is not a positive frequency",
                       f"give it in Hz, e.g. '{kind}:8'")
        return cls(kind, cutoff_hz=cutoff)

    def text(self) -> str:
        """The :meth:`parse` form of these settings (order and window, if set, are not in it)."""
        return self.kind if self.cutoff_hz is None else f"{self.kind}:{self.cutoff_hz:g}"

    def describe(self) -> dict[str, Any]:
        """JSON-ready form (for model files): every field, ``None`` where defaulted."""
        return {"kind": self.kind, "cutoff_hz": self.cutoff_hz, "order": self.order, "window": self.window}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any] | None, *, source: str = "<filter>") -> FilterSettings:
        """Settings from :meth:`describe`'s form, e.g. read from a model file's meta."""
        if doc is None:
            return cls()
        kind = get(doc, "kind", str, source=source, root="filter", error=SettingsError, required=True,
                   choices=FILTER_KINDS)
        cutoff = get(doc, "cutoff_hz", float, source=source, root="filter", error=SettingsError,
                     positive=True)
        order = get(doc, "order", int, source=source, root="filter", error=SettingsError)
        window = get(doc, "window", int, source=source, root="filter", error=SettingsError)
        unknown = [k for k in doc if k not in ("kind", "cutoff_hz", "order", "window")]
        if unknown:
            raise SettingsError(f"{source}: unknown filter setting {unknown[0]!r}; fix: use kind, "
                                "cutoff_hz, order and window")
        return cls(kind=kind, cutoff_hz=cutoff, order=order, window=window)


#: No filter: the default of the models' ``filter=`` (the signals of :mod:`robodyn.signals.discretisation`).
NO_FILTER = FilterSettings()


def check_filter(value: Any) -> FilterSettings:
    """``value`` if it is a :class:`FilterSettings` (a model's ``filter=``); else a one-line
    SettingsError naming the fix."""
    if isinstance(value, FilterSettings):
        return value
    hint = f"FilterSettings.parse({value!r})" if isinstance(value, str) else "FilterSettings('butterworth')"
    raise _bad(f"filter must be a FilterSettings, got {type(value).__name__}",
               f"pass robodyn.signals.filtering.{hint}")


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
