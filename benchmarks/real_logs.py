"""Real robots' logs: held-out torque error, M positive definite, one-step skill.

Run on demand (never downloads; the paths are arguments)::

    python benchmarks/real_logs.py --tiago-csv /work/realdata/tiago.csv \\
        --tiago-urdf /work/realdata/tiago_no_hand.urdf [--json OUT.json]

Protocol (docs/real_robots.md): the TIAGo log (8 joints: torso_lift_joint, arm_1..7; efforts
recorded on the torso and arm_1..4 only) loaded by :func:`robodyn.logs.load_log` with its
jittery stamps resampled onto the median step (``resample="auto"``), the other URDF joints
(head, wheels) locked at 0. Training on the first 75 % in time, held out the last 25 %.
Scores on the held-out part, per joint with an effort: the relative RMS error
``‖τ̂ − τ‖ / ‖τ‖`` (%) of the model's torque τ̂(k) on its own signals against the
MEASURED τ(k), k = 1 … N−2 (not the filtered one); the fraction of held-out samples where
the identified M(q) is positive definite; the one-step skill (Qav / naive Qav, the mean
over joints with an effort), and the fit time.

Rows: (a) ``peer``, a straightforward least squares written here (raw differences,
sign(q̇) Coulomb and viscous columns, OLS on Pinocchio's regressor, the minimum-norm
solution): the issue's baseline; (b) ``defaults``, ``RigidBody(robot=urdf)`` with nothing
else (the consistent fit with identified effort gains); (c) named variants of the options.
The model's torque is compared in the log's units: ``predict_torque`` is effort gain × N·m.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
import warnings

import numpy as np

TIAGO_JOINTS = ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 8)]
TIAGO_EFFORTS = [0, 1, 2, 3, 4]  # torso and arm_1..4: the others' efforts are ~90 % zero


def _without_repeats(csv: str, folder: str, q_columns: list[str]) -> str:
    """A copy of the log without the rows whose positions repeat the previous row's exactly
    (the logger read one state twice, under a new stamp: 330 rows of the TIAGo log), which
    would put a spike into every second difference."""
    with open(csv) as f:
        header = f.readline()
        rows = f.readlines()
    names = header.strip().split(",")
    where = [names.index(c) for c in q_columns]
    kept, previous = [], None
    for row in rows:
        values = row.strip().split(",")
        q = tuple(values[i] for i in where)
        if q != previous:
            kept.append(row)
        previous = q
    path = os.path.join(folder, os.path.basename(csv))
    with open(path, "w") as f:
        f.write(header)
        f.writelines(kept)
    return path


def load_tiago(csv: str, urdf: str):
    """(robot, train, test): the URDF robot with the log's 8 joints, the first 75 % and the
    last 25 % of the log in time (Datasets with ``meta["effort_joints"]``)."""
    import robodyn as rd
    from robodyn.logs import load_log

    mapping = {"t": "t", "q": [f"{j}_position" for j in TIAGO_JOINTS],
               "tau": [f"{j}_effort" for j in TIAGO_JOINTS]}
    with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        episodes = load_log(_without_repeats(csv, folder, mapping["q"]), mapping=mapping, resample="auto",
                             max_gap=0.1)  # bridge the rows dropped
        robot = rd.robots.from_urdf(urdf, joints=TIAGO_JOINTS)
    data = episodes[0]
    meta = {**data.meta, "effort_joints": TIAGO_EFFORTS}
    data = rd.Dataset(data.t, data.q, data.tau, meta=meta)
    cut = int(0.75 * data.N)
    return robot, data.slice(0, cut), data.slice(cut, data.N)


def peer_fit(robot, train, joints):
    """The straightforward LS: central differences, viscous + sign(q̇) columns, OLS, the rows
    of the joints with an effort; π (p,) minimum norm."""
    from robodyn.identification.regressor import pinocchio_model, regressor_batch

    model = pinocchio_model(robot)
    q, Tp = train.q, train.Tp
    qk, qd, qdd = q[1:-1], (q[2:] - q[:-2]) / (2 * Tp), (q[2:] - 2 * q[1:-1] + q[:-2]) / Tp**2
    Y = regressor_batch(model, model.createData(), qk, qd, qdd, (True, True, True))
    A = Y[:, joints].reshape(-1, Y.shape[2])
    b = train.tau[1:-1][:, joints].reshape(-1)
    return np.linalg.lstsq(A, b, rcond=None)[0]


def peer_scores(robot, pi, test, joints):
    """Held-out relative RMS torque error % per effort joint, and the PD fraction of M."""
    from robodyn.identification.regressor import pinocchio_model, regressor_batch

    model = pinocchio_model(robot)
    q, Tp = test.q, test.Tp
    qk, qd, qdd = q[1:-1], (q[2:] - q[:-2]) / (2 * Tp), (q[2:] - 2 * q[1:-1] + q[:-2]) / Tp**2
    tau_hat = regressor_batch(model, model.createData(), qk, qd, qdd, (True, True, True)) @ pi
    tau = test.tau[1:-1]
    err = 100 * np.linalg.norm(tau_hat - tau, axis=0) / np.linalg.norm(tau, axis=0)
    n = robot.n
    zero = np.zeros(n)
    states = qk[:: max(1, len(qk) // 400)]
    pd = []
    data = model.createData()
    for s in states:  # M from the regressor: column j is Y(q, 0, e_j) π − Y(q, 0, 0) π
        g = regressor_batch(model, data, s[None], zero[None], zero[None], (True, True, True))[0] @ pi
        M = np.column_stack([regressor_batch(model, data, s[None], zero[None], e[None], (True, True, True))[0] @ pi - g
                             for e in np.eye(n)])
        pd.append(np.linalg.eigvalsh(0.5 * (M + M.T))[0] > 0)
    return err[joints], float(np.mean(pd))


def model_scores(model, test, joints):
    """Held-out error % per effort joint (against the measured τ(k)), PD fraction, skill."""
    from robodyn.evaluation import evaluate

    tau_hat = model.predict_torque(test)  # in the log's own effort units (effort gain x N·m)
    tau = test.tau[1:-1]
    err = 100 * np.linalg.norm(tau_hat - tau, axis=0) / np.linalg.norm(tau, axis=0)
    states = test.q[1:-1]
    pd = np.linalg.eigvalsh(model.inertia(states))[:, 0] > 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scores = evaluate(model, test, free_run=False, inertia=False, floors=True)
    skill = np.asarray([s if s is not None else np.nan for s in scores.get("skill", [np.nan] * test.n)], float)
    return err[joints], float(np.mean(pd)), float(np.mean(skill[joints]))


def variants():
    """The named settings measured beside the defaults (RigidBody keyword arguments)."""
    from robodyn.signals.filtering import FilterSettings

    signs = {"effort_scale": (1, 1, 1, -1, -1, 1, 1, 1)}  # arm_3, arm_4: efforts of the opposite sign
    best = {"discretisation": "zoh", "coulomb_column": "window", "weighting": "wls",
            "filter": FilterSettings(kind="butterworth")}
    return {
        "defaults": {},
        "defaults without the effort gain (effort_gain=False)": {"effort_gain": False},
        "unconstrained LS (consistent=False)": {"consistent": False},
        "offset": {"offset": True},
        "signs + offset": {**signs, "offset": True},
        "butterworth + zoh + window + wls, unconstrained": {**best, "consistent": False},
        "butterworth + zoh + window + wls + offset, unconstrained": {**best, "offset": True, "consistent": False},
        "butterworth + zoh + window + wls + signs + offset": {**best, **signs, "offset": True},
        "butterworth + zoh + window + wls + offset, identified gains": {**best, "offset": True},
        "zoh + window + wls + offset, identified gains": {**{k: v for k, v in best.items() if k != "filter"},
                                                        "offset": True},
        "zoh + window + wls + signs + offset": {**{k: v for k, v in best.items() if k != "filter"}, **signs,
                                              "offset": True},
    }


def tiago(csv: str, urdf: str, only: list[str] | None = None) -> dict:
    from robodyn.models.rigid_body import RigidBody

    robot, train, test = load_tiago(csv, urdf)
    joints = TIAGO_EFFORTS
    rows = {}
    started = time.perf_counter()
    pi = peer_fit(robot, train, joints)
    fit_time = time.perf_counter() - started
    err, pd = peer_scores(robot, pi, test, joints)
    rows["peer: straightforward LS"] = {"error_pct": err.tolist(), "M_pd": pd, "skill": None, "fit_s": fit_time}
    for name, settings in variants().items():
        if only and name not in only:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = RigidBody(robot=robot, **settings).fit(train)
        err, pd, skill = model_scores(model, test, joints)
        rows[name] = {"error_pct": err.tolist(), "M_pd": pd, "skill": skill, "fit_s": model.fit_time_,
                      "consistent": model.consistent_ and {k: model.consistent_[k] for k in ("rho", "method")},
                      "effort_gain": model.effort_gain_[joints].tolist()}
    return {"tiago": {"joints": [TIAGO_JOINTS[j] for j in joints], "train_samples": train.N,
                      "test_samples": test.N, "Tp": train.Tp, "rows": rows}}


def _table(result: dict) -> str:
    lines = []
    for robot, part in result.items():
        lines.append(f"{robot}: joints {', '.join(part['joints'])}; train {part['train_samples']}, "
                     f"held out {part['test_samples']} samples, Tp {part['Tp']:g} s")
        lines.append("| model | held-out torque error per joint, % | M PD | skill | fit s |")
        lines.append("|---|---|---|---|---|")
        for name, row in part["rows"].items():
            skill = "—" if row["skill"] is None else f"{row['skill']:.3g}"
            lines.append(f"| {name} | {' / '.join(f'{e:.1f}' for e in row['error_pct'])} | "
                         f"{100 * row['M_pd']:.0f} % | {skill} | {row['fit_s']:.2f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tiago-csv", required=True)
    parser.add_argument("--tiago-urdf", required=True)
    parser.add_argument("--only", nargs="*", help="measure only these named variants (and the peer)")
    parser.add_argument("--json", help="write the numbers here")
    args = parser.parse_args()
    result = tiago(args.tiago_csv, args.tiago_urdf, args.only)
    print(_table(result))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1, default=float)


if __name__ == "__main__":
    main()
