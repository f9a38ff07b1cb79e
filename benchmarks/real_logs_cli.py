"""A real log through the command line as a user runs it, scored by a pipeline of its own.

Run on demand (never downloads; the log and URDF are arguments, e.g. the TIAGo and Panda
logs of ``docs/real_robots.md``)::

    python benchmarks/real_logs_cli.py --log tiago.csv --urdf tiago_no_hand.urdf \\
        --columns 't=t,q={name}_position,qd={name}_velocity,tau={name}_effort' \\
        --joints torso_lift_joint,arm_1_joint,...,arm_7_joint \\
        --effort-joints torso_lift_joint,arm_1_joint,arm_2_joint,arm_3_joint,arm_4_joint \\
        [--variant 'name=--option value ...' ...] [--json OUT.json]

Protocol. The log's rows are split in time: the first ``--train-fraction`` (default 0.75)
is written to ``train.csv``, the rest to ``held.csv``, both as the log has them (stamps,
repeated rows and all). Each row of the table is one ``robodyn train --model rigid-body
--robot URDF --data train.csv --columns MAP [--joints] [--effort-joints]`` (the defaults:
nothing else; a variant adds its options, ``--model hybrid`` among them), then ``robodyn
predict --torque`` on held.csv.
The score is computed here, not by robodyn: the predicted torque (on robodyn's grid) is
interpolated linearly onto the held-out log's own stamps and compared with the measured
effort there, per joint with an effort: 100 ‖τ̂ − τ‖ / ‖τ‖ over the stamps where τ̂ is
defined. Beside it: the fraction of held-out samples where the model's M(q) is positive
definite, the fit's wall time, and two floors:

- ``peer``: a straightforward least squares written here: the log resampled linearly onto
  its median step, q, q̇ (measured where the log has it) and τ low-passed by a zero-phase
  4th-order Butterworth at 10 Hz, q̈ the central difference of q̇, Pinocchio's joint torque
  regressor with viscous, sign(q̇) Coulomb and offset columns per joint, OLS (minimum norm);
- ``above 15 Hz``: the part of the measured effort above 15 Hz (a zero-phase 4th-order
  Butterworth high-pass), which no smooth model of q, q̇, q̈ explains.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def split_log(log: str, folder: str, fraction: float) -> tuple[str, str]:
    """train.csv and held.csv in ``folder``: the log's rows before and after ``fraction``."""
    with open(log, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    cut = int(fraction * len(body))
    paths = []
    for name, part in (("train.csv", body[:cut]), ("held.csv", body[cut:])):
        path = os.path.join(folder, name)
        with open(path, "w", newline="") as f:
            csv.writer(f).writerows([header, *part])
        paths.append(path)
    return paths[0], paths[1]


def columns_of(log: str, mapping: str, joints: list[str]) -> dict[str, list[str]]:
    """The log's column names per role of a ``{name}``/``{i}`` mapping (t, q, qd, tau)."""
    out: dict[str, list[str]] = {}
    for part in mapping.split(","):
        role, pattern = part.split("=", 1)
        pattern = pattern.split(":")[0]
        if role == "t":
            out["t"] = [pattern]
            continue
        out[role] = [pattern.replace("{name}", j).replace("{i}", str(i + 1)) for i, j in enumerate(joints)]
    return out


def read_columns(path: str, names: list[str]) -> np.ndarray:
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        where = [header.index(n) for n in names]
        return np.array([[float(row[i]) for i in where] for row in reader])


def lowpass(x: np.ndarray, Tp: float, hz: float) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt

    return sosfiltfilt(butter(4, hz, fs=1.0 / Tp, output="sos"), x, axis=0)


def highpass_share(tau: np.ndarray, Tp: float, hz: float = 15.0) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt

    high = sosfiltfilt(butter(4, hz, btype="high", fs=1.0 / Tp, output="sos"), tau, axis=0)
    return 100 * np.linalg.norm(high, axis=0) / np.linalg.norm(tau, axis=0)


def _uniform(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, x = t[keep], x[keep]
    Tp = float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1], Tp)
    return grid, np.column_stack([np.interp(grid, t, c) for c in x.T]), Tp


def peer(robot, columns: dict, train: str, held: str, effort: list[int]) -> tuple[np.ndarray, float]:
    """The straightforward LS (module docstring): held-out error % per effort joint, fit s."""
    from robodyn.identification.regressor import pinocchio_model, regressor_batch

    model = pinocchio_model(robot)
    n = robot.n

    def signals(path: str):
        raw = read_columns(path, columns["t"] + columns["q"] + columns.get("qd", []) + columns["tau"])
        grid, x, Tp = _uniform(raw[:, 0], raw[:, 1:])
        x = lowpass(x, Tp, 10.0)
        q = x[:, :n]
        qd = x[:, n:2 * n] if "qd" in columns else np.gradient(q, Tp, axis=0)
        tau = x[:, -n:]
        qdd = np.gradient(qd, Tp, axis=0)
        Y = regressor_batch(model, model.createData(), q, qd, qdd, (True, True, True))
        offset = np.zeros((len(q), n, n))
        offset[:, np.arange(n), np.arange(n)] = 1.0
        return np.concatenate([Y, offset], axis=2)[5:-5], tau[5:-5]

    started = time.perf_counter()
    Y, tau = signals(train)
    A = Y[:, effort].reshape(-1, Y.shape[2])
    pi = np.linalg.lstsq(A, tau[:, effort].reshape(-1), rcond=None)[0]
    fit_s = time.perf_counter() - started
    Yh, _ = signals(held)  # scored on the measured (unfiltered) held-out effort below
    raw = read_columns(held, columns["t"] + columns["tau"])
    t_raw, tau_raw = raw[:, 0], raw[:, 1:]
    g, _, Tp = _uniform(t_raw, tau_raw)
    tau_hat = np.column_stack([np.interp(t_raw, g[5:-5], (Yh @ pi)[:, j]) for j in range(n)])
    inside = (t_raw >= g[5]) & (t_raw <= g[-6])
    err = 100 * np.linalg.norm((tau_hat - tau_raw)[inside], axis=0) / np.linalg.norm(tau_raw[inside], axis=0)
    return err[effort], fit_s


def robodyn_row(args, train: str, held: str, folder: str, extra: list[str], columns: dict, effort: list[int]):
    """One ``robodyn train`` (+ options) and ``predict --torque``, scored here."""
    import robodyn as rd

    model_path, pred = os.path.join(folder, "model.npz"), os.path.join(folder, "tau_hat.csv")
    common = ["--columns", args.columns] + (["--effort-joints", args.effort_joints] if args.effort_joints else [])
    joints = ["--joints", args.joints] if args.joints else []
    kind = "rigid-body"
    if "--model" in extra:  # a variant of another kind, e.g. "--model hybrid"
        at = extra.index("--model")
        kind, extra = extra[at + 1], extra[:at] + extra[at + 2:]
    started = time.perf_counter()
    armature = ["--armature", args.armature] if args.armature else []
    done = subprocess.run([sys.executable, "-m", "robodyn", "train", "--model", kind, "--robot", args.urdf,
                           *joints, *armature, "--data", train, *common, *extra, "--out", model_path],
                          capture_output=True, text=True)
    wall = time.perf_counter() - started
    if done.returncode:
        return {"failed": done.stderr.strip().splitlines()[-1]}
    done = subprocess.run([sys.executable, "-m", "robodyn", "predict", "--torque", "--model", model_path,
                           "--data", held, *common, "--out", pred], capture_output=True, text=True)
    if done.returncode:
        return {"failed": done.stderr.strip().splitlines()[-1]}
    P = np.genfromtxt(pred, delimiter=",", names=True)
    raw = read_columns(held, columns["t"] + columns["tau"])
    t_raw, tau_raw = raw[:, 0], raw[:, 1:]
    n = tau_raw.shape[1]
    ok = np.all(np.isfinite([P[f"tau_hat{j + 1}"] for j in effort]), axis=0)
    tp = P["t"][ok]
    tau_hat = np.column_stack([np.interp(t_raw, tp, P[f"tau_hat{j + 1}"][ok]) for j in range(n)])
    inside = (t_raw >= tp[0]) & (t_raw <= tp[-1])
    err = 100 * np.linalg.norm((tau_hat - tau_raw)[inside], axis=0) / np.linalg.norm(tau_raw[inside], axis=0)
    model = rd.load_model(model_path)
    q = read_columns(held, columns["q"])
    pd = float(np.mean(np.linalg.eigvalsh(model.inertia(q[:: max(1, len(q) // 2000)]))[:, 0] > 0))
    return {"error_pct": err[effort].tolist(), "M_pd": pd, "wall_s": wall, "options": " ".join(extra)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--log", required=True)
    parser.add_argument("--urdf", required=True)
    parser.add_argument("--columns", required=True)
    parser.add_argument("--joints", help="the URDF joints the log records (names, commas)")
    parser.add_argument("--effort-joints", help="the joints whose effort is recorded (names, commas)")
    parser.add_argument("--armature", metavar="KG_M2",
                        help="motor inertia per joint (commas), for a URDF whose last link carries no inertia: "
                             "given to robodyn train (--armature) and to the robot of the peer")
    parser.add_argument("--train-fraction", type=float, default=0.75)
    parser.add_argument("--variant", action="append", default=[], metavar="NAME=OPTIONS",
                        help="a row with these train options beside the defaults (repeatable)")
    parser.add_argument("--json", help="write the numbers here")
    args = parser.parse_args()
    import robodyn as rd

    armature = [float(v) for v in args.armature.split(",")] if args.armature else None
    robot = rd.robots.from_urdf(args.urdf, joints=args.joints.split(",") if args.joints else None,
                                motor_inertia=armature)
    names = args.joints.split(",") if args.joints else list(robot.joint_names)
    columns = columns_of(args.log, args.columns, names)
    effort = ([names.index(j) for j in args.effort_joints.split(",")] if args.effort_joints
              else list(range(robot.n)))
    rows: dict = {}
    with tempfile.TemporaryDirectory() as folder:
        train, held = split_log(args.log, folder, args.train_fraction)
        tau_h = read_columns(held, columns["t"] + columns["tau"])
        _, x, Tp = _uniform(tau_h[:, 0], tau_h[:, 1:])
        rows["part of the measured effort above 15 Hz"] = {"error_pct": highpass_share(x, Tp)[effort].tolist()}
        err, fit_s = peer(robot, columns, train, held, effort)
        rows["peer: straightforward LS (10 Hz Butterworth, OLS)"] = {"error_pct": err.tolist(), "wall_s": fit_s}
        for name, extra in [("robodyn defaults", "")] + [tuple(v.split("=", 1)) for v in args.variant]:
            rows[name] = robodyn_row(args, train, held, folder, extra.split(), columns, effort)
    print(f"{os.path.basename(args.log)}: effort joints {', '.join(names[j] for j in effort)}; "
          f"first {args.train_fraction:.0%} trains, the rest is held out")
    print("| model | held-out torque error per joint, % | M PD | wall s |")
    print("|---|---|---|---|")
    for name, row in rows.items():
        if "failed" in row:
            print(f"| {name} | failed: {row['failed']} | | |")
            continue
        pd = f"{100 * row['M_pd']:.0f} %" if "M_pd" in row else "—"
        wall = f"{row['wall_s']:.1f}" if "wall_s" in row else "—"
        print(f"| {name} | {' / '.join(f'{e:.1f}' for e in row['error_pct'])} | {pd} | {wall} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
