"""The zero-phase low-pass filter's settings (:class:`FilterSettings`) and their rules.

Units: frequencies in Hz, Tp in s, windows in samples.

What the filters do, where they run and why is :mod:`robodyn.signals.filtering`'s docstring;
this module holds the settings a model keeps in its file: the kind, the cut-off (default
:func:`default_cutoff`: min(10 Hz, 0.4 × Nyquist)), the Butterworth order or the
Savitzky–Golay degree and window, checked and resolved for a sampling period.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..checks import in_range, is_int, is_real
from ..errors import SettingsError
from ..io.meta import get

__all__ = ["DEFAULT_CUTOFF_HZ", "DEFAULT_ORDER", "EDGE_DEGREE", "EDGE_FIT", "EDGE_PAD", "FILTER_KINDS", "FilterSettings",
           "MAX_PAD_SAMPLES", "MAX_WINDOW", "NO_FILTER", "NYQUIST_FRACTION", "check_filter", "default_cutoff"]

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
