"""The verbs that make motion: ``simulate`` (a dataset from a reference) and ``excite``
(excitation trajectories: one optimised, or many short random episodes).

Units: SI and radians inside; the box options of ``excite`` in degrees (they say so).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import SettingsError
from .common import check_output, refuse_same, robot_from_spec
from .robot import add_robot_options, warn_tracking
from .values import integer, nonnegative_float, positive_float

__all__ = ["add_excite_parser", "add_simulate_parser", "cmd_excite", "cmd_simulate"]

ROBOT_HELP = "the robot: puma560, planar2 or the path of a URDF file (.urdf; default puma560)"


def add_simulate_parser(sub) -> argparse.ArgumentParser:
    """The ``simulate`` verb and its options."""
    sim = sub.add_parser("simulate", help="simulate a robot along a reference trajectory; write a dataset")
    reference = sim.add_mutually_exclusive_group(required=True)
    reference.add_argument("--preset", choices=["paper-test", "paper-train"], help="the paper's Table 1 trajectories")
    reference.add_argument("--trajectory", help="a Fourier excitation written by 'robodyn excite' (.json)")
    sim.add_argument("--duration", type=positive_float, default=None,
                     help="simulated time, s (default: 10 s for a preset, one period for --trajectory)")
    sim.add_argument("--robot", default="puma560", help=ROBOT_HELP)
    add_robot_options(sim)
    sim.add_argument("--controller", default="smc-sign", choices=["smc-sign", "smc-sat", "computed-torque"],
                     help="smc-sign: classic chattering sliding mode (default); smc-sat: boundary layer")
    sim.add_argument("--seed", type=integer(0, 2**32 - 1), default=0, help="seed of the measurement noise (default 0)")
    sim.add_argument("--noise-deg", type=nonnegative_float, default=0.0,
                     help="std of Gaussian noise on recorded q, degrees (default 0)")
    sim.add_argument("--quantum-deg", type=nonnegative_float, default=0.0,
                     help="encoder resolution of recorded q, degrees (default 0: off)")
    sim.add_argument("--friction", action="store_true", help="switch the plant's joint friction on")
    sim.add_argument("--out", required=True, help="dataset file, .npz or .csv")
    sim.add_argument("--plot", help="figure of trajectories and torques, .png")
    return sim


def add_excite_parser(sub) -> argparse.ArgumentParser:
    """The ``excite`` verb and its options."""
    ex = sub.add_parser("excite", help="optimise a periodic Fourier excitation for identification; write TRAJ.json")
    ex.add_argument("--robot", default="puma560", help=ROBOT_HELP)
    add_robot_options(ex)
    ex.add_argument("--harmonics", type=integer(1, 50), default=None,
                    help="count of harmonics L per joint (default 5; 3 with --episodes)")
    ex.add_argument("--period", type=positive_float, default=None,
                    help="period of the excitation, s (default 10; 2 with --episodes)")
    ex.add_argument("--episodes", type=integer(1, 10_000), default=1,
                    help="count of episodes: 1 (default) one optimised excitation; K > 1: K short random excitations across the "
                         "box, one episode each (data for the neural kinds)")
    ex.add_argument("--intensity-min", type=positive_float, default=None,
                    help="with --episodes: the least share of the speed and acceleration limits an episode uses "
                         "(each draws one in [this, 1]; default 0.15)")
    ex.add_argument("--seed", type=integer(0, 2**32 - 1), default=0, help="seed of the random starts (default 0)")
    ex.add_argument("--starts", type=integer(1, 1000), default=None,
                    help="optimiser starts; they decide the result with --seed (default 8; not with --episodes)")
    ex.add_argument("--time-budget", type=positive_float, default=None,
                    help="wall time limit of the optimiser, s (default: none). A limit makes the result depend "
                         "on the machine's speed and load (how many starts finish); not with --episodes")
    ex.add_argument("--qd-max", type=positive_float, default=2.0, help="joint speed limit, rad/s (default 2)")
    ex.add_argument("--qdd-max", type=positive_float, default=10.0,
                    help="joint acceleration limit, rad/s^2 (default 10)")
    ex.add_argument("--q-min-deg", type=float, nargs="+", help="position box, lower ends, degrees (one per joint)")
    ex.add_argument("--q-max-deg", type=float, nargs="+", help="position box, upper ends, degrees (one per joint)")
    ex.add_argument("--out", required=True, help="trajectory file, .json")
    return ex


def _reference(args, robot):
    """The reference trajectory and the simulated duration (s) of ``simulate``."""
    if args.preset:
        from ..paper import DURATION, preset_trajectory  # deferred: numpy, kept out of the CLI's start

        return preset_trajectory(args.preset), args.duration or DURATION, args.preset
    from ..identification import load_trajectories  # deferred: numpy, kept out of the CLI's start

    trajectories = load_trajectories(args.trajectory)
    if len(trajectories) > 1:
        return trajectories, args.duration, Path(args.trajectory).name
    return trajectories[0], args.duration or trajectories[0].period, Path(args.trajectory).name


def cmd_simulate(args) -> None:

    from ..control import controller_from_name  # deferred: numpy, kept out of the CLI's start
    from ..data import check_output_path  # deferred: numpy, kept out of the CLI's start
    from ..paper import TP  # deferred: numpy, kept out of the CLI's start
    from ..simulation import simulate  # deferred: numpy, kept out of the CLI's start

    check_output_path(args.out)
    if args.plot:
        check_output(args.plot, (".png",), "figures", args.out)
    if args.trajectory:
        refuse_same(args.out, args.trajectory)
    robot = robot_from_spec(args, friction=True) if args.friction else robot_from_spec(args)
    trajectory, duration, label = _reference(args, robot)
    if isinstance(trajectory, list):
        return _simulate_episodes(args, robot, trajectory, duration, label)
    _check_joints(trajectory.n, robot, args, label)
    # The controller's model is the plant's, friction included: without its friction the
    # PUMA's Coulomb torques (~25 N·m at joint 1) stall it far from the reference.
    controller = controller_from_name(args.controller, robot)
    measurement = _measurement(args, args.seed)
    meta = {"controller_name": args.controller, "seed": args.seed}
    meta["preset" if args.preset else "trajectory_file"] = label
    dataset = simulate(robot, trajectory, controller, Tp=TP, T=duration, measurement=measurement, meta=meta)
    dataset.save(args.out)
    if args.plot:
        from ..reproduction.report import plot_dataset  # deferred: numpy, kept out of the CLI's start

        plot_dataset(dataset, trajectory, args.plot, title=f"{label}, {args.controller}")
    print(f"wrote {args.out}: {dataset.N} samples, {dataset.n} joints, Tp = {dataset.Tp:g} s")
    warn_tracking(dataset, robot, args.controller)


def _check_joints(n: int, robot, args, label: str) -> None:
    if n != robot.n:
        raise SettingsError(f"the trajectory {label!r} is for a {n}-joint robot but robot {args.robot[:60]!r} has "
                            f"{robot.n} joints; fix: use a trajectory made for this robot ('robodyn excite --robot ...')")


def _measurement(args, seed):
    """The recorded q's noise and quantisation of ``--noise-deg``/``--quantum-deg`` (None: exact)."""
    import numpy as np  # deferred: numpy, kept out of the CLI's start

    from ..simulation import Measurement  # deferred: numpy, kept out of the CLI's start

    if not (args.noise_deg or args.quantum_deg):
        return None
    return Measurement(noise_std=np.deg2rad(args.noise_deg), quantum=np.deg2rad(args.quantum_deg), seed=seed)


def _simulate_episodes(args, robot, trajectories: list, duration, label: str) -> None:
    """``simulate`` of an episode set: each episode from its own reference, joined into one
    dataset whose meta keeps the boundaries (``robodyn.data.join_episodes``)."""

    from ..control import controller_from_name  # deferred: numpy, kept out of the CLI's start
    from ..data import join_episodes  # deferred: numpy, kept out of the CLI's start
    from ..paper import TP  # deferred: numpy, kept out of the CLI's start
    from ..parallel import cli_n_jobs, parallel_map  # deferred: numpy, kept out of the CLI's start
    from ..progress import progress_bar  # deferred: tqdm (robodyn.progress), only for this verb
    from ..simulation import simulate  # deferred: numpy, kept out of the CLI's start

    _check_joints(trajectories[0].n, robot, args, label)
    if args.plot:
        raise SettingsError("--plot draws one reference; fix: drop --plot for an episode set "
                            "(or simulate one episode's trajectory file)")
    controller = controller_from_name(args.controller, robot)

    def run(index: int):
        measurement = _measurement(args, [args.seed, index])
        trajectory = trajectories[index]
        meta = {"controller_name": args.controller, "seed": args.seed, "trajectory_file": label,
                "trajectory_episode": index}
        return simulate(robot, trajectory, controller, Tp=TP, T=duration or trajectory.period,
                        measurement=measurement, meta=meta, progress=False)

    with progress_bar(total=len(trajectories), desc="simulate", unit="episode", leave=False, disable=None) as bar:
        episodes = parallel_map(run, range(len(trajectories)), n_jobs=cli_n_jobs(),
                                poll=lambda k: bar.update(k - bar.n))
    dataset = join_episodes(episodes)
    dataset.save(args.out)
    print(f"wrote {args.out}: {len(episodes)} episodes, {dataset.N} samples in all, {dataset.n} joints, "
          f"Tp = {dataset.Tp:g} s")
    warn_tracking(list(episodes), robot, args.controller)


def _excitation_limits(args, robot):
    import numpy as np  # deferred: numpy, kept out of the CLI's start

    from ..identification import ExcitationLimits, limits_from_robot, paper_box  # deferred: numpy, kept out of the CLI's start

    if (args.q_min_deg is None) != (args.q_max_deg is None):
        raise SettingsError("--q-min-deg and --q-max-deg go together; fix: give both, one value per joint")
    if args.q_min_deg is not None:
        for name, values in (("--q-min-deg", args.q_min_deg), ("--q-max-deg", args.q_max_deg)):
            if len(values) != robot.n:
                raise SettingsError(f"{name} has {len(values)} values but the robot has {robot.n} joints; "
                                    "fix: give one value per joint, in degrees")
        for j, (lo, hi) in enumerate(zip(args.q_min_deg, args.q_max_deg)):
            if not hi > lo:
                raise SettingsError(f"--q-max-deg for joint {j + 1} ({hi:g}°) is not above --q-min-deg ({lo:g}°); "
                                    "fix: give each joint a box with upper end > lower end")
        return ExcitationLimits(q_min=tuple(np.deg2rad(args.q_min_deg)), q_max=tuple(np.deg2rad(args.q_max_deg)),
                                qd_max=(args.qd_max,) * robot.n, qdd_max=(args.qdd_max,) * robot.n)
    if args.robot == "puma560":
        # the union of the paper's Table 1 boxes (the PUMA model carries no joint limits)
        return paper_box(qd_max=args.qd_max, qdd_max=args.qdd_max)
    try:
        return limits_from_robot(robot, qd_max=args.qd_max, qdd_max=args.qdd_max)
    except SettingsError as exc:
        if "no finite position limits" not in str(exc):
            raise
        raise SettingsError(f"robot {args.robot[:60]!r} has joints without position limits; fix: pass a box with "
                            "--q-min-deg and --q-max-deg (one value per joint, degrees)") from None


def _excite_episodes(args, robot, limits) -> None:
    from ..identification import episode_excitations, save_episodes  # deferred: numpy, kept out of the CLI's start
    from ..identification.coverage import episodes_condition_number  # deferred: numpy, kept out of the CLI's start

    if args.starts is not None or args.time_budget is not None:
        raise SettingsError("--starts and --time-budget set the optimiser, and --episodes makes random "
                            "excitations without one; fix: drop them")
    args.intensity_min = 0.15 if args.intensity_min is None else args.intensity_min
    if not args.intensity_min <= 1:
        raise SettingsError(f"--intensity-min {args.intensity_min:g} is above 1; fix: give a share in (0, 1]")
    started = time.perf_counter()
    period, harmonics = args.period or 2.0, args.harmonics or 3
    trajectories = episode_excitations(limits, args.episodes, period, seed=args.seed, harmonics=harmonics,
                                       intensity_min=args.intensity_min)
    # how well the set identifies the rigid body, all episodes' regressors stacked
    cond = episodes_condition_number(robot, trajectories, limits)
    save_episodes(trajectories, args.out, seed=args.seed, harmonics=harmonics, period=period,
                  intensity_min=args.intensity_min, robot=robot.describe(), limits=limits.describe(),
                  condition_number=cond, matrix="base regressor (rigid body, armature, viscous, Coulomb "
                  "columns) of all episodes stacked, SI units, no column scaling, 200 samples per episode")
    print(f"wrote {args.out}: {args.episodes} random episodes of {period:g} s ({args.episodes * period:g} s of "
          f"motion, {harmonics} harmonics, seed {args.seed}); condition number of the stacked base regressor "
          f"{cond:.4g}; {time.perf_counter() - started:.1f} s")


def cmd_excite(args) -> None:
    from ..identification import optimise_excitation, save_trajectory  # deferred: numpy, kept out of the CLI's start
    from ..identification.excitation import DEFAULT_STARTS  # deferred: numpy, kept out of the CLI's start
    from ..progress import progress_bar  # deferred: tqdm (robodyn.progress), only for this verb

    check_output(args.out, (".json",), "trajectories")
    robot = robot_from_spec(args)
    limits = _excitation_limits(args, robot)
    if args.episodes > 1:
        return _excite_episodes(args, robot, limits)
    if args.intensity_min is not None:
        raise SettingsError("--intensity-min applies to --episodes K (K > 1); fix: drop it, or ask for episodes")
    args.period, args.harmonics = args.period or 10.0, args.harmonics or 5
    args.starts = DEFAULT_STARTS if args.starts is None else args.starts
    with progress_bar(total=args.starts, desc="excite", unit="start", leave=False, disable=None) as bar:
        def advance(done, total, best):
            bar.update(done - bar.n)
            bar.set_postfix(cond=f"{best:.3g}")

        trajectory, info = optimise_excitation(robot, limits, harmonics=args.harmonics, period=args.period,
                                               starts=args.starts, seed=args.seed,
                                               time_budget=args.time_budget, progress=advance)
    save_trajectory(trajectory, args.out, condition_number=info.condition_number, robot=robot.describe(),
                    limits=limits.describe(), seed=args.seed,
                    matrix="base regressor (rigid body, armature, viscous, Coulomb columns), SI units, "
                           "no column scaling, 1000 samples per period")
    if info.condition_number > 1e3:
        print(f"robodyn: warning: the condition number {info.condition_number:.3g} is high: the limits leave the "
              "robot little room to move; widen the box or raise --qd-max/--qdd-max", file=sys.stderr)
    print(f"wrote {args.out}: condition number {info.condition_number:.4g} of the base regressor "
          f"({info.base.rank} base parameters; the start was {info.start_condition_number:.4g}), "
          f"{len(info.starts)} starts in {info.wall_time:.1f} s ({info.reason})")
