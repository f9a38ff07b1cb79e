"""The verbs of the ``robodyn`` command: :func:`build_parser` assembles each verb's parser
(``add_*_parser``, one module per verb) and :data:`COMMANDS` maps a verb to its function.

Each verb checks its options, and every output name with them, before it reads any data or
starts any work; then it calls the Python API. :mod:`robodyn.cli` runs them. Here: export
and reproduce, the two verbs of a few lines.
"""

from __future__ import annotations

import argparse

from .._version import __version__
from ..errors import SettingsError
from .common import check_output
from .evaluate import add_evaluate_parser, cmd_evaluate
from .motion import add_excite_parser, add_simulate_parser, cmd_excite, cmd_simulate
from .parser import DESCRIPTION, Parser
from .predict import add_predict_parser, cmd_predict
from .sweep import add_sweep_parser, cmd_sweep
from .train import add_train_parser, cmd_train
from .values import MAX_EPOCHS, MAX_SEEDS, integer

__all__ = ["COMMANDS", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    """The ``robodyn`` parser: one sub-parser per verb, in the order ``--help`` lists them."""
    parser = Parser(prog="robodyn", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"robodyn {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    add_simulate_parser(sub)
    add_excite_parser(sub)
    add_train_parser(sub)
    add_evaluate_parser(sub)
    add_predict_parser(sub)
    add_export_parser(sub)
    add_reproduce_parser(sub)
    add_sweep_parser(sub)
    return parser


def add_export_parser(sub) -> argparse.ArgumentParser:
    """The ``export`` verb and its options."""
    exp = sub.add_parser("export", help="write a rigid-body model's physically consistent parameters as a URDF")
    exp.add_argument("--model", required=True, help="a rigid-body model file, .npz")
    exp.add_argument("--urdf", help="the URDF to copy, with the kinematics of the model's robot (default: the "
                                    "model's own URDF, or the built-in robot's)")
    exp.add_argument("--out", required=True, help="the URDF to write, .urdf (never the input)")
    return exp


def add_reproduce_parser(sub) -> argparse.ArgumentParser:
    """The ``reproduce`` verb and its options."""
    rep = sub.add_parser("reproduce", help="the whole paper: simulate, train, evaluate, report")
    rep.add_argument("--out", default="results", help="output directory (default ./results)")
    rep.add_argument("--seeds", type=integer(1, MAX_SEEDS), default=5, help="count of training seeds per model (default 5)")
    rep.add_argument("--epochs", type=integer(1, MAX_EPOCHS), default=1000,
                     help="Levenberg-Marquardt epoch limit of every network, a count (default 1000, the paper's)")
    rep.add_argument("--controller", default="smc-sign", choices=["smc-sign", "smc-sat"],
                     help="the controller of the simulated robot: smc-sign, the classic chattering sliding mode "
                          "(default), or smc-sat, its boundary-layer form")
    rep.add_argument("--no-beyond", action="store_true",
                     help="only the paper (skip the second part: excitation, rigid-body model, every protocol)")
    rep.add_argument("--beyond-seeds", type=integer(1, MAX_SEEDS), default=None,
                     help="count of training seeds of the networks in the second part (default 3)")
    rep.add_argument("--scheduler", metavar="ADDRESS", default=None,
                     help="a Dask scheduler (tcp://host:8786; needs robodyn[cluster]): the simulations, fits and "
                          "figures run on its workers, with the same results; they write into --out, which must be "
                          "on a filesystem they share (default: this machine's processes)")
    return rep


def cmd_export(args) -> None:
    """Write the rigid-body model's physically consistent parameters into a copy of its URDF."""
    from ..export import export_urdf  # deferred: numpy, kept out of the CLI's start
    from ..models import load_model  # deferred: numpy, kept out of the CLI's start

    check_output(args.out, (".urdf",), "robot descriptions", args.model, args.urdf)
    report = export_urdf(load_model(args.model), args.urdf, args.out)
    print(report.summary())


def cmd_reproduce(args) -> None:
    """The paper's whole run into ``--out`` (minutes: see the README)."""
    from ..parallel import cli_n_jobs, on_scheduler  # deferred: numpy, kept out of the CLI's start
    from ..reproduction.beyond import BeyondSettings  # deferred: numpy, kept out of the CLI's start
    from ..reproduction.reproduce import ReproductionSettings, reproduce  # deferred: numpy, kept out of the CLI's start

    if args.no_beyond and args.beyond_seeds is not None:
        raise SettingsError("--beyond-seeds sets the second part, and --no-beyond skips it; fix: drop one of them")
    seeds = {} if args.beyond_seeds is None else {"seeds": args.beyond_seeds}
    beyond = None if args.no_beyond else BeyondSettings(epochs=args.epochs, **seeds)
    settings = ReproductionSettings(seeds=args.seeds, epochs=args.epochs, controller=args.controller, beyond=beyond)
    with on_scheduler(args.scheduler):  # with one, every worker thread of the cluster
        outcome = reproduce(settings, args.out, n_jobs=cli_n_jobs() if args.scheduler is None else -1)
    print(outcome["table"])
    print(f"wrote {args.out}/results.json, {args.out}/report.md and figures")


COMMANDS = {
    "simulate": cmd_simulate,
    "excite": cmd_excite,
    "train": cmd_train,
    "evaluate": cmd_evaluate,
    "predict": cmd_predict,
    "export": cmd_export,
    "reproduce": cmd_reproduce, "sweep": cmd_sweep,
}
