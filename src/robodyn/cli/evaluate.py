"""``robodyn evaluate``: a model's one-step Qav/Qmax on data beside the naive and oracle floors,
with the torque error, the free run, the closed loop and computed torque on request.

Units: Qav and Qmax in degrees (where a person reads), torques in N·m.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import SettingsError
from .common import check_output, robot_from_spec
from .data import add_log_options, is_bag, is_log, load_model_and_data
from .robot import add_robot_options, is_urdf_spec
from .warning_lines import say

__all__ = ["add_evaluate_parser", "cmd_evaluate"]


def add_evaluate_parser(sub) -> argparse.ArgumentParser:
    """The ``evaluate`` verb and its options."""
    ev = sub.add_parser("evaluate", help="one-step Qav/Qmax of a model on a dataset, with floors")
    ev.add_argument("--model", required=True, help="the model file to evaluate, .npz (written by 'robodyn train')")
    ev.add_argument("--data", required=True, help="the data to evaluate it on: a dataset (.npz, .csv) or a log "
                                                  "(.csv with --columns, .parquet, a ROS 2 bag)")
    ev.add_argument("--robot", help="the robot that recorded the data (puma560, planar2 or a URDF path), "
                                    "for the oracle floor")
    add_robot_options(ev)
    add_log_options(ev)
    ev.add_argument("--closed-loop", action="store_true",
                    help="also run the model as the plant under the data's controller along its reference")
    ev.add_argument("--computed-torque", action="store_true",
                    help="also run the true robot under computed torque with the model's M and H")
    ev.add_argument("--controller", choices=["smc-sign", "smc-sat", "computed-torque"],
                    help="the controller for --closed-loop (default: the one recorded in the data's meta)")
    ev.add_argument("--no-free-run", action="store_true", help="skip the open-loop free run")
    ev.add_argument("--json", help="write the scores as JSON here")
    ev.add_argument("--plot", help="figure of the errors against time and of M, .png")
    return ev


def cmd_evaluate(args) -> None:
    """Run ``evaluate``: every output name checked before any data are read; files written atomically."""
    from ..evaluation import evaluate, oracle_robot  # deferred: numpy, kept out of the CLI's start
    from ..io.atomic import atomic_write  # deferred: io.atomic (secrets, hashlib), kept out of the CLI's start
    from ..io.meta import dumps_json  # deferred: numpy, kept out of the CLI's start
    from ..reproduction.report import format_scores  # deferred: numpy, kept out of the CLI's start

    if args.json:
        check_output(args.json, (".json",), "scores", args.model, args.data)
    if args.plot:
        check_output(args.plot, (".png",), "figures", args.model, args.data, args.json)
    _refuse_ignored_evaluate_options(args)
    shaping = [f"--{key}" for key in ("lock", "armature", "viscous", "coulomb") if getattr(args, key) is not None]
    if shaping and not args.robot:
        raise SettingsError(f"{', '.join(shaping)} shape the robot of --robot, and none is given; fix: pass --robot "
                            "(the URDF of the robot that recorded the data), or drop them")
    robot = robot_from_spec(args) if args.robot else None
    model, data = load_model_and_data(args)
    if len(data.episode_starts) > 1:
        asked = [flag for flag, on in (("--closed-loop", args.closed_loop), ("--computed-torque", args.computed_torque),
                                       ("--plot", args.plot)) if on]
        if asked:
            raise SettingsError(f"{args.data[:80]}: the data join {len(data.episode_starts)} episodes, and "
                                f"{', '.join(asked)} follow one record; fix: evaluate one record for them (a "
                                "single 'simulate' run, or one part of a log: --window START:END), or drop them "
                                "(predict --torque --plot draws a log's torque across its episodes)")
    reason = ""
    if robot is None:
        robot, reason = oracle_robot(data.meta, base_dir=Path(args.data).parent)
    else:
        from ..robot_match import check_robot_data  # deferred: numpy, kept out of the CLI's start
        for line in check_robot_data(robot, data.meta, spec=args.robot, data_path=args.data):
            say(line)
    controller = None
    if args.controller and args.closed_loop:
        if robot is None:
            raise SettingsError("--controller builds the controller from the robot's model; fix: pass --robot")
        from ..control import controller_from_name  # deferred: numpy, kept out of the CLI's start

        controller = controller_from_name(args.controller, robot)
    scores = evaluate(model, data, robot=robot, oracle_reason=reason, free_run=not args.no_free_run,
                      closed_loop=args.closed_loop, computed_torque=args.computed_torque,
                      controller=controller, keep_series=bool(args.plot))
    from .output import effort_scale_warnings  # deferred: numpy, kept out of the CLI's start

    scores.setdefault("warnings", []).extend(effort_scale_warnings(robot or getattr(model, "robot_", None), data,
                                                                     model))
    print(format_scores(scores))
    if "oracle" in scores and args.robot and is_urdf_spec(args.robot) and is_log(args.data, args):
        print("oracle, true: on a measured log these rows are the model of --robot's URDF, the recording robot only "
              "as far as its URDF's parameters are right; where the efforts are not N·m they score high")
    if args.plot:
        from ..reproduction.report import plot_evaluation  # deferred: numpy, kept out of the CLI's start

        plot_evaluation(model, data, scores, args.plot, robot=robot,
                        title=f"{model.kind} on {Path(args.data).name[:60]}")
    scores.pop("series", None)
    if args.json:
        text = dumps_json(scores, indent=2)
        atomic_write(args.json, lambda f: f.write(text), text=True)


def _refuse_ignored_evaluate_options(args) -> None:
    """Options of ``evaluate`` that the others given would leave without effect."""
    if args.controller and not args.closed_loop:
        raise SettingsError("--controller chooses the controller of --closed-loop and does nothing without it; "
                            "fix: add --closed-loop, or drop --controller")
    if args.joints is not None and not args.robot and not is_bag(args.data):
        raise SettingsError("--joints selects the joints of --robot's URDF or of a ROS 2 bag, and there is neither; "
                            "fix: pass --robot PATH.urdf, or drop --joints")
