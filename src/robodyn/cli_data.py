"""The data options of the command line: robodyn's dataset files, a robot's own logs, splits.

Units: SI and radians after loading (t s, q rad, τ N·m); ``--degrees`` and the mapping's
units say what a log holds.

``--data PATH`` is a robodyn dataset (``.npz``, or ``.csv`` with the header
``t,q1..qn,tau1..taun``) unless it is a log: a ``.parquet``/``.pq`` file, a ROS 2 bag
(a directory, ``.db3`` or ``.mcap``), or any file given with one of the log options
(``--columns``, ``--topic``, ``--resample``, ``--max-gap``). Logs go through
:func:`robodyn.logs.load_log` (column mapping, plausibility warnings, gaps split into
episodes, resampling) and their episodes are joined into one dataset that keeps the
boundaries (:func:`robodyn.data.join_episodes`). Warnings are printed as
``robodyn: warning: ...`` lines on standard error.

Validation (``train``): ``--val FILE`` (any of the above), or a split of ``--data`` by time
(``--val-fraction F``: the last F of every episode) or by episode (``--val-episodes
I,J``: indices, negative from the end, ranges such as ``52:``, or episode names such as
``log.csv#2``), by
:func:`robodyn.logs.split`.
"""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path

from .errors import DataError, SettingsError

__all__ = ["add_log_options", "add_split_options", "is_bag", "load_data", "load_training_data"]

#: Suffixes that are always logs (never robodyn datasets).
_LOG_ONLY = (".parquet", ".pq", ".db3", ".mcap")
_COLUMNS_EXAMPLE = "--columns t=time,q=joint{i}_pos,tau=joint{i}_effort"


def add_log_options(parser) -> None:
    """The options that read a robot's own log (see the module docstring)."""
    parser.add_argument("--degrees", action="store_true", help="q is in degrees in the file (CSV, logs)")
    parser.add_argument("--columns", metavar="MAPPING",
                        help="a log's columns: 'role=columns[:unit],...' with roles t, q, tau (columns a "
                             "pattern with {i} = 1..n or names a|b|c; units t s|ms|us|ns, q rad|deg, tau "
                             f"N.m|Nm|mN.m), e.g. {_COLUMNS_EXAMPLE[10:]}; or a JSON mapping file (.json)")
    parser.add_argument("--topic", help="ROS 2 bag: the sensor_msgs/JointState topic (default: the only one)")
    parser.add_argument("--resample", metavar="TP",
                        help="resample a log onto a uniform grid of step TP s (or 'auto': its median step); "
                             "positions by cubic spline, torques held")
    parser.add_argument("--max-gap", type=float, metavar="S",
                        help="longest time step of a log bridged, s (default 3.5 median steps); longer "
                             "gaps split it into episodes")


def add_split_options(parser) -> None:
    """``--val-fraction`` and ``--val-episodes`` (``--val`` is the verb's own)."""
    parser.add_argument("--val-fraction", type=float, metavar="F",
                        help="validation = the last F (0 < F < 1) of every episode of --data")
    parser.add_argument("--val-episodes", metavar="I,J",
                        help="validation = these episodes of --data: indices (negative from the end), ranges "
                             "a:b (e.g. 52: for 52 to the last) or names, separated by commas")


def is_bag(path: str) -> bool:
    """A ROS 2 bag: a directory, or a ``.db3`` or ``.mcap`` file."""
    p = Path(path)
    return p.is_dir() or p.suffix.lower() in (".db3", ".mcap")


def _is_log(path: str, args) -> bool:
    p = Path(path)
    asked = any(getattr(args, name, None) is not None for name in ("columns", "topic", "resample", "max_gap"))
    return asked or p.is_dir() or p.suffix.lower() in _LOG_ONLY


def _resample(text: str | None):
    if text is None or text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise SettingsError(f"--resample {text[:30]!r} is not a step > 0 in s or 'auto'; fix: e.g. --resample 0.01")
    return value


def _print_warnings(caught) -> None:
    seen = set()
    for w in caught:
        text = " ".join(str(w.message).split())
        if text not in seen:
            seen.add(text)
            print(f"robodyn: warning: {text}", file=sys.stderr)


def load_data(path: str, args):
    """``path`` as one Dataset (a log's episodes joined), by the options in ``args``."""
    from .data import join_episodes, load_dataset

    if not _is_log(path, args):
        try:
            return load_dataset(path, degrees=args.degrees)
        except DataError as exc:
            if "header" in str(exc) and Path(path).suffix.lower() == ".csv":
                raise DataError(f"{str(exc).split('; fix:')[0]}; fix: give robodyn's header t,q1..qn,tau1..taun, "
                                f"or map the log's columns, e.g. {_COLUMNS_EXAMPLE}") from None
            raise
    from .logs import load_log

    joints = getattr(args, "joints", None) if is_bag(path) else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        episodes = load_log(path, mapping=args.columns, topic=args.topic, joints=joints,
                            resample=_resample(args.resample), degrees=args.degrees, max_gap=args.max_gap)
    _print_warnings(caught)
    info = episodes[0].meta.get("resampling", {})
    samples = sum(e.N for e in episodes)
    how = (f"resampled onto Tp = {info['Tp']:g} s" if info.get("resampled")
           else f"uniform at Tp = {info.get('Tp', episodes[0].Tp):g} s")
    print(f"read {Path(path).name[:60]}: {samples} samples in {len(episodes)} episode(s), {how}; time-stamp "
          f"jitter {info.get('jitter_std_us', 0.0):.3g} µs RMS, {info.get('jitter_max_us', 0.0):.3g} µs at most; "
          f"{info.get('gaps', 0)} gap(s) split")
    return join_episodes(episodes)


def _episode_choice(text: str, count: int) -> list:
    """``--val-episodes``: indices (negative from the end), ranges ``a:b`` (Python's slice
    rule, e.g. ``52:`` for 52 to the last) or names, separated by commas."""
    out: list = []
    for item in (part.strip() for part in text.split(",")):
        bounds = re.fullmatch(r"(-?\d*):(-?\d*)", item)
        if bounds:
            lo, hi = (int(b) if b else None for b in bounds.groups())
            chosen = list(range(count))[slice(lo, hi)]
            if not chosen:
                raise SettingsError(f"--val-episodes {item!r} selects none of the {count} episodes; fix: give a "
                                    f"range inside 0:{count}")
            out.extend(chosen)
            continue
        try:
            out.append(int(item))
        except ValueError:
            out.append(item)
    return out


def load_training_data(args):
    """The training data and the validation data (or None) of ``train``."""
    from .data import join_episodes

    data = load_data(args.data, args)
    fraction, chosen = args.val_fraction, args.val_episodes
    if args.val and (fraction is not None or chosen is not None):
        raise SettingsError("--val and --val-fraction/--val-episodes both choose the validation data; "
                            "fix: give one of them")
    if fraction is None and chosen is None:
        return data, (load_data(args.val, args) if args.val else None)
    from .logs import split

    episodes = data.episodes()
    names = None if chosen is None else _episode_choice(chosen, len(episodes))
    train, val = split(episodes, val_fraction=fraction, val_episodes=names)
    return join_episodes(train), join_episodes(val)
