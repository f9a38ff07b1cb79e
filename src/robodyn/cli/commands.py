"""The verbs of the ``robodyn`` command: its parser and one function per verb.

Each verb checks its options, and every output name with them, before it reads any data or
starts any work; then it calls the Python API. :mod:`robodyn.cli` runs them.
"""

from __future__ import annotations

import argparse
import math

from .. import defaults
from .._version import __version__
from ..errors import SettingsError
from .common import check_output, robot_from_spec
from .data import add_log_options, add_split_options, is_bag, load_training_data
from .effort import add_effort_options
from .evaluate import add_evaluate_parser, cmd_evaluate
from .hybrid import hybrid_from_args
from .motion import cmd_excite, cmd_simulate
from .parser import DESCRIPTION, Parser
from .predict import add_predict_parser, cmd_predict
from .recipe import apply_log_recipe, recipe_note
from .robot import add_robot_options
from .sweep import add_sweep_parser, cmd_sweep
from .warning_lines import say

__all__ = ["COMMANDS", "build_parser"]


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
MODEL_CHOICES = ("niim", "iim", "rigid-body", "pd-niim", "pd-iim", "lagrangian", "hybrid")
#: Upper bounds of options that size the work (each refused above with a message naming it)
MAX_EPOCHS = 10**7
MAX_SEEDS = 1000
MAX_HIDDEN = 1000


def _widths(widths: tuple[int, ...]) -> str:
    return " ".join(str(w) for w in widths)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="robodyn", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"robodyn {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    robot_help = "the robot: puma560, planar2 or the path of a URDF file (.urdf; default puma560)"
    sim = sub.add_parser("simulate", help="simulate a robot along a reference trajectory; write a dataset")
    reference = sim.add_mutually_exclusive_group(required=True)
    reference.add_argument("--preset", choices=["paper-test", "paper-train"], help="the paper's Table 1 trajectories")
    reference.add_argument("--trajectory", help="a Fourier excitation written by 'robodyn excite' (.json)")
    sim.add_argument("--duration", type=_positive_float, default=None,
                     help="simulated time, s (default: 10 s for a preset, one period for --trajectory)")
    sim.add_argument("--robot", default="puma560", help=robot_help)
    add_robot_options(sim)
    sim.add_argument("--controller", default="smc-sign", choices=["smc-sign", "smc-sat", "computed-torque"],
                     help="smc-sign: classic chattering sliding mode (default); smc-sat: boundary layer")
    sim.add_argument("--seed", type=_integer(0, 2**32 - 1), default=0, help="seed of the measurement noise (default 0)")
    sim.add_argument("--noise-deg", type=_nonnegative_float, default=0.0,
                     help="std of Gaussian noise on recorded q, degrees (default 0)")
    sim.add_argument("--quantum-deg", type=_nonnegative_float, default=0.0,
                     help="encoder resolution of recorded q, degrees (default 0: off)")
    sim.add_argument("--friction", action="store_true", help="switch the plant's joint friction on")
    sim.add_argument("--out", required=True, help="dataset file, .npz or .csv")
    sim.add_argument("--plot", help="figure of trajectories and torques, .png")

    ex = sub.add_parser("excite", help="optimise a periodic Fourier excitation for identification; write TRAJ.json")
    ex.add_argument("--robot", default="puma560", help=robot_help)
    add_robot_options(ex)
    ex.add_argument("--harmonics", type=_integer(1, 50), default=None,
                    help="count of harmonics L per joint (default 5; 3 with --episodes)")
    ex.add_argument("--period", type=_positive_float, default=None,
                    help="period of the excitation, s (default 10; 2 with --episodes)")
    ex.add_argument("--episodes", type=_integer(1, 10_000), default=1,
                    help="count of episodes: 1 (default) one optimised excitation; K > 1: K short random excitations across the "
                         "box, one episode each (data for the neural kinds)")
    ex.add_argument("--intensity-min", type=_positive_float, default=None,
                    help="with --episodes: the least share of the speed and acceleration limits an episode uses "
                         "(each draws one in [this, 1]; default 0.15)")
    ex.add_argument("--seed", type=_integer(0, 2**32 - 1), default=0, help="seed of the random starts (default 0)")
    ex.add_argument("--starts", type=_integer(1, 1000), default=None,
                    help="optimiser starts; they decide the result with --seed (default 8; not with --episodes)")
    ex.add_argument("--time-budget", type=_positive_float, default=None,
                    help="wall time limit of the optimiser, s (default: none). A limit makes the result depend "
                         "on the machine's speed and load (how many starts finish); not with --episodes")
    ex.add_argument("--qd-max", type=_positive_float, default=2.0, help="joint speed limit, rad/s (default 2)")
    ex.add_argument("--qdd-max", type=_positive_float, default=10.0,
                    help="joint acceleration limit, rad/s^2 (default 10)")
    ex.add_argument("--q-min-deg", type=float, nargs="+", help="position box, lower ends, degrees (one per joint)")
    ex.add_argument("--q-max-deg", type=float, nargs="+", help="position box, upper ends, degrees (one per joint)")
    ex.add_argument("--out", required=True, help="trajectory file, .json")

    train = sub.add_parser("train", help="train a model on a dataset or a log; write a model file")
    train.add_argument("--model", required=True, choices=list(MODEL_CHOICES),
                       help="niim, iim: the paper's networks; rigid-body: least squares on the robot's "
                            "kinematics (needs --robot); pd-niim, pd-iim: the paper's forms with a positive "
                            "definite inertia; lagrangian: M positive definite, Coriolis from M, gravity "
                            "from a potential (the neural kind that identifies a robot without its URDF); hybrid: "
                            "rigid-body plus a bounded residual network on its torque (needs --robot)")
    train.add_argument("--data", required=True, help="training data: a dataset (.npz, .csv) or a log "
                                                     "(.csv with --columns, .parquet, a ROS 2 bag)")
    train.add_argument("--val", help="validation data for early stopping (same kinds as --data)")
    add_split_options(train)
    train.add_argument("--epochs", type=_integer(1, MAX_EPOCHS), default=None,
                       help=f"Levenberg-Marquardt epoch limit (default {defaults.PAPER_EPOCHS}, the paper's, "
                            f"for niim/iim; {defaults.STRUCTURED_EPOCHS} for the physically structured kinds)")
    train.add_argument("--seed", type=_integer(0, 2**32 - 1), default=None,
                       help=f"seed of the networks' initial weights (default {defaults.SEED})")
    train.add_argument("--hidden", type=_integer(1, MAX_HIDDEN), nargs="+", default=None,
                       help=f"hidden layer widths of each sub-network (default {_widths(defaults.PAPER_HIDDEN)} for "
                            "niim/iim); of the inertia's factor L(q) for pd-niim, pd-iim, lagrangian (default "
                            f"{_widths(defaults.STRUCTURED_HIDDEN)})")
    train.add_argument("--hidden-bias", type=_integer(1, MAX_HIDDEN), nargs="+", default=None,
                       help="pd-niim, pd-iim: widths (count of neurons) of the h (p) network; lagrangian: of the potential "
                            f"V(q) whose gradient is gravity (default {_widths(defaults.STRUCTURED_HIDDEN_BIAS)})")
    train.add_argument("--stride", type=_integer(1, 1000), default=None,
                       help=f"pd-niim, pd-iim, lagrangian: fit every STRIDE-th sample, a count (default {defaults.STRIDE})")
    train.add_argument("--friction-law", choices=["none", "viscous", "coulomb", "viscous+coulomb"],
                       default=None, help=f"lagrangian: the joint friction terms (default {defaults.LAGRANGIAN_FRICTION_LAW})")
    train.add_argument("--target", choices=["torque", "acceleration"], default=None,
                       help="lagrangian: fit the inverse dynamics (torque) or the forward dynamics "
                            f"(acceleration, through M^-1; default {defaults.LAGRANGIAN_TARGET})")
    train.add_argument("--robot", help="rigid-body, hybrid (required there, no default): the robot whose kinematics "
                                       "the model uses: puma560, planar2 or the path of a URDF file (.urdf)")
    train.add_argument("--residual-inputs", choices=["joint", "velocity", "state"], default=None,
                       help="hybrid: what the residual network sees: joint (default: one network per joint on its "
                            "own qd), velocity (every qd), state (sin q, cos q, qd)")
    add_robot_options(train)
    train.add_argument("--weighting", choices=["ols", "wls"], default=None,
                       help="rigid-body: ordinary or weighted (per-joint noise) least squares "
                            f"(default {defaults.LOG_RECIPE['weighting']} for a measured log, "
                            f"{defaults.RIGID_BODY_WEIGHTING} for robodyn's own datasets)")
    train.add_argument("--no-friction", action="store_true", help="rigid-body: no viscous and Coulomb columns")
    consistent = train.add_mutually_exclusive_group()
    consistent.add_argument("--consistent", dest="consistent", action="store_const", const=True, default=None,
                            help="rigid-body: physically consistent identification (every body's pseudo-inertia "
                                 "positive definite, armature and friction >= 0, a prior toward the robot's own "
                                 "parameters; M(q) positive definite); the default with a URDF --robot")
    consistent.add_argument("--no-consistent", dest="consistent", action="store_const", const=False,
                            help="rigid-body: plain least squares on the base parameters (the default for a "
                                 "built-in robot)")
    train.add_argument("--prior-weight", type=_nonnegative_float, default=None, metavar="RHO",
                       help="rigid-body, consistent: the prior's weight relative to the data's (default: chosen on "
                            "the last 20%% of each episode)")

    add_effort_options(train)
    train.add_argument("--coulomb-column", choices=["sign", "window", "smooth"], default=None,
                       help="rigid-body: Coulomb friction as sign(qd(k)), its mean over the samples' "
                            "window (better where the velocity reverses inside a sampling period) or "
                            "tanh(qd/0.01 rad/s) (none for a joint at rest; default "
                            f"{defaults.LOG_RECIPE['coulomb_column']} for a measured log, "
                            f"{defaults.RIGID_BODY_COULOMB_COLUMN} for robodyn's own datasets)")
    train.add_argument("--acceleration", choices=["position", "velocity"], default=None,
                       help="rigid-body, hybrid: the acceleration gamma(k) from the (filtered) positions, the "
                            "discrete model's own (default), or from the measured velocity (a qd column) where "
                            "the log has one, differenced once instead of q twice")
    train.add_argument("--filter", default=None, metavar="FILTER",
                       help="rigid-body, hybrid, pd-niim, pd-iim, lagrangian: zero-phase low-pass filter of q and tau "
                            "before the differences: none, butterworth[:CUTOFF_HZ], savgol[:CUTOFF_HZ] (default cut-off "
                            "min(10 Hz, 0.4 x Nyquist)); default for rigid-body and hybrid butterworth on a measured "
                            "log (the real-log recipe), else none; recorded in the model file")
    train.add_argument("--discretisation", choices=["paper", "zoh"], default=None,
                       help=defaults.discretisation_help())
    add_log_options(train)
    train.add_argument("--out", required=True, help="model file, .npz")

    add_evaluate_parser(sub)
    add_predict_parser(sub)

    exp = sub.add_parser("export", help="write a rigid-body model's physically consistent parameters as a URDF")
    exp.add_argument("--model", required=True, help="a rigid-body model file, .npz")
    exp.add_argument("--urdf", help="the URDF to copy, with the kinematics of the model's robot (default: the "
                                    "model's own URDF, or the built-in robot's)")
    exp.add_argument("--out", required=True, help="the URDF to write, .urdf (never the input)")

    rep = sub.add_parser("reproduce", help="the whole paper: simulate, train, evaluate, report")
    rep.add_argument("--out", default="results", help="output directory (default ./results)")
    rep.add_argument("--seeds", type=_integer(1, MAX_SEEDS), default=5, help="count of training seeds per model (default 5)")
    rep.add_argument("--epochs", type=_integer(1, MAX_EPOCHS), default=1000,
                     help="Levenberg-Marquardt epoch limit of every network, a count (default 1000, the paper's)")
    rep.add_argument("--controller", default="smc-sign", choices=["smc-sign", "smc-sat"],
                     help="the controller of the simulated robot: smc-sign, the classic chattering sliding mode "
                          "(default), or smc-sat, its boundary-layer form")
    rep.add_argument("--no-beyond", action="store_true",
                     help="only the paper (skip the second part: excitation, rigid-body model, every protocol)")
    rep.add_argument("--beyond-seeds", type=_integer(1, MAX_SEEDS), default=None,
                     help="count of training seeds of the networks in the second part (default 3)")
    rep.add_argument("--scheduler", metavar="ADDRESS", default=None,
                     help="a Dask scheduler (tcp://host:8786; needs robodyn[cluster]): the simulations, fits and "
                          "figures run on its workers, with the same results; they write into --out, which must be "
                          "on a filesystem they share (default: this machine's processes)")
    add_sweep_parser(sub)
    return parser


# ------------------------------------------------------------------------------ verbs
# simulate and excite: robodyn.cli.motion; sweep: robodyn.cli.sweep; output checks and --robot: robodyn.cli.common.


#: Options of ``train`` that only some kinds take: option -> kinds
_KIND_OPTIONS = {
    "hidden_bias": ("pd-niim", "pd-iim", "lagrangian"), "stride": ("pd-niim", "pd-iim", "lagrangian"),
    "friction_law": ("lagrangian",), "target": ("lagrangian",), "robot": ("rigid-body", "hybrid"),
    "coulomb_column": ("rigid-body", "hybrid"), "acceleration": ("rigid-body", "hybrid"), "filter": ("rigid-body", "pd-niim", "pd-iim", "lagrangian", "hybrid"),
    "lock": ("rigid-body", "hybrid"), "armature": ("rigid-body", "hybrid"), "viscous": ("rigid-body", "hybrid"),
    "coulomb": ("rigid-body", "hybrid"), "residual_inputs": ("hybrid",),
    "consistent": ("rigid-body",), "prior_weight": ("rigid-body",), "offset": ("rigid-body",),
    "effort_scale": ("rigid-body",), "effort_gain": ("rigid-body",),
}


def _make_model(args):
    """The estimator ``train`` fits, from the options (each checked against the kind)."""
    from ..models import model_class  # deferred: numpy, kept out of the CLI's start
    from ..parallel import cli_n_jobs  # deferred: numpy, kept out of the CLI's start

    for option, kinds in _KIND_OPTIONS.items():
        if getattr(args, option) is not None and args.model not in kinds:
            flag = "--" + option.replace("_", "-")
            raise SettingsError(f"{flag} applies to {', '.join(kinds)}, not to {args.model}; fix: drop {flag}")
    cls = model_class("rigid-body" if args.model == "hybrid" else args.model)
    extra = {}
    if args.filter is not None:
        from ..signals.filtering import FilterSettings  # deferred: numpy, kept out of the CLI's start

        extra["filter"] = FilterSettings.parse(args.filter)
    if args.joints is not None and args.model not in ("rigid-body", "hybrid") and not is_bag(args.data) \
            and "{name}" not in str(args.columns):
        raise SettingsError("--joints selects the joints of a URDF (rigid-body, hybrid), of a ROS 2 bag or of a "
                            "{name} column mapping, and --data is none of them; fix: drop --joints")
    if args.model in ("rigid-body", "hybrid"):
        networks = [flag for flag, value in (("--hidden", args.hidden), ("--epochs", args.epochs),
                                             ("--seed", args.seed)) if value is not None]
        if networks and args.model == "rigid-body":
            raise SettingsError(f"{', '.join(networks)} set the networks' training; a least-squares fit has no "
                                "weights, epochs or seed; fix: drop them")
        if not args.robot:
            raise SettingsError(f"a {args.model} model needs the robot's kinematics; fix: pass --robot "
                                "(puma560, planar2 or the path of a URDF file)")
        if args.no_friction and args.coulomb_column is not None:
            raise SettingsError("--coulomb-column shapes the Coulomb friction column, and --no-friction removes it; "
                                "fix: drop one of them")
        # an option not given is left out: the kind's own default applies (robodyn.defaults); validation
        # data are scored (train prints the torque error on them), a least-squares fit has no early stopping
        given = {name: getattr(args, name) for name in ("weighting", "discretisation", "coulomb_column",
                                                        "consistent", "prior_weight", "offset", "effort_scale",
                                                        "effort_gain", "acceleration")
                 if getattr(args, name) is not None}

        given, extra = apply_log_recipe(args, given, extra)  # a measured log: the real-log recipe
        rigid = cls(robot=robot_from_spec(args), viscous=not args.no_friction, coulomb=not args.no_friction,
                    **given, **extra)
        if args.model == "hybrid":
            return hybrid_from_args(args, rigid)
        return rigid
    if args.weighting is not None or args.no_friction:
        raise SettingsError("--weighting and --no-friction apply to rigid-body; fix: drop them")
    options = {"epochs": args.epochs, **extra}
    if args.seed is not None:
        options["seed"] = args.seed
    if args.model in ("niim", "iim"):
        options["n_jobs"] = cli_n_jobs()
    if args.hidden:
        options["hidden"] = tuple(args.hidden)
    if args.hidden_bias:
        options["hidden_potential" if args.model == "lagrangian" else "hidden_bias"] = tuple(args.hidden_bias)
    for name in ("stride", "friction_law", "target", "discretisation"):
        if getattr(args, name) is not None:
            options[name] = getattr(args, name)
    return cls(**options)


def _cmd_train(args) -> None:
    check_output(args.out, (".npz",), "model files", args.data, args.val)
    from ..models.urdf_names import save_with_urdf, urdf_outside  # deferred: numpy, kept out of the CLI's start

    model = _make_model(args)
    model._validate_params()
    copies = urdf_outside(model.stored_params(), args.out)  # refused before the work, not after
    from .output import effort_scale_warnings, training_error_lines  # deferred: numpy, kept out of the CLI's start

    data, validation = load_training_data(args)
    if args.model in ("rigid-body", "hybrid"):  # --robot must be the robot the data record (n, joint names)
        from ..robot_match import check_robot_data  # deferred: numpy, kept out of the CLI's start
        for line in check_robot_data(robot_from_spec(args), data.meta, spec=args.robot, data_path=args.data,
                                     drive=False):
            say(line)
    # a least-squares fit has no early stopping: its validation data are scored only
    model.fit(data) if validation is None or args.model == "rigid-body" else model.fit(data, validation=validation)
    # judged before the file is written: a failure here leaves no model file behind
    advice = _training_warnings(model, data if validation is None else validation,
                                "validation" if validation is not None else "training")
    advice += effort_scale_warnings(getattr(model, "robot_", None), data, model)
    errors = training_error_lines(model, data, validation)
    save_with_urdf(model, args.out, copies)
    for source, target, _ in copies:
        print(f"copied {source} to {target}: the model file names its URDF beside it")
    print(f"wrote {args.out}: {model.kind}, {_training_summary(model)}")
    if args.model in ("rigid-body", "hybrid"):  # what the real-log recipe chose, once the fit stands

        recipe_note(args)
    for line in errors:
        print(line)
    for line in advice:
        say(line)


def _training_warnings(model, data, which: str) -> list[str]:
    """What a person should know before using the model, judged on ``data`` (one step and
    torque only: the quick protocols), as warning lines."""
    from ..evaluation import advice, evaluate  # deferred: numpy, kept out of the CLI's start

    scores = evaluate(model, data, free_run=False, inertia=False, robot=None, oracle_reason="not needed")
    lines = advice(scores)
    # what the model itself warned of while predicting (evaluate keeps it in its warnings)
    lines += [w for w in scores.get("model_warnings", []) if w not in lines]
    return [f"on the {which} data, {line}" for line in lines]


def _training_summary(model) -> str:
    if hasattr(model, "network_"):
        return (f"{model.network_.n_params} weights per joint, {model.fit_time_:.1f} s; "
                f"stop: {', '.join(map(str, model.stop_reason_))}")
    if hasattr(model, "rigid_body_"):
        return (f"rigid-body part {len(model.rigid_body_.base_parameters_)} base parameters, residual "
                f"{model.weights_.size} weights, {model.n_iter_} epochs, {model.fit_time_:.1f} s in all; "
                f"validation loss {model.val_loss_:.3g} (rigid-body alone {model.val_loss_rigid_body_:.3g})")
    if hasattr(model, "layout_"):
        return (f"{model.layout_.n_params} weights, {model.n_episodes_} episodes, {model.n_samples_} samples "
                f"fitted, {model.n_iter_} epochs in {model.fit_time_:.1f} s; stop: {model.stop_reason_}")
    if hasattr(model, "base_parameters_"):
        summary = getattr(model, "consistent_", None)
        how = ("least squares" if summary is None else
               f"physically consistent (prior {summary['prior']}, weight {summary['rho']:.0e})")
        return (f"{len(model.base_parameters_)} base parameters, {how}, condition number of the regressor "
                f"{getattr(model, 'condition_number_', float('nan')):.3g}, {model.fit_time_:.2f} s")
    return f"{model.fit_time_:.1f} s"


def _cmd_export(args) -> None:
    from ..export import export_urdf  # deferred: numpy, kept out of the CLI's start
    from ..models import load_model  # deferred: numpy, kept out of the CLI's start

    check_output(args.out, (".urdf",), "robot descriptions", args.model, args.urdf)
    report = export_urdf(load_model(args.model), args.urdf, args.out)
    print(report.summary())


def _cmd_reproduce(args) -> None:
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
    "train": _cmd_train,
    "evaluate": cmd_evaluate,
    "predict": cmd_predict,
    "export": _cmd_export,
    "reproduce": _cmd_reproduce, "sweep": cmd_sweep,
}
