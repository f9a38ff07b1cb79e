"""``robodyn predict``: a model's one-step predictions along data, or its torque (``--torque``,
with ``--plot`` its figure against the measured effort), as a CSV.

Units: q in rad; τ̂ in the log's effort units (a rigid-body model's effort gain × N·m, N·m
where the gain is 1); t in s on the log's own clock.
"""

from __future__ import annotations

import argparse

from ..errors import SettingsError
from .common import check_output
from .data import add_log_options, load_model_and_data
from .parser import joint_list

__all__ = ["add_predict_parser", "cmd_predict"]


def add_predict_parser(sub) -> argparse.ArgumentParser:
    """The ``predict`` verb and its options."""
    pr = sub.add_parser("predict", help="one-step predictions of a model, or its torque; write a CSV")
    pr.add_argument("--model", required=True, help="the model file that predicts, .npz (written by 'robodyn train')")
    pr.add_argument("--data", required=True, help="the data to predict along: a dataset (.npz, .csv) or a log "
                                                  "(.csv with --columns, .parquet, a ROS 2 bag)")
    add_log_options(pr)
    pr.add_argument("--torque", action="store_true",
                    help="write the model's torque instead: t,tau_hat1..tau_hatn at every sample of the data (at the "
                         "log's own stamps where it was resampled or decimated), in the log's effort units (a "
                         "rigid-body model's effort gain x N m; N m where the gain is 1), nan at the first and last "
                         "sample of each episode")
    pr.add_argument("--plot", default=None, metavar="FIG.png",
                    help="with --torque: a figure of the model's torque against the measured effort, per joint with "
                         "an effort, and their difference, .png")
    pr.add_argument("--joints", type=joint_list, default=None, metavar="NAMES",
                    help="the joints' names for a {name} column mapping (default: the model's own)")
    pr.add_argument("--out", required=True, help="predictions, .csv: index,q1..qn (rad); with --torque t,tau_hat1..")
    return pr


def cmd_predict(args) -> None:
    """Run ``predict``: every name checked before any data are read; files written atomically."""
    import numpy as np  # deferred: numpy, kept out of the CLI's start

    from ..io.atomic import atomic_write  # deferred: io.atomic (secrets, hashlib), kept out of the CLI's start

    check_output(args.out, (".csv",), "predictions", args.model, args.data)
    if args.plot is not None:
        if not args.torque:
            raise SettingsError("--plot draws the model's torque, which only --torque predicts; fix: add --torque, "
                                "or drop --plot (evaluate --plot draws the one-step errors)")
        check_output(args.plot, (".png",), "figures", args.model, args.data, args.out)
    model, data = load_model_and_data(args)
    if args.torque:
        from .output import predict_torque_command  # deferred: numpy, kept out of the CLI's start

        return predict_torque_command(args, model, data)
    from ..protocols.partial_effort import one_step_prediction  # deferred: numpy, kept out of the CLI's start

    with np.errstate(all="ignore"):
        q_next = one_step_prediction(model, data)  # nan on joints without a recorded effort
    header = "index," + ",".join(f"q{j + 1}" for j in range(data.n))
    # the sample each row predicts: 2 … N_e−1 of every episode, numbered in the whole file
    bounds = [*data.episode_starts, data.N]
    index = np.concatenate([np.arange(a + 2, b) for a, b in zip(bounds[:-1], bounds[1:])])
    table = np.column_stack([index, q_next])

    def write(f) -> None:
        f.write(header + "\n")
        np.savetxt(f, table, fmt=["%d"] + ["%.17g"] * data.n, delimiter=",")

    atomic_write(args.out, write, text=True)
    episodes = len(bounds) - 1
    where = f"samples 2..{data.N - 1}" if episodes == 1 else f"samples 2..N_e-1 of each of {episodes} episodes"
    print(f"wrote {args.out}: {len(index)} one-step predictions ({where}), rad")
