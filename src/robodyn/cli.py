"""The ``robodyn`` command: a thin layer over the Python API.

Exit status: 0 on success, 2 on bad input or usage (one line on stderr, no traceback),
1 on an internal error. Long work shows progress bars on a terminal only.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from pathlib import Path

import numpy as np

from .errors import RobodynError, SettingsError

__all__ = ["main"]

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, like the rest of the CLI."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"robodyn: error: {message} (see '{self.prog} --help')\n")


def _positive_int(text: str) -> int:
    # Non-numbers get the same message: argparse would otherwise name this function.
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _nonnegative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a non-negative number, got {text!r}")
    return value


def _robot(name: str, **kwargs):
    from . import robots

    try:
        return robots.get(name, **kwargs)
    except TypeError as exc:  # e.g. 'urdf' needs a path, which no option here passes
        raise SettingsError(f"robot {name!r} cannot be built from the command line ({exc}); "
                         "use the Python API (robodyn.robots.get) for it") from None


def _build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .control import CONTROLLERS
    from .paper import PRESETS

    parser = _Parser(prog="robodyn", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"robodyn {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="simulate a robot along a preset trajectory; write a dataset")
    sim.add_argument("--preset", required=True, choices=sorted(PRESETS))
    sim.add_argument("--robot", default="puma560", help="robot name (default puma560)")
    sim.add_argument("--controller", default="smc-sign", choices=list(CONTROLLERS),
                     help="smc-sign: classic chattering sliding mode (default); smc-sat: boundary layer")
    sim.add_argument("--seed", type=int, default=0, help="seed of the measurement noise")
    sim.add_argument("--noise-deg", type=_nonnegative_float, default=0.0,
                     help="std of Gaussian noise on recorded q, degrees (default 0)")
    sim.add_argument("--quantum-deg", type=_nonnegative_float, default=0.0,
                     help="encoder resolution of recorded q, degrees (default 0: off)")
    sim.add_argument("--friction", action="store_true", help="switch the plant's joint friction on")
    sim.add_argument("--out", required=True, help="dataset file, .npz or .csv")
    sim.add_argument("--plot", help="figure of trajectories and torques, .png")

    train = sub.add_parser("train", help="train NIIM or IIM on a dataset; write a model file")
    train.add_argument("--model", required=True, choices=["niim", "iim"])
    train.add_argument("--data", required=True, help="training dataset, .npz or .csv")
    train.add_argument("--val", help="validation dataset for early stopping")
    train.add_argument("--epochs", type=_positive_int, default=1000)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--hidden", type=_positive_int, nargs="+", default=[2],
                       help="hidden layer widths of each sub-network (default: 2)")
    train.add_argument("--degrees", action="store_true", help="CSV q columns are in degrees")
    train.add_argument("--out", required=True, help="model file, .npz")

    ev = sub.add_parser("evaluate", help="one-step Qav/Qmax of a model on a dataset, with floors")
    ev.add_argument("--model", required=True)
    ev.add_argument("--data", required=True)
    ev.add_argument("--degrees", action="store_true", help="CSV q columns are in degrees")
    ev.add_argument("--json", help="write the scores as JSON here")

    pr = sub.add_parser("predict", help="one-step predictions of a model; write a CSV")
    pr.add_argument("--model", required=True)
    pr.add_argument("--data", required=True)
    pr.add_argument("--degrees", action="store_true", help="CSV q columns are in degrees")
    pr.add_argument("--out", required=True, help="predictions, .csv: index,q1..qn (rad)")

    rep = sub.add_parser("reproduce", help="the whole paper: simulate, train, evaluate, report")
    rep.add_argument("--out", default="results", help="output directory (default ./results)")
    rep.add_argument("--seeds", type=_positive_int, default=5, help="training seeds per model (default 5)")
    rep.add_argument("--epochs", type=_positive_int, default=1000)
    rep.add_argument("--controller", default="smc-sign", choices=["smc-sign", "smc-sat"])
    return parser


def _cmd_simulate(args) -> None:
    from .control import controller_from_name
    from .data import check_output_path
    from .paper import DURATION, TP, preset_trajectory
    from .simulation import Measurement, simulate

    check_output_path(args.out)
    if args.plot:
        _check_png(args.plot)
    robot = _robot(args.robot, friction=True) if args.friction else _robot(args.robot)
    trajectory = preset_trajectory(args.preset)
    if trajectory.n != robot.n:
        raise SettingsError(f"preset {args.preset!r} is for a {trajectory.n}-joint robot; "
                         f"robot {args.robot!r} has {robot.n} joints")
    # The controller's model is the plant's, friction included: without its friction the
    # PUMA's Coulomb torques (~25 N·m at joint 1) stall it far from the reference.
    controller = controller_from_name(args.controller, robot)
    measurement = None
    if args.noise_deg or args.quantum_deg:
        measurement = Measurement(noise_std=np.deg2rad(args.noise_deg), quantum=np.deg2rad(args.quantum_deg),
                                  seed=args.seed)
    dataset = simulate(robot, trajectory, controller, Tp=TP, T=DURATION, measurement=measurement,
                       meta={"preset": args.preset, "controller_name": args.controller, "seed": args.seed})
    dataset.save(args.out)
    if args.plot:
        from .report import plot_dataset

        plot_dataset(dataset, trajectory, args.plot, title=f"{args.preset}, {args.controller}")
    print(f"wrote {args.out}: {dataset.N} samples, {dataset.n} joints, Tp = {dataset.Tp:g} s")


def _check_png(path) -> None:
    from .io.atomic import check_writable

    if Path(path).suffix.lower() != ".png":
        raise SettingsError(f"{path}: figures are written as PNG; name it with a .png extension")
    check_writable(path)


def _refuse_overwriting_inputs(out, *inputs) -> None:
    """An output that would replace one of the command's own inputs is bad usage."""
    target = Path(out).resolve()
    for source in inputs:
        if source and Path(source).resolve() == target:
            raise SettingsError(f"{out}: the output would overwrite the input {source}; choose another output path")


def _cmd_train(args) -> None:
    from .data import load_dataset
    from .io.atomic import check_writable
    from .models import IIM, NIIM

    if Path(args.out).suffix != ".npz":
        raise SettingsError(f"{args.out}: model files are .npz; name the output with a .npz extension")
    _refuse_overwriting_inputs(args.out, args.data, args.val)
    check_writable(args.out)
    data = load_dataset(args.data, degrees=args.degrees)
    validation = load_dataset(args.val, degrees=args.degrees) if args.val else None
    cls = NIIM if args.model == "niim" else IIM
    model = cls(hidden=tuple(args.hidden), epochs=args.epochs, seed=args.seed).fit(data, validation=validation)
    model.save(args.out)
    print(f"wrote {args.out}: {model.kind}, {model.network_.n_params} weights per joint, "
          f"{model.fit_time_:.1f} s; stop: {', '.join(model.stop_reason_)}")


def _load_model_and_data(args):
    from .data import load_dataset
    from .models import load_model

    model = load_model(args.model)
    data = load_dataset(args.data, degrees=args.degrees)
    model._check_compatible(data)
    return model, data


def _cmd_evaluate(args) -> None:
    from .evaluation import evaluate
    from .io.atomic import atomic_write, check_writable
    from .report import format_scores

    if args.json:
        if Path(args.json).suffix.lower() != ".json":
            raise SettingsError(f"{args.json}: scores are written as JSON; name the file with a .json extension")
        _refuse_overwriting_inputs(args.json, args.model, args.data)
        check_writable(args.json)
    model, data = _load_model_and_data(args)
    scores = evaluate(model, data)
    print(format_scores(scores))
    if args.json:
        text = json.dumps(scores, indent=2)
        atomic_write(args.json, lambda f: f.write(text), text=True)


def _cmd_predict(args) -> None:
    from .io.atomic import atomic_write, check_writable

    if Path(args.out).suffix.lower() != ".csv":
        raise SettingsError(f"{args.out}: predictions are written as CSV; name the output with a .csv extension")
    _refuse_overwriting_inputs(args.out, args.model, args.data)
    check_writable(args.out)
    model, data = _load_model_and_data(args)
    q_next = model.predict(data)
    index = np.arange(2, data.N)
    header = "index," + ",".join(f"q{j + 1}" for j in range(data.n))

    def write(f) -> None:
        f.write(header + "\n")
        for k, row in zip(index, q_next):
            f.write(f"{k}," + ",".join(f"{v:.17g}" for v in row) + "\n")

    atomic_write(args.out, write, text=True)
    print(f"wrote {args.out}: {len(index)} one-step predictions (samples 2..{data.N - 1}), rad")


def _cmd_reproduce(args) -> None:
    from .reproduce import ReproductionSettings, reproduce

    settings = ReproductionSettings(seeds=args.seeds, epochs=args.epochs, controller=args.controller)
    outcome = reproduce(settings, args.out)
    print(outcome["table"])
    print(f"wrote {args.out}/results.json, {args.out}/report.md and figures")


COMMANDS = {
    "simulate": _cmd_simulate,
    "train": _cmd_train,
    "evaluate": _cmd_evaluate,
    "predict": _cmd_predict,
    "reproduce": _cmd_reproduce,
}


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (also used as the console script)."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (2), --help and --version (0): return, as documented
        if exc.code is None:
            return EXIT_OK
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    try:
        COMMANDS[args.command](args)
    except RobodynError as exc:
        message = " ".join(str(exc).split())
        print(f"robodyn: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("robodyn: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal error: keep the trace for a bug report
        if os.environ.get("ROBODYN_DEBUG"):
            traceback.print_exc()
        print(f"robodyn: internal error: {type(exc).__name__}: {exc} "
              "(set ROBODYN_DEBUG=1 for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
