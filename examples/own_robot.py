"""Identify your own robot: a URDF, a log, excite, train, validate, export, control.

Run:  python examples/own_robot.py [--keep DIR]

The README's walkthrough ("Identify your own robot") as a script: every step is the
``robodyn`` command a user types (printed before it runs), on files the script writes
itself into a temporary folder (or DIR with ``--keep``):

- ``arm.urdf``: "your robot", a 6-joint arm with joint limits (the PUMA 560's kinematics
  and link inertias under another name);
- the robot itself, which the URDF does not fully describe: motor inertia (armature),
  viscous and Coulomb friction at every joint, as real drives have;
- ``run.csv`` and ``held_out.csv``: two runs of it as a logger writes them (columns
  ``time,joint{i}_pos,joint{i}_effort``; an 18-bit encoder, 1 % torque noise, 10 µs of
  time-stamp jitter, 100 Hz).

It identifies the rigid-body model (kinematics from the URDF, every inertial, armature and
friction parameter from the log), validates it on the held-out log beside the true
model's floor, exports it as a URDF, and drives the robot under computed torque with the
identified model. It exits with status 1 if the held-out torque error is more than 2
percentage points above the true model's on any joint, or the identified model tracks
more than twice as badly as the true one (+0.01°). About a minute on two cores.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

import robodyn as rd
from robodyn.identification import load_trajectory
from robodyn.robots.urdf import to_urdf

#: What the URDF does not carry (per joint, SI): the robot's drives.
ARMATURE = "0.78,2.3,0.58,0.19,0.17,0.19"          # kg m^2
VISCOUS = "5.8,9.5,4.0,0.41,0.43,0.22"             # N m s/rad
COULOMB = "26,10,6.4,1.1,0.85,0.55"                # N m
PLANT = ["--armature", ARMATURE, "--viscous", VISCOUS, "--coulomb", COULOMB]
COLUMNS = "t=time,q=joint{i}_pos,tau=joint{i}_effort"
#: Joint limits written into the URDF, degrees (the union of the paper's Table 1 boxes).
LOWER_DEG = (-45, -90, -45, -100, -80, -90)
UPPER_DEG = (135, 45, 225, 110, 80, 190)


def robodyn(*args) -> str:
    """Run one robodyn command as a user would, print it and its output, return stdout."""
    words = ["robodyn", *map(str, args)]
    print("\n$ " + " ".join(shlex.quote(w) for w in words), flush=True)
    done = subprocess.run([sys.executable, "-m", "robodyn", *map(str, args)], capture_output=True, text=True)
    print(done.stdout.rstrip())
    if done.stderr.strip():
        print(done.stderr.rstrip())
    if done.returncode != 0:
        sys.exit(f"own_robot.py: robodyn {args[0]} failed with status {done.returncode}")
    return done.stdout


def write_urdf(path: Path) -> None:
    """The arm's URDF: the PUMA 560's links, renamed, with position limits."""
    root = ET.fromstring(to_urdf(rd.robots.puma560(motor_inertia=False)))
    root.set("name", "my_arm")
    joints = [j for j in root.iter("joint") if j.get("type") in ("revolute", "continuous")]
    for joint, lo, hi in zip(joints, LOWER_DEG, UPPER_DEG):
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="200", velocity="3")
        limit.set("lower", repr(float(np.deg2rad(lo))))
        limit.set("upper", repr(float(np.deg2rad(hi))))
    path.write_text(ET.tostring(root, encoding="unicode"))


def write_log(run: Path, log: Path, seed: int) -> None:
    """A simulated run as a logger writes it: its own column names, noisy torque, jittery stamps."""
    data = rd.load_dataset(run)
    rng = np.random.default_rng(seed)
    tau = data.tau + 0.01 * data.tau.std(axis=0) * rng.standard_normal(data.tau.shape)
    t = data.t + rng.uniform(-1e-5, 1e-5, data.N)
    n = data.n
    header = ",".join(["time"] + [f"joint{i}_pos" for i in range(1, n + 1)]
                      + [f"joint{i}_effort" for i in range(1, n + 1)])
    np.savetxt(log, np.column_stack([t, data.q, tau]), delimiter=",", header=header, comments="", fmt="%.10g")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", type=Path, help="write the files here instead of a temporary folder")
    args = parser.parse_args()
    folder = args.keep or Path(tempfile.mkdtemp(prefix="robodyn-own-robot-"))
    folder.mkdir(parents=True, exist_ok=True)
    f = {name: folder / name for name in ("arm.urdf", "traj.json", "held_traj.json", "run.npz", "held_run.npz",
                                          "run.csv", "held_out.csv", "model.npz", "scores.json",
                                          "identified.urdf")}
    write_urdf(f["arm.urdf"])
    print(f"files in {folder}")

    # 1. excitations inside the URDF's joint limits: one to identify on, one to validate on
    for seed, out in ((0, f["traj.json"]), (1, f["held_traj.json"])):
        robodyn("excite", "--robot", f["arm.urdf"], "--seed", seed, "--starts", 4, "--time-budget", 20,
                "--out", out)
    # 2. the robot runs them (here simulated, with the drives the URDF lacks, an 18-bit
    #    encoder); the logger's files get 1 % torque noise and 10 µs of stamp jitter
    quantum_deg = 360 / 2**18
    for traj, run, log, seed in ((f["traj.json"], f["run.npz"], f["run.csv"], 0),
                                 (f["held_traj.json"], f["held_run.npz"], f["held_out.csv"], 1)):
        robodyn("simulate", "--robot", f["arm.urdf"], *PLANT, "--trajectory", traj, "--duration", 20,
                "--controller", "smc-sat", "--quantum-deg", quantum_deg, "--seed", seed, "--out", run)
        write_log(run, log, seed)
    # 3. identify: kinematics from the URDF, the rest from the log
    robodyn("train", "--model", "rigid-body", "--robot", f["arm.urdf"], "--data", f["run.csv"],
            "--columns", COLUMNS, "--resample", 0.01, "--filter", "butterworth", "--coulomb-column", "window",
            "--weighting", "wls", "--discretisation", "zoh", "--out", f["model.npz"])
    # 4. validate on the held-out log, beside the true robot's floor through the same pipeline
    robodyn("evaluate", "--model", f["model.npz"], "--data", f["held_out.csv"], "--columns", COLUMNS,
            "--resample", 0.01, "--robot", f["arm.urdf"], *PLANT, "--no-free-run", "--json", f["scores.json"])
    scores = json.loads(f["scores.json"].read_text())
    ours = np.asarray(scores["torque_rel_rms_pct"])
    floor = np.asarray(scores["torque"]["oracle_torque_rel_rms_pct"])
    # 5. export the identified parameters into a URDF
    robodyn("export", "--model", f["model.npz"], "--urdf", f["arm.urdf"], "--out", f["identified.urdf"])
    # 6. computed torque on the robot with the identified model, beside the true model
    plant = rd.robots.from_urdf(f["arm.urdf"], motor_inertia=[float(v) for v in ARMATURE.split(",")],
                                viscous=[float(v) for v in VISCOUS.split(",")],
                                coulomb=[float(v) for v in COULOMB.split(",")])
    model = rd.load_model(f["model.npz"])
    reference = load_trajectory(f["held_traj.json"])
    tracking = {}
    for label, controller_model in (("true model", plant), ("identified model", model)):
        run = rd.simulate(plant, reference, rd.ComputedTorque(controller_model), T=10.0, progress=False)
        tracking[label] = np.rad2deg(np.abs(run.q - reference.evaluate(run.t)[0]).max(axis=0))

    print("\nheld-out torque error per joint (%):")
    print("  identified model: " + " ".join(f"{v:6.2f}" for v in ours))
    print("  true model floor: " + " ".join(f"{v:6.2f}" for v in floor))
    for label, error in tracking.items():
        print(f"computed torque with the {label}: max tracking error " + " ".join(f"{v:.4f}" for v in error) + " deg")
    ok = bool(np.all(ours <= floor + 2.0)) and bool(
        np.max(tracking["identified model"]) <= 2 * np.max(tracking["true model"]) + 0.01)
    print("OK: the identified model is within reach of the true one" if ok else "FAILED: see the numbers above")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
