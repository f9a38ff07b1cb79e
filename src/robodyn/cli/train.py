"""``robodyn train``: fit a model of any kind on a dataset or a log and write its file, with
the torque error and what a person should know before using it.

The options that only some kinds take are refused for the others (:data:`_KIND_OPTIONS`);
an option not given leaves the kind's own default (:mod:`robodyn.defaults`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import defaults
from ..errors import SettingsError
from .common import check_output, robot_from_spec
from .data import add_log_options, add_split_options, is_bag, is_log, load_training_data
from .effort import add_effort_options
from .hybrid import hybrid_from_args
from .recipe import apply_log_recipe, recipe_note
from .robot import add_robot_options
from .values import MAX_EPOCHS, MAX_HIDDEN, add_switch, integer, nonnegative_float
from .warning_lines import say

__all__ = ["MODEL_CHOICES", "add_train_parser", "cmd_train"]

#: CLI names of the model kinds (robodyn.models.registry.CLI_NAMES, listed here so that
#: --help needs no import of the models)
MODEL_CHOICES = ("niim", "iim", "rigid-body", "pd-niim", "pd-iim", "lagrangian", "hybrid")


def _widths(widths: tuple[int, ...]) -> str:
    """Layer widths as the help text shows them: "32 32"."""
    return " ".join(str(w) for w in widths)


def add_train_parser(sub) -> argparse.ArgumentParser:
    """The ``train`` verb and its options (the rigid-body ones: :func:`_add_rigid_body_options`)."""
    train = sub.add_parser("train", help="train a model on a dataset or a log; write a model file")
    train.add_argument("--model", required=True, choices=list(MODEL_CHOICES),
                       help="niim, iim: the paper's networks; rigid-body: least squares on the robot's "
                            "kinematics (needs --robot); pd-niim, pd-iim: the paper's forms with a positive "
                            "definite inertia; lagrangian: M positive definite, Coriolis from M, gravity "
                            "from a potential (the neural kind that identifies a robot without its URDF); hybrid: "
                            "rigid-body plus a bounded residual network on its torque (needs --robot)")
    train.add_argument("--data", required=True, nargs="+", metavar="PATH",
                       help="training data: a dataset (.npz, .csv) or a log (.csv with --columns, .parquet, a ROS 2 "
                            "bag); several runs of one robot joined as episodes: --data run1.csv run2.csv")
    train.add_argument("--val", help="validation data for early stopping (same kinds as --data)")
    add_split_options(train)
    train.add_argument("--epochs", type=integer(1, MAX_EPOCHS), default=None,
                       help=f"Levenberg-Marquardt epoch limit (default {defaults.PAPER_EPOCHS}, the paper's, "
                            f"for niim/iim; {defaults.STRUCTURED_EPOCHS} for the physically structured kinds)")
    train.add_argument("--seed", type=integer(0, 2**32 - 1), default=None,
                       help=f"seed of the networks' initial weights (default {defaults.SEED})")
    train.add_argument("--hidden", type=integer(1, MAX_HIDDEN), nargs="+", default=None,
                       help=f"hidden layer widths of each sub-network (default {_widths(defaults.PAPER_HIDDEN)} for "
                            "niim/iim); of the inertia's factor L(q) for pd-niim, pd-iim, lagrangian (default "
                            f"{_widths(defaults.STRUCTURED_HIDDEN)})")
    train.add_argument("--hidden-bias", type=integer(1, MAX_HIDDEN), nargs="+", default=None,
                       help="pd-niim, pd-iim: widths (count of neurons) of the h (p) network; lagrangian: of the potential "
                            f"V(q) whose gradient is gravity (default {_widths(defaults.STRUCTURED_HIDDEN_BIAS)})")
    train.add_argument("--stride", type=integer(1, 1000), default=None,
                       help=f"pd-niim, pd-iim, lagrangian: fit every STRIDE-th sample, a count (default {defaults.STRIDE})")
    train.add_argument("--friction-law", choices=["none", "viscous", "coulomb", "viscous+coulomb"],
                       default=None, help=f"lagrangian: the joint friction terms (default {defaults.LAGRANGIAN_FRICTION_LAW})")
    train.add_argument("--target", choices=["torque", "acceleration"], default=None,
                       help="lagrangian: fit the inverse dynamics (torque) or the forward dynamics "
                            f"(acceleration, through M^-1; default {defaults.LAGRANGIAN_TARGET})")
    _add_rigid_body_options(train)
    add_log_options(train)
    train.add_argument("--out", required=True, help="model file, .npz")
    return train


def _add_rigid_body_options(train: argparse.ArgumentParser) -> None:
    """The options of the kinds built on the robot's kinematics (rigid-body, hybrid) and the
    signal options (effort scale, Coulomb column, acceleration, filter, discretisation)."""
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
    add_switch(train, "consistent",
               "rigid-body: physically consistent identification (every body's pseudo-inertia positive definite, "
               "armature and friction >= 0, a prior toward the robot's own parameters; M(q) positive definite); "
               "the default with a URDF --robot",
               "rigid-body: plain least squares on the base parameters (the default for a built-in robot)")
    train.add_argument("--prior-weight", type=nonnegative_float, default=None, metavar="RHO",
                       help="rigid-body, consistent: the prior's weight relative to the data's (default: chosen on "
                            "the last 20%% of each episode)")

    add_effort_options(train)
    train.add_argument("--coulomb-column", choices=["sign", "window", "smooth"], default=None,
                       help="rigid-body: Coulomb friction as sign(qd(k)), its mean over the samples' "
                            "window (better where the velocity reverses inside a sampling period) or "
                            "tanh(qd/0.01 rad/s) (none for a joint at rest; default "
                            f"{defaults.LOG_RECIPE['coulomb_column']} for a measured log, "
                            f"{defaults.RIGID_BODY_COULOMB_COLUMN} for robodyn's own datasets)")
    train.add_argument("--asymmetric-coulomb", dest="coulomb_offset", action="store_const", const=True, default=None,
                       help="rigid-body, hybrid: Coulomb friction that differs with the direction (fc+ for qd > 0, "
                            "fc- below): a column |c(qd)| beside the Coulomb column c(qd), per joint; with --offset "
                            "(the default for a measured log) the offset already gives fc+ != fc- and the two "
                            "columns are one base parameter")
    train.add_argument("--acceleration", choices=["position", "velocity", "auto"], default=None,
                       help="rigid-body, hybrid: the acceleration gamma(k) from the (filtered) positions, the "
                            "discrete model's own (the default for robodyn's own datasets), from the measured "
                            "velocity (a qd column) where the log has one, differenced once instead of q twice, "
                            "or auto (rigid-body: whichever of the two predicts the last 20 %% of each episode "
                            "better, fitted on the rest; the default for a measured log)")
    train.add_argument("--velocity", choices=["measured", "positions", "auto"], default=None,
                       help="rigid-body: q-dot from the log's velocity column where it has one (measured; the "
                            "default for robodyn's own datasets), from the positions' derivative (positions), or "
                            "auto: the measured one only where it is the positions' derivative within 5 %% (a "
                            "velocity that lags the positions does not fit the model; the default for a measured log)")
    add_switch(train, "stick-slip",
               "rigid-body: one-step predictions with the Coulomb friction implicit in the step, so that a joint "
               "the identified friction can hold stays put (the default for a measured log); the fit is the same",
               "rigid-body: one-step predictions with the Coulomb law at the present velocity (the default for "
               "robodyn's own datasets)")
    train.add_argument("--filter", default=None, metavar="FILTER",
                       help="rigid-body, hybrid, pd-niim, pd-iim, lagrangian: zero-phase low-pass filter of q and tau "
                            "before the differences: none, butterworth[:CUTOFF_HZ], savgol[:CUTOFF_HZ] (default cut-off "
                            "min(10 Hz, 0.4 x Nyquist)); default for rigid-body and hybrid butterworth on a measured "
                            "log (the real-log recipe), else none; recorded in the model file")
    train.add_argument("--discretisation", choices=["paper", "zoh"], default=None,
                       help=defaults.discretisation_help())


#: Options of ``train`` that only some kinds take: option -> kinds
_KIND_OPTIONS = {
    "hidden_bias": ("pd-niim", "pd-iim", "lagrangian"), "stride": ("pd-niim", "pd-iim", "lagrangian"),
    "friction_law": ("lagrangian",), "target": ("lagrangian",), "robot": ("rigid-body", "hybrid"),
    "coulomb_column": ("rigid-body", "hybrid"), "acceleration": ("rigid-body", "hybrid"), "filter": ("rigid-body", "pd-niim", "pd-iim", "lagrangian", "hybrid"),
    "lock": ("rigid-body", "hybrid"), "armature": ("rigid-body", "hybrid"), "viscous": ("rigid-body", "hybrid"),
    "coulomb": ("rigid-body", "hybrid"), "residual_inputs": ("hybrid",),
    "consistent": ("rigid-body",), "prior_weight": ("rigid-body",), "offset": ("rigid-body",),
    "effort_scale": ("rigid-body",), "effort_gain": ("rigid-body",), "effort_delay": ("rigid-body",),
    "velocity": ("rigid-body",), "coulomb_offset": ("rigid-body", "hybrid"), "stick_slip": ("rigid-body",),
}


def _make_model(args):
    """The estimator ``train`` fits, from the options (each checked against the kind)."""
    _data_paths(args)
    from ..models import model_class  # deferred: numpy, kept out of the CLI's start
    from ..parallel import cli_n_jobs  # deferred: numpy, kept out of the CLI's start

    for option, kinds in _KIND_OPTIONS.items():
        if getattr(args, option) is not None and args.model not in kinds:
            flag = "--asymmetric-coulomb" if option == "coulomb_offset" else "--" + option.replace("_", "-")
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
        for flag, value in (("--coulomb-column", args.coulomb_column), ("--asymmetric-coulomb", args.coulomb_offset)):
            if args.no_friction and value is not None:
                raise SettingsError(f"{flag} shapes the Coulomb friction column, and --no-friction removes it; "
                                    "fix: drop one of them")
        # an option not given is left out: the kind's own default applies (robodyn.defaults); validation
        # data are scored (train prints the torque error on them), a least-squares fit has no early stopping
        given = {name: getattr(args, name) for name in ("weighting", "discretisation", "coulomb_column",
                                                        "consistent", "prior_weight", "offset", "effort_scale",
                                                        "effort_gain", "acceleration", "effort_delay", "velocity",
                                                        "coulomb_offset", "stick_slip")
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


def _data_paths(args) -> None:
    """``--data``'s files as ``args.data_paths`` (a list), the first as ``args.data``: each once, and
    all logs or all of robodyn's datasets (once: the later calls find them)."""
    if getattr(args, "data_paths", None) is not None:
        return
    paths = list(args.data) if isinstance(args.data, (list, tuple)) else [args.data]
    seen = [str(Path(p).resolve()) for p in paths]
    twice = next((p for p, key in zip(paths, seen) if seen.count(key) > 1), None)
    if twice is not None:
        raise SettingsError(f"--data names {str(twice)[:80]} twice; fix: give each run once")
    kinds = {is_log(p, args) for p in paths}
    if len(kinds) > 1:
        raise SettingsError("--data mixes measured logs and robodyn's dataset files; fix: give runs of one kind "
                            "(convert the datasets to logs, or the logs to datasets with robodyn's header)")
    args.data, args.data_paths = paths[0], paths


def cmd_train(args) -> None:
    """Fit the model ``args`` describe on ``--data`` and write it to ``--out``."""
    _data_paths(args)
    check_output(args.out, (".npz",), "model files", *args.data_paths, args.val)
    from ..models.urdf_names import save_with_urdf, urdf_outside  # deferred: numpy, kept out of the CLI's start

    model = _make_model(args)
    model._validate_params()
    copies = urdf_outside(model.stored_params(), args.out)  # refused before the work, not after
    from .output import (acceleration_line, effort_delay_line, effort_scale_warnings,  # deferred: numpy, kept out of the CLI's start
                         training_error_lines, velocity_line)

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
    errors = training_error_lines(model, data, validation) + [x for x in (velocity_line(model), acceleration_line(model),
                                                                          effort_delay_line(model)) if x]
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
