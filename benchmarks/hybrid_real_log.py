"""The hybrid model against the rigid-body model on a real robot's log (a TIAGo arm).

Units: SI and radians inside; torque errors in per cent of each joint's RMS measured torque
over the held-out samples (100·‖τ̂ − τ‖/‖τ‖), fit times in s.

Run on demand (about three minutes on one core), never in the test suite; it reads the files
it is given and downloads nothing::

    python benchmarks/hybrid_real_log.py LOG.csv ROBOT.urdf [--out table.md] [--quick]

The log: a TIAGo's joint states (public, thanhndv212/figaroh-examples, Apache-2.0): columns
``t``, ``<joint>_position``, ``<joint>_velocity``, ``<joint>_effort`` for ``torso_lift_joint``
(prismatic) and ``arm_1_joint`` … ``arm_7_joint``, ~100 Hz with jittery stamps (resampled
onto the median step, ``resample="auto"``); efforts are recorded on the torso and arm 1–4
only (``meta["effort_joints"] = [0, …, 4]``: the hybrid's residual acts on those, and only
those are scored). The URDF: ``tiago_no_hand.urdf`` with those 8 joints kept
(``robots.from_urdf(..., joints=...)``, the others locked at 0).

Protocol: the first 75 % of the log in time is fitted, the last 25 % held out. Rows:

- rigid-body, defaults: ``RigidBody(robot=urdf)``;
- rigid-body, the real-log recipe: Butterworth filter (default cut-off), ``zoh``,
  ``coulomb_column="window"``;
- hybrid on each: ``Hybrid(rigid_body=<that estimator>)`` with its defaults (one 16-unit
  network per effort joint on that joint's velocity, early stopping on the last 20 % of the
  training part), and, on the recipe, the coupled variants ``inputs="velocity"`` and
  ``inputs="state"``.

Each row's held-out torque error against the *measured* torque τ(k) (k = 1 … N−2) and
against the model's own torque input (filtered, and (τ(k−1)+τ(k))/2 with ``zoh``), the
fit time, and the share of held-out samples where M is positive definite.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import robodyn as rd
from robodyn.signals.filtering import FilterSettings
from robodyn.logs.loader import load_log
from robodyn.protocols import torque_error

JOINTS = ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 8)]
EFFORT_JOINTS = [0, 1, 2, 3, 4]
TRAIN_SHARE = 0.75


def load(log: Path) -> rd.Dataset:
    """The log as one uniform Dataset with its effort joints marked."""
    mapping = {"t": "t", "q": [f"{j}_position" for j in JOINTS], "tau": [f"{j}_effort" for j in JOINTS]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        episodes = load_log(log, mapping=mapping, resample="auto")
    if len(episodes) != 1:
        sys.exit(f"hybrid_real_log: {log} splits into {len(episodes)} episodes; this benchmark expects one")
    d = episodes[0]
    return rd.Dataset(d.t, d.q, d.tau, meta={**d.meta, "effort_joints": EFFORT_JOINTS})


def measured_error(model, data: rd.Dataset) -> np.ndarray:
    """Held-out torque error (%) of the effort joints against the measured τ(k)."""
    tau_hat = model.predict_torque(data)[:, EFFORT_JOINTS]
    tau = data.tau[1:-1, EFFORT_JOINTS]
    return 100.0 * np.linalg.norm(tau_hat - tau, axis=0) / np.linalg.norm(tau, axis=0)


def row(name: str, estimator, train: rd.Dataset, test: rd.Dataset) -> dict:
    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = estimator.fit(train)
    seconds = time.perf_counter() - started
    own = np.array(torque_error(model, test)["torque_rel_rms_pct"])[EFFORT_JOINTS]
    M = model.inertia(test.q[1:-1:10])
    spd = float(np.mean([np.all(np.linalg.eigvalsh(m) > 0) for m in M]))
    extra = ""
    if isinstance(model, rd.Hybrid):
        extra = (f"{model.n_iter_} epochs, stop {model.stop_reason_}; validation loss {model.val_loss_:.3f} "
                 f"(rigid-body alone {model.val_loss_rigid_body_:.3f})")
    return {"name": name, "measured": measured_error(model, test), "own": own, "seconds": seconds, "spd": spd,
            "extra": extra, "train_measured": measured_error(model, train)}


def table(rows: list[dict]) -> str:
    names = [JOINTS[j] for j in EFFORT_JOINTS]
    lines = ["| model | held-out torque error vs measured τ, % (" + " / ".join(names) + ") | vs its own torque "
             "input, % | training part, vs measured, % | fit, s | M PD |", "|---|---|---|---|---|---|"]
    for r in rows:
        fmt = lambda a: " / ".join(f"{v:.1f}" for v in a)  # noqa: E731
        lines.append(f"| {r['name']} | {fmt(r['measured'])} | {fmt(r['own'])} | {fmt(r['train_measured'])} | "
                     f"{r['seconds']:.1f} | {100 * r['spd']:.0f} % |")
    notes = [f"- {r['name']}: {r['extra']}" for r in rows if r["extra"]]
    return "\n".join(lines + [""] + notes)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", type=Path, help="the TIAGo log, .csv")
    parser.add_argument("urdf", type=Path, help="tiago_no_hand.urdf")
    parser.add_argument("--out", type=Path, help="write the table here (.md)")
    parser.add_argument("--quick", action="store_true", help="only the recipe's rigid-body model and its hybrid")
    args = parser.parse_args(argv)
    for path in (args.log, args.urdf):
        if not path.is_file():
            sys.exit(f"hybrid_real_log: {path} is not a file; pass the log and the URDF")
    data = load(args.log)
    cut = int(TRAIN_SHARE * data.N)
    train, test = data.slice(0, cut), data.slice(cut, None)
    robot = rd.robots.from_urdf(args.urdf, joints=JOINTS)
    recipe = dict(filter=FilterSettings.parse("butterworth"), discretisation="zoh", coulomb_column="window")
    plans = [("rigid-body, real-log recipe", rd.RigidBody(robot=robot, **recipe)),
             ("hybrid on the recipe (inputs=joint)", rd.Hybrid(rigid_body=rd.RigidBody(robot=robot, **recipe)))]
    if not args.quick:
        plans = [("rigid-body, defaults", rd.RigidBody(robot=robot)),
                 ("hybrid on the defaults (inputs=joint)", rd.Hybrid(rigid_body=rd.RigidBody(robot=robot))), *plans,
                 *[(f"hybrid on the recipe (inputs={kind})",
                    rd.Hybrid(rigid_body=rd.RigidBody(robot=robot, **recipe), inputs=kind))
                   for kind in ("velocity", "state")]]
    rows = []
    for name, estimator in plans:
        rows.append(row(name, estimator, train, test))
        print(f"{name}: {' / '.join(f'{v:.1f}' for v in rows[-1]['measured'])} %, {rows[-1]['seconds']:.1f} s",
              file=sys.stderr, flush=True)
    text = (f"{args.log.name}: {data.N} samples at Tp = {data.Tp:.5f} s; fitted the first {cut} "
            f"({100 * TRAIN_SHARE:.0f} %), held out the last {data.N - cut}.\n\n" + table(rows))
    print(text)
    if args.out:
        args.out.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
