"""The Stäubli TX40 files of figaroh-examples as one joint-side log that robodyn reads.

Run on demand (never downloads; the two files are arguments)::

    python benchmarks/tx40_joint_log.py --positions pos_read_data.csv --currents curr_data.csv \\
        --out tx40.csv

The repository thanhndv212/figaroh-examples (Apache-2.0) records a TX40's motor positions
(rad) and motor currents (A), 6 joints, 45 000 rows each, no time column; its configuration
gives the period (0.2 ms), the reduction ratios (32, 32, 45, −48, 45, 32) and a coupled wrist:
motor 6 turns joint 6 and joint 5, so that motor 6's angle is r₆ (q₅ + q₆) and joint 5's
torque takes r₆ i₆ besides r₅ i₅. robodyn models no transmission, so this script does what a
user does for such a robot before identification: joint angles q = R⁻¹ θ (with joint 2 and
joint 3 shifted by −π/2 and +π/2 to the URDF's zero), joint-side efforts τ = T i. The efforts are
left in the currents' units (A times the ratio): the motors' torque constants are not in the
files, and robodyn's consistent fit identifies one gain per joint. Joint 5's torque also
holds motor 6's own friction and inertia through the coupling, which no column of robodyn's
model carries; ``docs/real_robots.md`` scores the four joints without coupling.

Written: ``t`` (k · 0.2 ms), ``q1..q6`` (rad), ``tau1..tau6`` (A, joint side). Without ``t``
(``--no-time``) the log is what the files are, and ``robodyn train --sample-period 0.0002``
reads it.
"""

from __future__ import annotations

import argparse

import numpy as np

#: Reduction ratios (motor turns per joint turn) of the TX40, from figaroh-examples' configuration.
RATIOS = np.array([32.0, 32.0, 45.0, -48.0, 45.0, 32.0])
#: The period of the logs, s (the configuration's ``ts``).
PERIOD = 0.0002


def motor_to_joint(theta: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (N, 6) rad and joint-side efforts (N, 6) from motor angles and currents."""
    R = np.diag(RATIOS)
    R[5, 4] = RATIOS[5]  # motor 6 also turns with joint 5
    q = np.linalg.solve(R, theta.T).T
    q[:, 1] -= np.pi / 2
    q[:, 2] += np.pi / 2
    T = np.diag(RATIOS)
    T[4, 5] = RATIOS[5]  # and its torque reaches joint 5
    return q, current @ T.T


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--positions", required=True, help="pos_read_data.csv (motor angles, rad)")
    parser.add_argument("--currents", required=True, help="curr_data.csv (motor currents, A)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--no-time", action="store_true", help="write no t column (read with --sample-period)")
    args = parser.parse_args()
    theta = np.loadtxt(args.positions, delimiter=",", skiprows=1)
    current = np.loadtxt(args.currents, delimiter=",", skiprows=1)
    if theta.shape != current.shape or theta.ndim != 2 or theta.shape[1] != 6:
        raise SystemExit(f"tx40_joint_log: the files hold {theta.shape} and {current.shape} values; "
                         "fix: give the TX40's two files of 6 columns and equal rows")
    q, tau = motor_to_joint(theta, current)
    names = [f"q{i}" for i in range(1, 7)] + [f"tau{i}" for i in range(1, 7)]
    table = np.column_stack([q, tau])
    if not args.no_time:
        names, table = ["t"] + names, np.column_stack([np.arange(len(q)) * PERIOD, table])
    np.savetxt(args.out, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    print(f"wrote {args.out}: {len(q)} rows, {len(q) * PERIOD:g} s")


if __name__ == "__main__":
    main()
