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

``train`` takes several files, ``--data RUN1 RUN2 ...`` (the runs of one robot, all logs or all
datasets): their episodes are joined as a log's are, each file read as one is (``--window`` on
its own clock), the later ones onto the first one's grid.

Validation (``train``): ``--val FILE`` (any of the above), or a split of ``--data`` by time
(``--val-fraction F``: the last F of every episode; ``--val-window START:END``: that part of
the log's own time) or by episode (``--val-episodes I,J``: indices, negative from the end,
ranges such as ``52:``, or episode names such as ``log.csv#2``), by
:func:`robodyn.logs.split`.

What a real log carries (every verb that reads data): ``--effort-joints NAMES`` (the joints
whose effort is recorded; the others' τ is 0.0, neither fitted nor scored), ``--window
START:END`` (s of the log's own time), ``--decimate K`` or ``--Tp TP`` (every K-th sample
after a zero-phase anti-aliasing low-pass, :mod:`robodyn.logs.windows`). A ``{name}`` in
``--columns`` is filled with ``--joints`` (or, for ``evaluate`` and ``predict``, the model's
own joints), and ``evaluate``/``predict`` resample a log that needs it onto the model's
grid (its Tp) unless ``--resample`` says otherwise.
"""

from __future__ import annotations

import argparse
import re
import sys
import warnings
from pathlib import Path

from ..errors import DataError, SettingsError
from .warning_lines import say
from .robot import check_joint_order
from .values import positive_float

__all__ = ["add_log_options", "add_split_options", "is_bag", "is_log", "load_data", "load_model_and_data",
           "load_runs", "load_training_data", "log_samples"]

#: Suffixes that are always logs (never robodyn datasets).
_LOG_ONLY = (".parquet", ".pq", ".db3", ".mcap")
_COLUMNS_EXAMPLE = "--columns t=time,q=joint{i}_pos,tau=joint{i}_effort"


def add_log_options(parser) -> None:
    """The options that read a robot's own log (see the module docstring)."""
    parser.add_argument("--degrees", action="store_true", help="q is in degrees in the file (CSV, logs)")
    parser.add_argument("--columns", metavar="MAPPING",
                        help="a log's columns: 'role=columns[:unit],...' with roles t, q, tau and qd (measured "
                             "velocity, optional; columns a pattern with {i} = 1..n, {name} = the joints' names "
                             "(--joints) or names a|b|c; units t s|ms|us|ns, q rad|deg, tau N.m|Nm|mN.m, qd "
                             f"rad/s|deg/s), e.g. {_COLUMNS_EXAMPLE[10:]}; or a JSON mapping file (.json)")
    parser.add_argument("--effort-joints", type=_joint_names, metavar="NAMES",
                        help="the joints whose effort is recorded (names, or 1-based numbers, separated by "
                             "commas); the others' torque is 0.0, neither fitted nor scored (default: all)")
    parser.add_argument("--window", metavar="START:END",
                        help="use only the samples with START <= t < END, s of the log's own time (either may be "
                             "empty: 60: is from 60 s to the end)")
    parser.add_argument("--decimate", type=int, metavar="K",
                        help="keep every K-th sample after a zero-phase anti-aliasing low-pass (0.8 x the new "
                             "Nyquist frequency): e.g. 10 turns 1 kHz into 100 Hz")
    parser.add_argument("--Tp", type=float, metavar="TP", dest="target_tp",
                        help="decimate to this sampling period, s (a whole multiple of the data's; as --decimate)")
    parser.add_argument("--topic", help="ROS 2 bag: the sensor_msgs/JointState topic (default: the only one)")
    parser.add_argument("--resample", metavar="TP",
                        help="resample a log onto a uniform grid of step TP s, or 'auto': its median step rounded "
                             "to a nice one (1 ms, 10 ms, ...) within the jitter, and for evaluate/predict the model's "
                             "own Tp; positions by cubic spline, torques held. Default: a log whose stamps are not "
                             "uniform is resampled ('auto' to train, the model's Tp to evaluate or predict)")
    parser.add_argument("--sample-period", type=positive_float, metavar="S",
                        help="a CSV or Parquet log without a time column (--columns without t=): the time between "
                             "its rows, s (row k is at k x S)")
    parser.add_argument("--max-gap", type=float, metavar="S",
                        help="longest time step of a log bridged, s (default 3.5 median steps); longer "
                             "gaps split it into episodes")


def add_split_options(parser) -> None:
    """``--val-fraction``, ``--val-episodes`` and ``--val-window`` (``--val`` is the verb's own)."""
    parser.add_argument("--val-window", metavar="START:END",
                        help="validation = the samples of --data with START <= t < END, s of the log's own time")
    parser.add_argument("--val-fraction", type=float, metavar="F",
                        help="validation = the last fraction F (0 < F < 1) of every episode of --data")
    parser.add_argument("--val-episodes", metavar="I,J",
                        help="validation = these episodes of --data: indices (negative from the end), ranges "
                             "a:b (e.g. 52: for 52 to the last) or names, separated by commas")


def _joint_names(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",")]
    if not names or not all(names):
        raise argparse.ArgumentTypeError(f"must be joint names separated by commas, got {text[:60]!r}")
    return names


def is_bag(path: str) -> bool:
    """A ROS 2 bag, by content (:func:`robodyn.logs.bag_kind.bag_kind`): a directory, or a
    ``.db3`` or ``.mcap`` file."""
    from ..logs.bag_kind import bag_kind  # deferred: numpy, kept out of the CLI's start

    return bag_kind(path) == "ros2"


def is_log(path: str, args) -> bool:
    """Whether ``path`` is a measured log for the log readers (options, suffix or content)."""
    p = Path(path)
    asked = any(getattr(args, name, None) is not None
                for name in ("columns", "topic", "resample", "max_gap", "sample_period"))
    if asked or p.suffix.lower() in _LOG_ONLY:
        return True
    from ..logs.bag_kind import bag_kind  # deferred: numpy, kept out of the CLI's start

    return bag_kind(p) is not None  # a bag of either ROS by content (ROS 1: refused, with the fix)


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


def _print_warnings(caught, args=None) -> None:
    # one channel: warning_lines.say prints each of robodyn's warnings once per run

    for w in caught:
        say(w.message)


def load_data(path: str, args, *, model=None, window: str | None = None):
    """``path`` as one Dataset (a log's episodes joined), by the options in ``args``; with
    ``model`` (evaluate, predict) a log is read onto the model's grid and joints where it
    needs them; ``window`` (default ``args.window``) the part of the log's time to keep."""
    from .logdata import dataset_episodes, finish  # deferred: numpy, kept out of the CLI's start

    window = getattr(args, "window", None) if window is None else window
    if not is_log(path, args):
        from ..data import load_dataset  # deferred: numpy, kept out of the CLI's start

        try:
            data = load_dataset(path, degrees=args.degrees)
        except DataError as exc:
            if "header" in str(exc) and Path(path).suffix.lower() == ".csv":
                raise DataError(f"{str(exc).split('; fix:')[0]}; fix: give robodyn's header t,q1..qn,tau1..taun, "
                                f"or map the log's columns, e.g. {_COLUMNS_EXAMPLE}") from None
            raise
        return finish(dataset_episodes(data, args, path), args, window, model=model)
    from ..logs import load_log  # deferred: numpy, kept out of the CLI's start

    resample = _resample(args.resample)
    grid = None if model is None else float(model.Tp_)
    options = {**_read_options(path, args, model), "max_gap": args.max_gap}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            if model is not None and resample == "auto":  # the model's grid: what "auto" is for
                episodes = _load_on_grid(load_log, path, grid, options)[0]
            else:
                episodes = load_log(path, resample=resample, **options)
        except DataError as exc:
            if resample is not None or "resample" not in str(exc):
                raise
            # a log with jittery stamps is resampled by default (the jitter is reported below):
            # onto the model's grid to evaluate or predict, onto its own 'auto' grid to train
            caught.clear()
            episodes, where = _load_on_grid(load_log, path, grid, options, getattr(model, "grid_label", None))
            print(f"robodyn: note: {Path(path).name[:60]} is not uniform: resampled onto {where}, "
                  f"Tp = {episodes[0].Tp:g} s (--resample TP to choose another)", file=sys.stderr)
    _print_warnings(caught, args)
    info = episodes[0].meta.get("resampling", {})
    samples = sum(e.N for e in episodes)
    how = (f"resampled onto Tp = {info['Tp']:g} s" if info.get("resampled")
           else f"uniform at Tp = {info.get('Tp', episodes[0].Tp):g} s")
    print(f"read {Path(path).name[:60]}: {samples} samples in {len(episodes)} episode(s), {how}; time-stamp "
          f"jitter {info.get('jitter_std_us', 0.0):.3g} µs RMS, {info.get('jitter_max_us', 0.0):.3g} µs at most; "
          f"{info.get('gaps', 0)} gap(s) split"
          + (f"; {info['repeated_rows']} repeated row(s)" if info.get("repeated_rows") else ""))
    return finish(episodes, args, window, model=model)


def _read_options(path: str, args, model) -> dict:
    """The log readers' options that ``args`` sets (mapping, topic, joints, degrees, efforts)."""
    given, own = getattr(args, "joints", None), _model_joints(model)
    check_joint_order(given, own)  # the model's q follows its robot's order
    joints = _log_joints(path, args, given, own)
    return dict(mapping=args.columns, topic=args.topic, joints=joints, degrees=args.degrees,
                effort_joints=_effort_joints(args, joints, given or own),
                sample_period=getattr(args, "sample_period", None))


def _model_joints(model) -> list[str] | None:
    """The joint names of a fitted model's robot, in its q's order (None without a model or names)."""
    return list(getattr(getattr(model, "robot_", None), "joint_names", None) or []) or None


def _effort_joints(args, log_joints: list[str] | None, joints: list[str] | None) -> list[str] | None:
    """``--effort-joints``; where the log's columns are numbered (``{i}``, not named by the joints),
    the names of the joints they hold in order (``joints``: ``--joints``, else the model's) are read
    as their numbers."""
    effort = getattr(args, "effort_joints", None)
    if effort is None or joints is None or log_joints is not None:
        return effort
    return [str(joints.index(name) + 1) if name in joints else name for name in effort]


def log_samples(path: str, args, model=None):
    """A measured log's stamps as recorded, on the log's own clock (s), (N,), and its efforts
    there, (N, n) in the log's effort units; None for robodyn's own dataset files (their
    samples are the stamps)."""
    if not is_log(path, args):
        return None
    from ..logs.loader import read_log  # deferred: numpy, kept out of the CLI's start

    raw = read_log(path, **_read_options(path, args, model))
    return raw.t + raw.t0, raw.tau


def _load_on_grid(load_log, path: str, grid: float | None, options: dict,
                  label: str | None = None) -> tuple[list, str]:
    """A non-uniform log resampled onto the model's grid ``grid`` (s; ``label`` names it, default
    "the model's grid"), or onto its own 'auto' grid where ``grid`` is None (train) or coarser
    than the log (a model trained on decimated data: :func:`robodyn.cli.logdata.finish`
    decimates it to the model's Tp)."""
    if grid is None:
        return load_log(path, resample="auto", **options), "its own grid ('auto')"
    try:
        return load_log(path, resample=grid, **options), label or "the model's grid"
    except SettingsError as exc:
        if "coarser than the log" not in str(exc):
            raise
        return load_log(path, resample="auto", **options), "its own grid ('auto'), to be decimated to the model's"


def _log_joints(path: str, args, given: list[str] | None, own: list[str] | None) -> list[str] | None:
    """The joint names for a bag (``given``: ``--joints``) or a ``{name}`` mapping (``given``, else
    ``own``, the model's); None for numbered columns."""
    if is_bag(path):
        return given
    from ..logs import as_mapping  # deferred: numpy, kept out of the CLI's start

    if args.columns is None or not as_mapping(args.columns).names_joints:
        return None
    return own if given is None else given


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


class _Grid:
    """The first training file's grid, which the others are read onto (as a model's grid,
    :func:`load_data`)."""

    grid_label = "the first --data file's grid"

    def __init__(self, Tp: float) -> None:
        self.Tp_ = Tp


def load_runs(paths: list[str], args, *, window: str | None = None):
    """``train --data A B ...``: every file's episodes (each file read as :func:`load_data` reads
    one, ``--window`` on its own clock) in one Dataset, the later files on the first one's grid
    (resampled or decimated as ``evaluate`` reads a log for a model)."""
    if len(paths) == 1:
        return load_data(paths[0], args, window=window)
    try:
        first = load_data(paths[0], args, window=window)
    except DataError as error:
        raise _split_run(error, paths) from None
    from ..data import UNIFORM_RTOL, join_episodes  # deferred: numpy, kept out of the CLI's start

    episodes = first.episodes()
    for path in paths[1:]:
        more = load_data(path, args, model=_Grid(first.Tp), window=window)
        if more.n != first.n or abs(more.Tp - first.Tp) > UNIFORM_RTOL * first.Tp:  # join_episodes' rule
            raise SettingsError(f"{str(path)[:80]}: n = {more.n} joints at Tp = {more.Tp:g} s, but the first "
                                f"--data file {str(paths[0])[:80]} has n = {first.n} at Tp = {first.Tp:g} s; fix: "
                                f"give runs of one robot, on one grid (--resample {first.Tp:g})")
        episodes += more.episodes()
    return join_episodes(episodes)


def _split_run(error: Exception, paths: list[str]) -> Exception:
    """The error of the first of several --data files, or, where it misses a mapped column that
    another file holds, what that means: one run split by signal into files."""
    from ..io.messages import quote  # deferred: only this refusal needs it
    from ..logs.csv_log import header_names  # deferred: numpy, kept out of the CLI's start
    from ..logs.resolve import MissingColumnError  # deferred: numpy, kept out of the CLI's start

    if not isinstance(error, MissingColumnError):
        return error
    for path in paths[1:]:
        try:
            holds = error.column in header_names(path)
        except (DataError, OSError, UnicodeDecodeError):
            continue
        if holds:
            return DataError(f"{str(paths[0])[:80]} has no column {quote(error.column)}, which "
                             f"{str(path)[:80]} holds: several --data files are several runs, each with every "
                             "mapped column; fix: if the files are one run split by signal, join them by column "
                             "first (docs/real_robots.md: paste -d, A <(cut -d, -f2- B) > run.csv)")
    return error


def load_training_data(args):
    """The training data and the validation data (or None) of ``train``."""
    from ..data import join_episodes  # deferred: numpy, kept out of the CLI's start

    fraction, chosen, val_window = args.val_fraction, args.val_episodes, getattr(args, "val_window", None)
    given = [flag for flag, v in (("--val", args.val), ("--val-fraction", fraction), ("--val-episodes", chosen),
                                  ("--val-window", val_window)) if v is not None]
    if len(given) > 1:
        raise SettingsError(f"{' and '.join(given)} all choose the validation data; fix: give one of them")
    from .logdata import check_windows  # deferred: numpy, kept out of the CLI's start

    check_windows(args)
    paths = getattr(args, "data_paths", None) or [args.data]
    data = load_runs(paths, args)
    if val_window is not None:
        return data, load_runs(paths, args, window=val_window)
    if fraction is None and chosen is None:
        return data, (load_data(args.val, args) if args.val else None)
    from ..logs import split  # deferred: numpy, kept out of the CLI's start

    episodes = data.episodes()
    names = None if chosen is None else _episode_choice(chosen, len(episodes))
    train, val = split(episodes, val_fraction=fraction, val_episodes=names)
    return join_episodes(train), join_episodes(val)


def load_model_and_data(args):
    """``--model`` and ``--data`` of evaluate and predict: the model, and the data read onto
    its grid and joints, checked against the robot the model was made for."""
    from ..models import load_model  # deferred: numpy, kept out of the CLI's start
    from ..robot_match import check_model_data  # deferred: numpy, kept out of the CLI's start

    model = load_model(args.model)
    data = load_data(args.data, args, model=model)
    for line in check_model_data(model, data.meta, model_path=args.model, data_path=args.data):
        say(line)
    model.check_compatible(data)
    return model, data
