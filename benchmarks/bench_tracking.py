"""How closely real arms track an excitation under robodyn's default controllers.

Run on demand (not part of the test suite)::

    pip install example-robot-data          # 131 MB; not a robodyn dependency
    OMP_NUM_THREADS=1 python benchmarks/bench_tracking.py [--budget S] [--armature A]

For each arm whose URDF is installed (``rtb-data``, a test extra, and the pip package
``example-robot-data``; an arm whose file is absent or has no inertial data is skipped with
a message), this script

1. loads the URDF without its meshes (Panda: fingers locked; SO-100: gripper locked),
2. optimises a 10 s Fourier excitation inside the joint limits (±π for a joint without
   limits), |q̇| ≤ 2 rad/s, |q̈| ≤ 10 rad/s², 5 harmonics, 2 starts, seed 0
   (``robodyn.identification.optimise_excitation`` with a small time budget),
3. simulates 10 s at Tp = 10 ms with the plant as the controller's model under the default
   ``smc-sat``, ``smc-sign`` and ``computed-torque`` controllers, and under the previous
   fixed sliding-mode defaults (the PUMA 560's gains for every 6-joint arm, Λ = 10, K = 1,
   φ = 0.05 otherwise) as the named peer,

and prints a table of each run's max |q − q_d| in degrees (and the joint). Nothing here
asserts; the numbers depend on the excitation (seeded) and not on the machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from robodyn import robots
from robodyn.control import ComputedTorque, SlidingMode
from robodyn.errors import RobodynError
from robodyn.identification import ExcitationLimits, optimise_excitation
from robodyn.simulation import TRACKING_TOLERANCE_DEG, simulate, tracking_error_deg

#: (label, data set, path inside it, from_urdf settings)
ARMS = [
    ("KUKA KR16", "rtb-data", "kuka_description/kuka_kr16/urdf/kr16_2.urdf", {}),
    ("KUKA LBR iiwa 14", "rtb-data", "kuka_description/kuka_lbr_iiwa/urdf/lbr_iiwa_14_r820.urdf", {}),
    ("ABB IRB 140", "rtb-data", "abb_irb140_description/urdf/irb140.urdf", {}),
    ("PUMA 560 (URDF)", "rtb-data", "unimation_puma560_description/urdf/puma560_robot.urdf", {}),
    ("UR5", "example-robot-data", "ur_description/urdf/ur5_robot.urdf", {}),
    ("UR10", "example-robot-data", "ur_description/urdf/ur10_robot.urdf", {}),
    ("Franka Panda, fingers locked", "example-robot-data", "panda_description/urdf/panda.urdf",
     {"joints": [f"panda_joint{i}" for i in range(1, 8)]}),
    ("Kinova (j2s6s200)", "example-robot-data", "kinova_description/robots/kinova.urdf", {}),
    ("SO-100, gripper locked", "example-robot-data", "so_arm_description/urdf/so100.urdf",
     {"locked": {"gripper": 0.0}}),
]


def data_folder(source: str) -> Path | None:
    """Where an installed data set keeps its robot descriptions, or None."""
    if source == "rtb-data":
        try:
            import rtbdata
        except ImportError:
            return None
        return Path(rtbdata.__file__).resolve().parent / "xacro"
    for entry in sys.path:
        folder = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if folder.is_dir():
            return folder
    return None


def box(robot, qd_max: float = 2.0, qdd_max: float = 10.0) -> ExcitationLimits:
    """The joint limits of the URDF, ±π where a joint has none."""
    lo, hi = np.array(robot.model.lowerPositionLimit), np.array(robot.model.upperPositionLimit)
    bounded = np.isfinite(lo) & np.isfinite(hi) & (np.abs(lo) < 1e300) & (np.abs(hi) < 1e300)
    lo, hi = np.where(bounded, lo, -np.pi), np.where(bounded, hi, np.pi)
    n = robot.n
    return ExcitationLimits(q_min=tuple(lo), q_max=tuple(hi), qd_max=(qd_max,) * n, qdd_max=(qdd_max,) * n)


def previous_defaults(robot, switching: str) -> SlidingMode:
    """The sliding-mode defaults before the gains scaled with the robot."""
    if robot.n == 6:
        return SlidingMode(robot, switching=switching, lam=10.0, K=[4.0, 4.0, 2.0, 0.2, 0.2, 0.2], boundary=0.05)
    return SlidingMode(robot, switching=switching, lam=10.0, K=1.0, boundary=0.05)


def worst(robot, trajectory, controller) -> str:
    try:
        data = simulate(robot, trajectory, controller, T=10.0, progress=False)
    except RobodynError as exc:
        return f"fails ({str(exc)[:30]})"
    error = tracking_error_deg(data, trajectory)
    j = int(np.argmax(error))
    mark = "" if error[j] <= TRACKING_TOLERANCE_DEG else " ✗"
    return f"{error[j]:.3f} (j{j + 1}){mark}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=float, default=20.0, help="excitation time budget per arm, s (default 20)")
    parser.add_argument("--armature", type=float, default=None,
                        help="give every joint this motor inertia, kg m^2 (default: the URDF's, none)")
    args = parser.parse_args()

    header = ("| arm | n | cond | smc-sat | smc-sign | computed-torque | previous smc-sat | previous smc-sign |\n"
              "|---|---|---|---|---|---|---|---|")
    rows = []
    for label, source, relative, settings in ARMS:
        folder = data_folder(source)
        if folder is None or not (folder / relative).is_file():
            print(f"skip {label}: {relative} not found (install {source})", flush=True)
            continue
        if args.armature is not None:
            settings = {**settings, "motor_inertia": args.armature}
        try:
            robot = robots.from_urdf(folder / relative, **settings)
        except RobodynError as exc:
            print(f"skip {label}: {str(exc).split(': ', 1)[-1][:120]}", flush=True)
            continue
        started = time.perf_counter()
        trajectory, info = optimise_excitation(robot, box(robot), harmonics=5, period=10.0, starts=2, seed=0,
                                               time_budget=args.budget)
        cells = [worst(robot, trajectory, SlidingMode(robot, switching="saturation")),
                 worst(robot, trajectory, SlidingMode(robot, switching="sign")),
                 worst(robot, trajectory, ComputedTorque(robot)),
                 worst(robot, trajectory, previous_defaults(robot, "saturation")),
                 worst(robot, trajectory, previous_defaults(robot, "sign"))]
        rows.append(f"| {label} | {robot.n} | {info.condition_number:.3g} | " + " | ".join(cells) + " |")
        print(f"done {label} in {time.perf_counter() - started:.1f} s", flush=True)
    suffix = "" if args.armature is None else f", armature {args.armature:g} kg m^2 on every joint"
    print(f"\nmax |q - q_d| over 10 s, degrees (joint); ✗: above {TRACKING_TOLERANCE_DEG:g} deg{suffix}\n")
    print(header)
    print("\n".join(rows))


if __name__ == "__main__":
    main()
