"""The rigid-body model on a log with friction the URDF does not carry: what each pipeline costs.

Units: SI and radians inside; torque errors in per cent of each joint's RMS torque
(100·‖τ̂ − τ‖/‖τ‖ over the held-out samples), skill = one-step Qav / naive Qav per joint
(dimensionless), times in s.

Run on demand (about two minutes on one core), not in the test suite::

    python benchmarks/friction_log.py [--duration 60] [--out table.md] [--quick]

Set-up. The plant is ``robots.puma560(friction=True)``: motor inertia (armature), viscous
and asymmetric Coulomb friction at every joint. The model knows its kinematics only: the
PUMA is written as URDF (``robots.urdf.to_urdf``, which carries neither armature nor
friction) and read back (``robots.from_urdf``); ``RigidBody(robot=<that>)`` identifies
every inertial, armature and friction parameter (``coulomb_offset=True`` throughout, so
the asymmetric Coulomb torque is in every model's columns and only the pipeline differs).
Two excitations from ``optimise_excitation`` (5 harmonics, period 10 s, seeds 0 and 1) are
tracked under computed torque with the true model for ``--duration`` s at 100 Hz; seed 0
is fitted, seed 1 is held out. Each log is then measured at three levels: noise-free;
q quantised to 2π/2¹⁸ rad with 1 % white noise on τ (of each joint's RMS torque), the
issue's target; q quantised to 2π/2¹⁶ with 2 %.

Pipelines (rows): the discretisation ("paper": τ(k) and the backward velocity; "zoh"),
the filter (none, Butterworth order 4 forward-backward at the cut-off), the Coulomb
column ("sign": sign(q̇(k)); "window": its mean over the γ window, see
``robodyn.signals.friction``; with a filter both pass through it), the weighting
(OLS or two-step WLS). For each, the fitted model ("rigid-body") and the true model
through the same pipeline ("true model"): its torque floor is
``robodyn.protocols.torque_error(model, log, robot=plant)["oracle_torque_rel_rms_pct"]``,
its skill that of a RigidBody carrying the plant's true parameters (same columns,
same pipeline). A second table at the target level switches one idea at a time, and a
third repeats three rows under controllers that do not cancel the friction.
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from robodyn import robots
from robodyn.control import ComputedTorque, SlidingMode
from robodyn.data import Dataset
from robodyn.evaluation import naive_prediction, quality_indexes
from robodyn.signals.filtering import FilterSettings
from robodyn.identification import optimise_excitation, paper_box
from robodyn.identification.regressor import parameter_vector, pinocchio_model
from robodyn.models.rigid_body import RigidBody
from robodyn.protocols import torque_error
from robodyn.simulation import Measurement, simulate

TP = 0.01
LEVELS = (("noise-free", 0.0, 0.0), ("2π/2¹⁸ rad, 1 % τ noise", 2 * np.pi / 2**18, 0.01),
          ("2π/2¹⁶ rad, 2 % τ noise", 2 * np.pi / 2**16, 0.02))
BUTTER10, BUTTER5 = FilterSettings("butterworth", cutoff_hz=10.0), FilterSettings("butterworth", cutoff_hz=5.0)
NONE = FilterSettings()
#: (label, RigidBody settings) of the main table; the first is the straightforward pipeline.
PIPELINES = (
    ("paper, no filter, sign, OLS (straightforward)", dict(discretisation="paper")),
    ("zoh, no filter, sign, OLS", dict(discretisation="zoh")),
    ("zoh, Butterworth 10 Hz, sign, OLS", dict(discretisation="zoh", filter=BUTTER10)),
    ("zoh, Butterworth 10 Hz, window, WLS", dict(discretisation="zoh", filter=BUTTER10, coulomb_column="window",
                                                  weighting="wls")),
    ("paper, Butterworth 10 Hz, window, WLS", dict(discretisation="paper", filter=BUTTER10,
                                                    coulomb_column="window", weighting="wls")),
    ("paper, Butterworth 5 Hz, window, WLS", dict(discretisation="paper", filter=BUTTER5,
                                                   coulomb_column="window", weighting="wls")),
)
#: one idea at a time, at the target level
ABLATION = (
    ("zoh, Butterworth 10 Hz, sign, OLS", dict(discretisation="zoh", filter=BUTTER10)),
    ("  + WLS", dict(discretisation="zoh", filter=BUTTER10, weighting="wls")),
    ("  + window column", dict(discretisation="zoh", filter=BUTTER10, coulomb_column="window")),
    ("  + window column + WLS", dict(discretisation="zoh", filter=BUTTER10, coulomb_column="window",
                                     weighting="wls")),
    ("  + window column + WLS + min_speed 0.02 rad/s", dict(discretisation="zoh", filter=BUTTER10,
                                                            coulomb_column="window", weighting="wls",
                                                            min_speed=0.02)),
    ("zoh, no filter, window, WLS", dict(discretisation="zoh", coulomb_column="window", weighting="wls")),
    ("paper, no filter, window, WLS", dict(discretisation="paper", coulomb_column="window", weighting="wls")),
    ("paper, Butterworth 10 Hz, sign, WLS", dict(discretisation="paper", filter=BUTTER10, weighting="wls")),
    ("paper, Savitzky–Golay 10 Hz, window, WLS", dict(discretisation="paper", filter=FilterSettings("savgol"),
                                                      coulomb_column="window", weighting="wls")),
    ("paper, Butterworth 10 Hz, window, WLS", dict(discretisation="paper", filter=BUTTER10,
                                                    coulomb_column="window", weighting="wls")),
)


def measured(clean: Dataset, quantum: float, noise: float, seed: int) -> Dataset:
    """``clean`` with q quantised and white noise of ``noise`` × each joint's RMS torque on τ."""
    if quantum == 0 and noise == 0:
        return clean
    rms = np.sqrt(np.mean(clean.tau**2, axis=0))
    tau = clean.tau + np.random.default_rng(seed).normal(0.0, noise, clean.tau.shape) * rms
    return Dataset(clean.t, Measurement(quantum=quantum).apply(clean.q), tau, clean.meta)


def skill(model, data: Dataset) -> np.ndarray:
    ours = quality_indexes(model.predict(data), data.q[2:])["Qav_deg"]
    return np.asarray(ours) / np.asarray(quality_indexes(naive_prediction(data), data.q[2:])["Qav_deg"])


def with_true_parameters(model: RigidBody, plant) -> RigidBody:
    """A copy of the fitted ``model`` whose base parameters are the plant's: the rigid part
    from the URDF (the plant's inertias), armature, viscous, symmetric Coulomb and the
    Coulomb offset (c₊ + c₋)/2 from the plant."""
    true = copy.copy(model)
    rigid = parameter_vector(model.robot_, armature=False, viscous=False, coulomb=False)
    drive = {"armature": np.asarray(pinocchio_model(plant).armature, dtype=float), "viscous": plant._viscous,
             "coulomb": 0.5 * (plant._coulomb_pos - plant._coulomb_neg),
             "coulomb_offset": 0.5 * (plant._coulomb_pos + plant._coulomb_neg)}
    pi = np.concatenate([rigid] + [drive[k] for k in drive if getattr(model, k)])
    true.base_parameters_ = model.base_.project(pi)
    true._set_weights()
    return true


def row(label: str, train: Dataset, test: Dataset, kinematics, plant, settings: dict) -> list[tuple[str, list]]:
    model = RigidBody(robot=kinematics, coulomb_offset=True, **settings).fit(train)
    result = torque_error(model, test, robot=plant)
    ours = result["torque_rel_rms_pct"] + [float(np.max(skill(model, test)))]
    floor = result["oracle_torque_rel_rms_pct"] + [float(np.max(skill(with_true_parameters(model, plant), test)))]
    return [(f"{label}: rigid-body", ours), (f"{label}: true model", floor)]


def table(title: str, rows: list[tuple[str, list]], n: int) -> str:
    header = ["pipeline"] + [f"q{j + 1} %" for j in range(n)] + ["skill (max)"]
    lines = [f"**{title}**", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for label, values in rows:
        cells = [f"{v:.2f}" for v in values[:n]] + [f"{values[n]:.3f}"]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def setup():
    """The plant (PUMA 560 with armature and friction), the model's robot (its URDF's
    kinematics only) and the two excitations (seed 0 fitted, seed 1 held out)."""
    plant = robots.puma560(friction=True)
    folder = Path(tempfile.mkdtemp(prefix="robodyn-friction-"))
    robots.urdf.to_urdf(robots.puma560(), folder / "puma560.urdf")
    kinematics = robots.from_urdf(folder / "puma560.urdf")
    excitations = [optimise_excitation(plant, paper_box(), harmonics=5, period=10.0, starts=2, time_budget=30.0,
                                       seed=seed)[0] for seed in (0, 1)]
    return plant, kinematics, excitations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="s of each log (default 60)")
    parser.add_argument("--quick", action="store_true", help="the target level only, no controller table")
    parser.add_argument("--out", help="also write the Markdown here")
    args = parser.parse_args()
    start = time.perf_counter()
    plant, kinematics, excitations = setup()

    def logs(controller) -> list[Dataset]:
        return [simulate(plant, e, controller, Tp=TP, T=args.duration, progress=False) for e in excitations]

    clean = logs(ComputedTorque(plant))
    rms = np.sqrt(np.mean(clean[1].tau ** 2, axis=0))
    out = [f"Plant: PUMA 560 with armature, viscous and asymmetric Coulomb friction; model: its URDF "
           f"kinematics only. Computed torque with the true model, {clean[0].N} samples per log at "
           f"{TP * 1e3:g} ms; RMS torque of the held-out log per joint (N·m): "
           + ", ".join(f"{v:.3g}" for v in rms) + ".", ""]
    levels = LEVELS[1:2] if args.quick else LEVELS
    for name, quantum, noise in levels:
        train, test = (measured(c, quantum, noise, seed) for seed, c in enumerate(clean))
        rows = [r for label, settings in PIPELINES for r in row(label, train, test, kinematics, plant, settings)]
        out += [table(f"Held-out torque error and skill, {name}", rows, plant.n), ""]
    train, test = (measured(c, *LEVELS[1][1:], seed) for seed, c in enumerate(clean))
    rows = [r for label, settings in ABLATION for r in row(label, train, test, kinematics, plant, settings)]
    out += [table(f"One idea at a time, {LEVELS[1][0]}", rows, plant.n), ""]
    if not args.quick:
        rows = []
        for cname, controller in (("sliding mode (saturation)", SlidingMode(plant, switching="saturation")),
                                  ("computed torque without friction", ComputedTorque(robots.puma560()))):
            train, test = (measured(c, *LEVELS[1][1:], seed) for seed, c in enumerate(logs(controller)))
            for label, settings in (PIPELINES[0], PIPELINES[3], PIPELINES[4]):
                rows += row(f"{cname}; {label}", train, test, kinematics, plant, settings)
        out += [table(f"Other controllers, {LEVELS[1][0]}", rows, plant.n), ""]
    out.append(f"(measured in {time.perf_counter() - start:.0f} s)")
    text = "\n".join(out)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
