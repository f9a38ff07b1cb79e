"""One entry point for your own robot's logs: :func:`load_log` → uniform Dataset episodes.

Units: SI and radians out (t s, q rad, τ N·m); a log's own units are named by the mapping
(CSV, Parquet) or are ROS's (bags); ``degrees=True`` reads q in degrees.

The steps, each in its own module: read the mapped columns (:mod:`.csv_log`,
:mod:`.parquet_log`, :mod:`.rosbag_log`), mend what real loggers write (:mod:`.repair`: rows
that miss a value, rows out of time order, angles that wrap at ±π), check for unit mistakes
(:mod:`.plausibility`: warnings), drop repeated stamps and refuse stamps that go back (a clock
reset), split at gaps, and
resample onto a uniform grid if asked (:mod:`.resampling`); each episode becomes a validated
:class:`~robodyn.data.Dataset` whose ``meta`` records where it came from.

Warnings (plausibility, dropped episodes, clock fallbacks, skipped messages) are issued
as :class:`LogWarning` (``warnings.warn``) and kept in every episode's
``meta["warnings"]``; the command line prints them.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..checks import check_int, check_real
from ..data import UNIFORM_ATOL, UNIFORM_RTOL, Dataset
from ..errors import DataError, SettingsError
from ..io.meta import clean_source, quote
from .bag_kind import bag_kind
from .csv_log import read_csv_log
from .mapping import ColumnMapping, as_mapping
from .grids import nice_step
from .parquet_log import read_parquet_log
from .plausibility import check_plausibility, check_time_unit
from .repair import drop_missing, sort_rows, unwrap_angles
from .repeats import repeated_rows
from .resampling import (GAP_STEPS, MIN_EPISODE_SAMPLES, Episode, clean_times, jitter_us, resample as
                       _resample, split_episodes)
from .resolve import effort_indices
from .rosbag_log import read_rosbag_log
from .table import RawLog

__all__ = ["load_log", "read_log", "LogWarning", "LOG_SUFFIXES"]

#: File types load_log reads (and rosbag2 directories).
LOG_SUFFIXES = (".csv", ".parquet", ".pq", ".db3", ".mcap")


#: The longest time between a log's rows that ``sample_period`` takes, s.
MAX_SAMPLE_PERIOD = 60.0


class LogWarning(UserWarning):
    """A log that loads, but looks wrong or was changed on the way (see the message)."""


def read_log(path: str | os.PathLike[str], *, mapping: Any = None, topic: str | None = None,
             joints: Sequence[str] | None = None, degrees: bool = False,
             effort_joints: Sequence[str | int] | None = None, sample_period: float | None = None) -> RawLog:
    """Read a log as recorded (no resampling), dispatching on its type, with what real loggers
    write mended (:mod:`.repair`: rows that miss a value dropped, rows written out of time order
    sorted, angles that wrap at ±π unwrapped; each in the RawLog's notes).

    Parameters are those of :func:`load_log`. Returns a :class:`~robodyn.logs.table.RawLog`.
    """
    p = Path(path)
    source = clean_source(path)
    if sample_period is not None:
        check_real(sample_period, f"{source}: sample_period = {sample_period!r} is not a positive number of "
                   f"seconds up to {MAX_SAMPLE_PERIOD:g}; fix: give the time between the log's rows, e.g. 0.004",
                   low=0, low_open=True, high=MAX_SAMPLE_PERIOD, numpy=True)
    raw = _read(p, source, mapping, topic, joints, degrees, effort_joints, sample_period is not None)
    if sample_period is not None:
        raw.t[:] *= float(sample_period)  # row numbers: the rows' stamps on a uniform clock
        raw.meta["sample_period"] = float(sample_period)  # the log's time is the rows' count times it
    return unwrap_angles(sort_rows(drop_missing(raw, source)))


def _read(p: Path, source: str, mapping: Any, topic: str | None, joints: Sequence[str] | None, degrees: bool,
          effort_joints: Sequence[str | int] | None, periodic: bool) -> RawLog:
    """The log as recorded, by its type (see :func:`read_log`); ``periodic``: a rows' period is given."""
    kind = bag_kind(p)
    if kind == "ros1":
        raise SettingsError(f"{source}: ROS 1 bags are not read; fix: convert it to ROS 2 "
                            "(rosbags-convert --src FILE.bag --dst DIR)")
    if kind == "ros2":
        if mapping is not None:
            raise SettingsError(f"{source}: a column mapping applies to CSV and Parquet logs, not to "
                                "bags; fix: choose the joints by name (joints=, --joints)")

        if periodic:
            raise SettingsError(f"{source}: a bag's messages carry their own stamps; fix: drop sample_period "
                                "(--sample-period)")
        raw = read_rosbag_log(p, topic=topic, joints=list(joints) if joints is not None else None)
        if degrees:
            raw.q[:] *= math.pi / 180.0
            if raw.qd is not None:
                raw.qd[:] *= math.pi / 180.0
            raw.meta["units"]["q"] = "deg"
        return _only_efforts(raw, effort_joints, source) if effort_joints is not None else raw
    cols = as_mapping(mapping)
    if topic is not None or (joints is not None and not cols.names_joints):
        raise SettingsError(f"{source}: topic and joints apply to ROS 2 bags (joint names also to a "
                            "mapping with {name} patterns); fix: map the columns of a CSV or Parquet log "
                            "with mapping= (--columns), e.g. q={name}_position")
    if degrees:
        if cols.units.get("q", "deg") != "deg":
            raise SettingsError(f"{source}: degrees=True but the mapping says q is in "
                                f"{cols.units['q']}; fix: keep one of the two")
        cols = cols.with_q_unit("deg")
    if (cols.t is None) != periodic:
        raise SettingsError(f"{source}: the mapping names the time column {quote(cols.t)} and sample_period "
                            "gives the rows' period too; fix: drop one of them" if periodic else
                            f"{source}: the mapping names no time column (t=); fix: add t=COLUMN to the "
                            "mapping (--columns), or give the time between rows, sample_period=S "
                            "(--sample-period S)")
    suffix = p.suffix.lower()
    if suffix == ".csv":
        return read_csv_log(p, cols, joints=joints, effort_joints=effort_joints)
    if suffix in (".parquet", ".pq"):
        return read_parquet_log(p, cols, joints=joints, effort_joints=effort_joints)
    if not p.exists():
        raise DataError(f"{source}: no such file or directory; fix: check the path")
    raise DataError(f"{source}: unknown log type {p.suffix or '(no extension)'!r}; fix: give a .csv, "
                    ".parquet, .db3 or .mcap file or a rosbag2 directory")


def _only_efforts(raw: RawLog, effort_joints: Sequence[str | int], source: str) -> RawLog:
    """A bag's log with τ kept only on the joints named (the others 0.0)."""
    labels = [name.rsplit(".", 1)[0] for name in raw.columns["q"]]
    effort = effort_indices(effort_joints, labels, source)
    tau = np.zeros_like(raw.tau)
    tau[:, list(effort)] = raw.tau[:, list(effort)]
    return replace(raw, tau=tau, effort=effort)


def _auto_step(t: np.ndarray) -> float:
    return nice_step(np.diff(t))[0]


def _repeats(raw: RawLog, dropping: bool, source: str) -> tuple[np.ndarray, list[str]]:
    """The log's repeated rows (:mod:`.repeats`), (N,) bool, and the warning about them."""
    stale = repeated_rows(raw.q, raw.qd)
    stale[1:] &= raw.t[1:] != raw.t[:-1]  # a row written twice under one stamp is a duplicate stamp (kept once)
    count = int(stale.sum())
    if not count:
        return stale, []
    what = "q and measured velocity" if raw.qd is not None else "q"
    share = (f"{count} rows ({100.0 * count / len(raw.t):.1f} %) repeat the row before on every joint's {what} "
             "under a new time stamp (a logger that read one state twice)")
    if not dropping:
        return stale, [f"{source}: {share}; they were kept: resample the log (--resample auto) to drop "
                       "them before the grid is made"]
    return stale, [f"{source}: {share}; their positions were dropped before resampling (the grid "
                   "interpolates between the others)"]


def _uniform_episodes(raw: RawLog, max_gap: float | None, min_samples: int, source: str
                      ) -> tuple[list[Episode], dict[str, Any], list[str]]:
    """Episodes of a log used as recorded: uniform within each, or a DataError naming resample."""
    t, q, tau, duplicates, qd = clean_times(raw.t, raw.q, raw.tau, source=source, also=(raw.qd,))
    if len(t) < 3:
        raise DataError(f"{source}: only {len(t)} distinct time stamps; fix: give a longer log")
    median = float(np.median(np.diff(t)))
    gap = GAP_STEPS * median if max_gap is None else float(max_gap)
    if not gap > 0:
        raise SettingsError(f"{source}: max_gap = {max_gap!r} is not a positive number of seconds; "
                            "fix: give the longest step to bridge, e.g. 0.05")
    ranges = split_episodes(t, gap)
    std, largest, mean = jitter_us(t, ranges, median)
    tol = UNIFORM_RTOL * median + UNIFORM_ATOL
    if largest * 1e-6 > tol:
        raise DataError(f"{source}: the time steps are not uniform: they differ from the median step "
                        f"{median:.6g} s by up to {largest:.3g} µs (std {std:.3g} µs; the tolerance "
                        f"is {tol * 1e6:.3g} µs); fix: resample onto a uniform grid, resample="
                        f"{_auto_step(t):g} (--resample {_auto_step(t):g}) or resample='auto'")
    episodes, dropped = [], 0
    for a, b in ranges:
        if b - a < max(3, min_samples):
            dropped += 1
            continue
        # the grid as robodyn writes it: exactly uniform, anchored at the episode's first stamp
        grid = t[a] + np.arange(b - a) * median
        episodes.append(Episode(t=grid, q=q[a:b], tau=tau[a:b], start=a, stop=b,
                                qd=None if qd is None else qd[a:b]))
    notes = [f"{source}: {dropped} episode(s) shorter than {max(3, min_samples)} samples between "
             "gaps were dropped"] if dropped else []
    if not episodes:
        raise DataError(f"{source}: no stretch between gaps has {max(3, min_samples)} samples; fix: "
                        "raise max_gap, or give a longer log")
    info = {"Tp": median, "resampled": False, "mean_step": mean, "median_step": median,
            "jitter_std_us": std, "jitter_max_us": largest, "max_gap": gap, "gaps": len(ranges) - 1,
            "duplicates": duplicates, "dropped_episodes": dropped}
    return episodes, info, notes


def load_log(path: str | os.PathLike[str], *, mapping: ColumnMapping | Mapping[str, Any] | str | None = None,
             topic: str | None = None, joints: Sequence[str] | None = None, resample: float | str | None = None,
             degrees: bool = False, max_gap: float | None = None, method: str = "cubic",
             min_samples: int = MIN_EPISODE_SAMPLES, limits: tuple[Any, Any] | None = None,
             effort_joints: Sequence[str | int] | None = None, sample_period: float | None = None) -> list[Dataset]:
    """Load a robot's log as uniform, validated episodes.

    Parameters
    ----------
    path : str or os.PathLike
        ``.csv``, ``.parquet`` (needs pyarrow), a rosbag2 directory or a ``.db3`` / ``.mcap`` file (needs rosbags).
    mapping : ColumnMapping, dict, str or path, optional
        CSV and Parquet: which columns are t, q, τ (and the measured velocity q̇) and their
        units (:mod:`robodyn.logs.mapping`: text ``t=time,q=joint{i}_pos:deg,tau=joint{i}_effort``
        or a JSON file). Default robodyn's own ``t,q1..qn,tau1..taun`` in SI.
    topic : str, optional
        Bags: the JointState topic (default the only one).
    joints : sequence of str, optional
        Bags: joint names in order (default the first message's order); CSV and Parquet:
        the names a ``{name}`` pattern of the mapping is filled with.
    resample : float or "auto", optional
        Grid step Tp, s, to resample onto; "auto": the median step rounded to a nice step
        (1, 2, 2.5, 4, 5, 8 × 10^k s) where that is within the jitter, else to 4
        significant digits (:mod:`robodyn.logs.grids`), so that every log of one logger
        gets the same grid. Rows that repeat the row before on every joint (a logger
        that read one state twice, :mod:`robodyn.logs.repeats`) are dropped first.
        Default: none, and a log that is not uniform (within 10⁻⁶·Tp) is refused, naming it.
    degrees : bool
        q is in degrees in the log (CSV/Parquet: same as ``q=...:deg``).
    max_gap : float, optional
        Longest step bridged, s; longer steps split the log into episodes. Default 3.5 ×
        the median step.
    method : {"cubic", "pchip", "linear"}
        Interpolation of positions when resampling (:mod:`robodyn.logs.resampling`).
    min_samples : int
        Shorter episodes are dropped (with a warning).
    limits : (lower, upper), optional
        Joint limits, rad (n,) each, for the plausibility check.
    effort_joints : sequence of str or int, optional
        The joints whose effort is recorded (names, or 1-based numbers): τ is read for
        those only, the others' τ is 0.0, and ``meta["effort_joints"]`` lists them
        (0-based, sorted). Default: every joint.
    sample_period : float, optional
        A CSV or Parquet log without a time column (no ``t`` mapped): row k is at k·sample_period, s.

    Returns
    -------
    list of Dataset
        The episodes in time order. ``meta``: ``source`` (file name), ``format``,
        ``mapping`` (or ``topic``/``joints``), ``units``, ``columns``, ``Tp``,
        ``resampling`` (``Tp``, method, jitter found: ``jitter_std_us``, ``jitter_max_us``,
        gaps, duplicates), ``episode`` (index), ``episode_name`` (``"<file>#<index>"``),
        ``n_episodes``, ``t_offset`` (s, the log's first stamp on its own clock),
        ``raw_range`` (the episode's ``[start, stop)`` in the log's samples once repeated
        stamps are dropped), ``notes``, ``warnings``, ``robodyn_version``,
        ``effort_joints`` (where given), ``repeated_rows`` (count found). Each Dataset's
        ``qd`` is the measured velocity where the log has one, else None.

    Raises
    ------
    DataError
        Bad files or contents, one line naming the file and the fix.
    SettingsError
        Options that cannot be used (a resample step coarser than the log, a mapping for a
        bag, a missing optional dependency naming ``pip install 'robodyn[logs]'``).
    """
    source = clean_source(path)
    check_int(min_samples, f"{source}: min_samples = {min_samples!r} must be an integer >= 3; fix: "
              f"give e.g. {MIN_EPISODE_SAMPLES}", low=3, numpy=False)
    raw = read_log(path, mapping=mapping, topic=topic, joints=joints, degrees=degrees,
                   effort_joints=effort_joints, sample_period=sample_period)
    found = _plausibility(raw, degrees, limits, source)
    notes = [f"{source}: {note}" for note in raw.notes]
    episodes, info, more = _episodes(raw, resample, max_gap, method, min_samples, source)
    said = found + notes + more
    for line in said:
        warnings.warn(line, LogWarning, stacklevel=2)
    base = _base_meta(raw, Path(path).name, info, len(episodes))
    del raw  # the raw arrays are not needed any more: keep the peak at about 3× the data
    return _datasets(episodes, base, Path(path).name, notes, said, source)


def _plausibility(raw: RawLog, degrees: bool, limits: tuple[Any, Any] | None, source: str) -> list[str]:
    """What looks wrong in the log's values (:mod:`.plausibility`), one warning line each."""
    lower, upper = limits if limits is not None else (None, None)
    labels = raw.meta.get("joints") or raw.columns["q"]
    found = check_plausibility(raw.q, raw.tau, degrees=degrees, names=labels,
                               lower=lower, upper=upper, source=source, effort=raw.effort)
    units = (raw.meta.get("mapping") or {}).get("units") or {}
    time_column = raw.columns.get("t") or []
    if time_column and "sample_period" not in raw.meta and isinstance(units.get("t"), str):
        found += check_time_unit(raw.t, units["t"], time_column[0], source)  # a bag's clock is ns
    return found


def _episodes(raw: RawLog, resample: float | str | None, max_gap: float | None, method: str, min_samples: int,
              source: str) -> tuple[list[Episode], dict[str, Any], list[str]]:
    """The log's uniform episodes (resampled onto Tp, or as logged where it is uniform; rows
    that repeat the row before dropped), the resampling's info and its warnings."""
    stale, said_repeats = _repeats(raw, resample is not None, source)
    if resample is None:
        episodes, info, more = _uniform_episodes(raw, max_gap, min_samples, source)
    else:
        auto = None
        if resample == "auto":  # the logger's step: a repeated read's stamp is not one of its samples
            Tp, auto = nice_step(np.diff(np.unique(raw.t[~stale])))
        else:
            Tp = resample
        if isinstance(Tp, str):
            raise SettingsError(f"{source}: resample = {Tp!r} is neither a step in s nor 'auto'; fix: "
                                "give e.g. 0.01, or 'auto'")
        done = _resample(raw.t, raw.q, raw.tau, Tp, max_gap=max_gap, method=method,
                         min_samples=min_samples, source=source, qd=raw.qd, stale=stale)
        episodes, info, more = done.episodes, {**done.info, "resampled": True}, done.warnings
        if auto is not None:
            info["auto"] = auto
    info["repeated_rows"] = int(stale.sum())
    return episodes, info, said_repeats + more


def _base_meta(raw: RawLog, name: str, info: dict[str, Any], n_episodes: int) -> dict[str, Any]:
    """The meta every episode of the log shares (see :func:`load_log`)."""
    units = raw.meta.get("units") or raw.meta.get("mapping", {}).get("units")
    base = {key: value for key, value in raw.meta.items() if key != "units"}
    base |= {"source": name, "units": units, "columns": raw.columns, "Tp": info["Tp"],
             "resampling": info, "n_episodes": n_episodes, "t_offset": raw.t0}
    if raw.effort is not None:
        base["effort_joints"] = [int(j) for j in raw.effort]
    return base


def _datasets(episodes: list[Episode], base: dict[str, Any], name: str, notes: list[str], said: list[str],
              source: str) -> list[Dataset]:
    """One validated Dataset per episode, each dropped from ``episodes`` once made (the peak stays low)."""
    out = []
    for i in range(len(episodes)):
        ep, episodes[i] = episodes[i], None  # type: ignore[call-overload]
        meta = {**base, "episode": i, "episode_name": f"{name}#{i}",
                "raw_range": [int(ep.start), int(ep.stop)], "notes": notes, "warnings": said,
                "robodyn_version": __version__}
        try:
            out.append(Dataset(ep.t, ep.q, ep.tau, meta, ep.qd))
        except DataError as exc:  # a bug upstream if it happens; still one line with the file
            raise DataError(str(exc).replace("<array>", f"{source} (episode {i})", 1)) from None
    return out
