"""The verbs of the ``robodyn`` command: its parser and one function per verb.

Each verb checks its options, and every output name with them, before it reads any data or
starts any work; then it calls the Python API. :mod:`robodyn.cli` runs them.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .errors import SettingsError

__all__ = ["COMMANDS", "build_parser"]

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, like the rest of the CLI."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"robodyn: error: {message}; fix: see '{self.prog} --help'\n")


def _integer(minimum: int, maximum: int):
    def parse(text: str) -> int:
        # Non-numbers get the same message: argparse would otherwise name this function.
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if not minimum <= value <= maximum:
            raise argparse.ArgumentTypeError(f"must be an integer from {minimum} to {maximum}, got {text[:30]!r}")
        return value

    parse.__name__ = "integer"
    return parse


def _number(*, positive: bool):
    """A finite number > 0 (``positive``) or >= 0, with a message naming the rule."""
    import math

    rule = "a positive number" if positive else "a non-negative number"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text[:30]!r}")
        return value

    parse.__name__ = "number"
    return parse


_nonnegative_float = _number(positive=False)
_positive_float = _number(positive=True)

#: CLI names of the model kinds (robodyn.models.registry.CLI_NAMES, listed here so that
#: --help needs no import of the models)
MODEL_CHOICES = ("niim", "iim", "rigid-body")
#: Upper bounds of options that size the work (each refused above with a message naming it)
MAX_EPOCHS = 10**7
MAX_SEEDS = 1000
MAX_HIDDEN = 1000


def build_parser() -> argparse.ArgumentParser:
    from ._version import __version__

    parser = _Parser(prog="robodyn", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"robodyn {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    robot_help = "puma560 (default), planar2 or the path of a URDF file"
    sim = sub.add_parser("simulate", help="simulate a robot along a reference trajectory; write a dataset")
    reference = sim.add_mutually_exclusive_group(required=True)
    reference.add_argument("--preset", choices=["paper-test", "paper-train"], help="the paper's Table 1 trajectories")
    reference.add_argument("--trajectory", help="a Fourier excitation written by 'robodyn excite' (.json)")
    sim.add_argument("--duration", type=_positive_float, default=None,
                     help="simulated time, s (default: 10 s for a preset, one period for --trajectory)")
    sim.add_argument("--robot", default="puma560", help=robot_help)
    sim.add_argument("--controller", default="smc-sign", choices=["smc-sign", "smc-sat", "computed-torque"],
                     help="smc-sign: classic chattering sliding mode (default); smc-sat: boundary layer")
    sim.add_argument("--seed", type=_integer(0, 2**32 - 1), default=0, help="seed of the measurement noise")
    sim.add_argument("--noise-deg", type=_nonnegative_float, default=0.0,
                     help="std of Gaussian noise on recorded q, degrees (default 0)")
    sim.add_argument("--quantum-deg", type=_nonnegative_float, default=0.0,
                     help="encoder resolution of recorded q, degrees (default 0: off)")
    sim.add_argument("--friction", action="store_true", help="switch the plant's joint friction on")
    sim.add_argument("--out", required=True, help="dataset file, .npz or .csv")
    sim.add_argument("--plot", help="figure of trajectories and torques, .png")

    ex = sub.add_parser("excite", help="optimise a periodic Fourier excitation for identification; write TRAJ.json")
    ex.add_argument("--robot", default="puma560", help=robot_help)
    ex.add_argument("--harmonics", type=_integer(1, 50), default=5, help="harmonics L per joint (default 5)")
    ex.add_argument("--period", type=_positive_float, default=10.0, help="period of the excitation, s (default 10)")
    ex.add_argument("--seed", type=_integer(0, 2**32 - 1), default=0, help="seed of the random starts")
    ex.add_argument("--starts", type=_integer(1, 1000), default=16, help="optimiser starts (default 16)")
    ex.add_argument("--time-budget", type=_positive_float, default=60.0, help="wall time limit, s (default 60)")
    ex.add_argument("--qd-max", type=_positive_float, default=2.0, help="joint speed limit, rad/s (default 2)")
    ex.add_argument("--qdd-max", type=_positive_float, default=10.0,
                    help="joint acceleration limit, rad/s^2 (default 10)")
    ex.add_argument("--q-min-deg", type=float, nargs="+", help="position box, lower ends, degrees (one per joint)")
    ex.add_argument("--q-max-deg", type=float, nargs="+", help="position box, upper ends, degrees (one per joint)")
    ex.add_argument("--out", required=True, help="trajectory file, .json")

    train = sub.add_parser("train", help="train a model on a dataset; write a model file")
    train.add_argument("--model", required=True, choices=list(MODEL_CHOICES))
    train.add_argument("--data", required=True, help="training dataset, .npz or .csv")
    train.add_argument("--val", help="validation dataset for early stopping")
    train.add_argument("--epochs", type=_integer(1, MAX_EPOCHS), default=None,
                       help="Levenberg-Marquardt epoch limit (default 1000, the paper's)")
    train.add_argument("--seed", type=_integer(0, 2**32 - 1), default=0)
    train.add_argument("--hidden", type=_integer(1, MAX_HIDDEN), nargs="+", default=[2],
                       help="hidden layer widths of each sub-network (default: 2)")
    train.add_argument("--robot", help="rigid-body: the robot whose kinematics the model uses (" + robot_help + ")")
    train.add_argument("--weighting", choices=["ols", "wls"], default="ols",
                       help="rigid-body: ordinary or weighted (per-joint noise) least squares")
    train.add_argument("--no-friction", action="store_true", help="rigid-body: no viscous and Coulomb columns")
    train.add_argument("--discretisation", choices=["paper", "zoh"], default="paper",
                       help="torque input of the discrete model: paper = tau(k) (eqs. 7, 13), "
                            "zoh = (tau(k-1) + tau(k))/2")
    train.add_argument("--degrees", action="store_true", help="CSV q columns are in degrees")
    train.add_argument("--out", required=True, help="model file, .npz")

    ev = sub.add_parser("evaluate", help="one-step Qav/Qmax of a model on a dataset, with floors")
    ev.add_argument("--model", required=True)
    ev.add_argument("--data", required=True)
    ev.add_argument("--robot", help="the robot that recorded the data (puma560, planar2 or a URDF path), "
                                    "for the oracle floor")
    ev.add_argument("--degrees", action="store_true", help="CSV q columns are in degrees")
    ev.add_argument("--closed-loop", action="store_true",
                    help="also run the model as the plant under the data's controller along its reference")
    ev.add_argument("--computed-torque", action="store_true",
                    help="also run the true robot under computed torque with the model's M and H")
    ev.add_argument("--controller", choices=["smc-sign", "smc-sat", "computed-torque"],
                    help="the controller for --closed-loop (default: the one recorded in the data's meta)")
    ev.add_argument("--no-free-run", action="store_true", help="skip the open-loop free run")
    ev.add_argument("--json", help="write the scores as JSON here")
    ev.add_argument("--plot", help="figure of the errors against time and of M, .png")

    pr = sub.add_parser("predict", help="one-step predictions of a model; write a CSV")
    pr.add_argument("--model", required=True)
    pr.add_argument("--data", required=True)
    pr.add_argument("--degrees", action="store_true", help="CSV q columns are in degrees")
    pr.add_argument("--out", required=True, help="predictions, .csv: index,q1..qn (rad)")

    rep = sub.add_parser("reproduce", help="the whole paper: simulate, train, evaluate, report")
    rep.add_argument("--out", default="results", help="output directory (default ./results)")
    rep.add_argument("--seeds", type=_integer(1, MAX_SEEDS), default=5, help="training seeds per model (default 5)")
    rep.add_argument("--epochs", type=_integer(1, MAX_EPOCHS), default=1000)
    rep.add_argument("--controller", default="smc-sign", choices=["smc-sign", "smc-sat"])
    rep.add_argument("--no-beyond", action="store_true",
                     help="only the paper (skip the second part: excitation, rigid-body model, every protocol)")
    rep.add_argument("--beyond-seeds", type=_integer(1, MAX_SEEDS), default=3,
                     help="training seeds of the networks in the second part (default 3)")
    return parser


# ------------------------------------------------------------------------------ checks


def _check_output(path: str, suffixes: tuple[str, ...], what: str, *inputs) -> None:
    """An output path of the right kind, not one of the inputs, writable: before any work."""
    from .io.atomic import check_writable

    if Path(path).suffix.lower() not in suffixes:
        shown = " or ".join(suffixes)
        raise SettingsError(f"{path[:80]}: {what} are written as {shown}; fix: name the output with a "
                            f"{shown} extension")
    check_writable(path)
    target = Path(path).resolve()
    for source in inputs:
        if source and Path(source).resolve() == target:
            raise SettingsError(f"{path[:80]}: the output would overwrite the input {source[:80]}; "
                                "fix: choose another output path")


def _robot(spec: str, **kwargs):
    """A robot from the command line: a built-in name or the path of a URDF file."""
    from . import robots

    if spec.lower().endswith(".urdf") or os.sep in spec:
        return robots.from_urdf(spec, **kwargs)
    if spec == "urdf":
        raise SettingsError("--robot urdf needs the file: pass --robot PATH.urdf instead")
    return robots.get(spec, **kwargs)


# ------------------------------------------------------------------------------ verbs


def _reference(args, robot):
    """The reference trajectory and the simulated duration (s) of ``simulate``."""
    if args.preset:
        from .paper import DURATION, preset_trajectory

        return preset_trajectory(args.preset), args.duration or DURATION, args.preset
    from .identification import load_trajectory

    trajectory = load_trajectory(args.trajectory)
    return trajectory, args.duration or trajectory.period, Path(args.trajectory).name


def _cmd_simulate(args) -> None:
    import numpy as np

    from .control import controller_from_name
    from .data import check_output_path
    from .paper import TP
    from .simulation import Measurement, simulate

    check_output_path(args.out)
    if args.plot:
        _check_output(args.plot, (".png",), "figures", args.out)
    if args.trajectory:
        _refuse_same(args.out, args.trajectory)
    robot = _robot(args.robot, friction=True) if args.friction else _robot(args.robot)
    trajectory, duration, label = _reference(args, robot)
    if trajectory.n != robot.n:
        raise SettingsError(f"the trajectory {label!r} is for a {trajectory.n}-joint robot but robot "
                            f"{args.robot[:60]!r} has {robot.n} joints; fix: use a trajectory made for this robot "
                            "('robodyn excite --robot ...')")
    # The controller's model is the plant's, friction included: without its friction the
    # PUMA's Coulomb torques (~25 N·m at joint 1) stall it far from the reference.
    controller = controller_from_name(args.controller, robot)
    measurement = None
    if args.noise_deg or args.quantum_deg:
        measurement = Measurement(noise_std=np.deg2rad(args.noise_deg), quantum=np.deg2rad(args.quantum_deg),
                                  seed=args.seed)
    meta = {"controller_name": args.controller, "seed": args.seed}
    meta["preset" if args.preset else "trajectory_file"] = label
    dataset = simulate(robot, trajectory, controller, Tp=TP, T=duration, measurement=measurement, meta=meta)
    dataset.save(args.out)
    if args.plot:
        from .report import plot_dataset

        plot_dataset(dataset, trajectory, args.plot, title=f"{label}, {args.controller}")
    print(f"wrote {args.out}: {dataset.N} samples, {dataset.n} joints, Tp = {dataset.Tp:g} s")


def _refuse_same(out: str, source: str) -> None:
    if Path(out).resolve() == Path(source).resolve():
        raise SettingsError(f"{out[:80]}: the output would overwrite the input {source[:80]}; "
                            "fix: choose another output path")


def _excitation_limits(args, robot):
    import numpy as np

    from .identification import ExcitationLimits, limits_from_robot, paper_box

    if (args.q_min_deg is None) != (args.q_max_deg is None):
        raise SettingsError("--q-min-deg and --q-max-deg go together; fix: give both, one value per joint")
    if args.q_min_deg is not None:
        for name, values in (("--q-min-deg", args.q_min_deg), ("--q-max-deg", args.q_max_deg)):
            if len(values) != robot.n:
                raise SettingsError(f"{name} has {len(values)} values but the robot has {robot.n} joints; "
                                    "fix: give one value per joint, in degrees")
        for j, (lo, hi) in enumerate(zip(args.q_min_deg, args.q_max_deg)):
            if not hi > lo:
                raise SettingsError(f"--q-max-deg for joint {j + 1} ({hi:g}°) is not above --q-min-deg ({lo:g}°); "
                                    "fix: give each joint a box with upper end > lower end")
        return ExcitationLimits(q_min=tuple(np.deg2rad(args.q_min_deg)), q_max=tuple(np.deg2rad(args.q_max_deg)),
                                qd_max=(args.qd_max,) * robot.n, qdd_max=(args.qdd_max,) * robot.n)
    if args.robot == "puma560":
        # the union of the paper's Table 1 boxes (the PUMA model carries no joint limits)
        return paper_box(qd_max=args.qd_max, qdd_max=args.qdd_max)
    try:
        return limits_from_robot(robot, qd_max=args.qd_max, qdd_max=args.qdd_max)
    except SettingsError as exc:
        if "no finite position limits" not in str(exc):
            raise
        raise SettingsError(f"robot {args.robot[:60]!r} has joints without position limits; fix: pass a box with "
                            "--q-min-deg and --q-max-deg (one value per joint, degrees)") from None


def _cmd_excite(args) -> None:
    from .identification import optimise_excitation, save_trajectory
    from .progress import progress_bar

    _check_output(args.out, (".json",), "trajectories")
    robot = _robot(args.robot)
    limits = _excitation_limits(args, robot)
    with progress_bar(total=args.starts, desc="excite", unit="start", leave=False, disable=None) as bar:
        def advance(done, total, best):
            bar.update(done - bar.n)
            bar.set_postfix(cond=f"{best:.3g}")

        trajectory, info = optimise_excitation(robot, limits, harmonics=args.harmonics, period=args.period,
                                               starts=args.starts, seed=args.seed,
                                               time_budget=args.time_budget, progress=advance)
    save_trajectory(trajectory, args.out, condition_number=info.condition_number, robot=robot.describe(),
                    limits=limits.describe(), seed=args.seed,
                    matrix="base regressor (rigid body, armature, viscous, Coulomb columns), SI units, "
                           "no column scaling, 1000 samples per period")
    if info.condition_number > 1e3:
        import sys

        print(f"robodyn: warning: the condition number {info.condition_number:.3g} is high: the limits leave the "
              "robot little room to move; widen the box or raise --qd-max/--qdd-max", file=sys.stderr)
    print(f"wrote {args.out}: condition number {info.condition_number:.4g} of the base regressor "
          f"({info.base.rank} base parameters; the start was {info.start_condition_number:.4g}), "
          f"{len(info.starts)} starts in {info.wall_time:.1f} s ({info.reason})")


def _cmd_train(args) -> None:
    from .data import load_dataset
    from .models import model_class
    from .parallel import cli_n_jobs

    _check_output(args.out, (".npz",), "model files", args.data, args.val)
    cls = model_class(args.model)
    if args.model == "rigid-body":
        if not args.robot:
            raise SettingsError("a rigid-body model needs the robot's kinematics; fix: pass --robot "
                                "(puma560, planar2 or the path of a URDF file)")
        if args.val:
            raise SettingsError("--val is for the networks' early stopping; a least-squares fit has none; "
                                "fix: evaluate the model on the validation data instead")
        robot = _robot(args.robot)
        model = cls(robot=robot, weighting=args.weighting, viscous=not args.no_friction,
                    coulomb=not args.no_friction, discretisation=args.discretisation)
    else:
        model = cls(hidden=tuple(args.hidden), epochs=args.epochs, seed=args.seed,
                    discretisation=args.discretisation, n_jobs=cli_n_jobs())
    model._validate_params()
    data = load_dataset(args.data, degrees=args.degrees)
    validation = load_dataset(args.val, degrees=args.degrees) if args.val else None
    model.fit(data) if validation is None else model.fit(data, validation=validation)
    model.save(args.out)
    print(f"wrote {args.out}: {model.kind}, {_training_summary(model)}")


def _training_summary(model) -> str:
    if hasattr(model, "network_"):
        return (f"{model.network_.n_params} weights per joint, {model.fit_time_:.1f} s; "
                f"stop: {', '.join(map(str, model.stop_reason_))}")
    if hasattr(model, "base_parameters_"):
        return (f"{len(model.base_parameters_)} base parameters, condition number of the regressor "
                f"{getattr(model, 'condition_number_', float('nan')):.3g}, {model.fit_time_:.2f} s")
    return f"{model.fit_time_:.1f} s"


def _load_model_and_data(args):
    from .data import load_dataset
    from .models import load_model

    model = load_model(args.model)
    data = load_dataset(args.data, degrees=args.degrees)
    model.check_compatible(data)
    return model, data


def _cmd_evaluate(args) -> None:
    from .evaluation import evaluate, oracle_robot
    from .io.atomic import atomic_write
    from .io.meta import dumps_json
    from .report import format_scores

    if args.json:
        _check_output(args.json, (".json",), "scores", args.model, args.data)
    if args.plot:
        _check_output(args.plot, (".png",), "figures", args.model, args.data, args.json)
    robot = _robot(args.robot) if args.robot else None
    model, data = _load_model_and_data(args)
    reason = ""
    if robot is None:
        robot, reason = oracle_robot(data.meta, base_dir=Path(args.data).parent)
    controller = None
    if args.controller and args.closed_loop:
        if robot is None:
            raise SettingsError("--controller builds the controller from the robot's model; fix: pass --robot")
        from .control import controller_from_name

        controller = controller_from_name(args.controller, robot)
    scores = evaluate(model, data, robot=robot, oracle_reason=reason, free_run=not args.no_free_run,
                      closed_loop=args.closed_loop, computed_torque=args.computed_torque,
                      controller=controller, keep_series=bool(args.plot))
    print(format_scores(scores))
    if args.plot:
        from .report import plot_evaluation

        plot_evaluation(model, data, scores, args.plot, robot=robot,
                        title=f"{model.kind} on {Path(args.data).name[:60]}")
    scores.pop("series", None)
    if args.json:
        text = dumps_json(scores, indent=2)
        atomic_write(args.json, lambda f: f.write(text), text=True)


def _cmd_predict(args) -> None:
    import numpy as np

    from .io.atomic import atomic_write

    _check_output(args.out, (".csv",), "predictions", args.model, args.data)
    model, data = _load_model_and_data(args)
    with np.errstate(all="ignore"):
        q_next = model.predict(data)
    header = "index," + ",".join(f"q{j + 1}" for j in range(data.n))
    table = np.column_stack([np.arange(2, data.N), q_next])

    def write(f) -> None:
        f.write(header + "\n")
        np.savetxt(f, table, fmt=["%d"] + ["%.17g"] * data.n, delimiter=",")

    atomic_write(args.out, write, text=True)
    print(f"wrote {args.out}: {data.N - 2} one-step predictions (samples 2..{data.N - 1}), rad")


def _cmd_reproduce(args) -> None:
    from .parallel import cli_n_jobs
    from .reproduce import ReproductionSettings, reproduce

    from .beyond import BeyondSettings

    beyond = None if args.no_beyond else BeyondSettings(seeds=args.beyond_seeds, epochs=args.epochs)
    settings = ReproductionSettings(seeds=args.seeds, epochs=args.epochs, controller=args.controller, beyond=beyond)
    outcome = reproduce(settings, args.out, n_jobs=cli_n_jobs())
    print(outcome["table"])
    print(f"wrote {args.out}/results.json, {args.out}/report.md and figures")


COMMANDS = {
    "simulate": _cmd_simulate,
    "excite": _cmd_excite,
    "train": _cmd_train,
    "evaluate": _cmd_evaluate,
    "predict": _cmd_predict,
    "reproduce": _cmd_reproduce,
}
