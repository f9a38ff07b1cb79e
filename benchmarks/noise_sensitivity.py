"""How much encoder and torque noise cost the TRUE model's torque error, and what filtering buys.

Run on demand (about a minute on one core), not in the test suite::

    python benchmarks/noise_sensitivity.py [--duration 60] [--seed 0] [--out table.md]

Set-up: the PUMA 560 with motor inertia and friction (``puma560(friction=True)``) tracks
an optimised Fourier excitation (``optimise_excitation``: 5 harmonics, period 10 s, two
starts) under computed torque with the true model, sampled at 100 Hz (Tp = 10 ms) for
`duration` s. The log is then made realistic: q quantised to 2π/2¹⁸ rad (an 18-bit
encoder; ``Measurement(quantum=...)``) and white Gaussian noise of 1 % of each joint's
RMS torque added to τ.

Figure: the true model's relative torque error per joint, ``100·‖τ̂ − τ‖/‖τ‖`` %, with
``τ̂ = M(q) γ + C(q, q̇) q̇ + G(q) + F(q̇)`` (``robot.inverse_dynamics``) evaluated on the
signals of :func:`robodyn.signals.filtering.filtered_signals` (q(k), the discretisation's q̇(k),
γ(k)), and τ the discretisation's torque input from the same pipeline (what a fit would
be asked to match). A second table compares τ̂ with the noise-free torque instead, to
show that the filter does not just hide the torque noise. Rows: the noise-free log (the
discretisation's own error), no filter, Butterworth (order 4, forward-backward) at
several cut-offs, Savitzky–Golay (degree 3) at several cut-offs; each for the "paper" and
"zoh" discretisations. Where ``robodyn.models.rigid_body`` exists, the rigid-body
least-squares model is fitted on the first 70 % of the noisy log through the same filter
and its torque error is measured on the last 30 %.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from robodyn import robots
from robodyn.control import ComputedTorque
from robodyn.data import Dataset
from robodyn.signals.discretisation import torque_input
from robodyn.signals.filtering import FilterSettings, filtered_signals, smooth
from robodyn.identification import optimise_excitation, paper_box
from robodyn.simulation import Measurement, simulate

TP = 0.01
QUANTUM = 2 * np.pi / 2**18
TORQUE_NOISE = 0.01


def settings_grid() -> list[tuple[str, FilterSettings]]:
    rows = [("none", FilterSettings())]
    rows += [(f"Butterworth {fc:g} Hz", FilterSettings("butterworth", cutoff_hz=fc)) for fc in (5, 10, 15, 20)]
    rows += [(f"Savitzky–Golay {fc:g} Hz (window {FilterSettings('savgol', cutoff_hz=fc).resolve(TP).window})",
              FilterSettings("savgol", cutoff_hz=fc)) for fc in (5, 10, 15)]
    return rows


def rel_error(tau_hat: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """100·‖τ̂_j − τ_j‖/‖τ_j‖ per joint, %."""
    return 100.0 * np.linalg.norm(tau_hat - tau, axis=0) / np.linalg.norm(tau, axis=0)


def true_model_errors(robot, noisy: Dataset, clean: Dataset, settings: FilterSettings, d: str):
    q, qd, gamma, tau = filtered_signals(noisy, settings, d)
    tau_hat = robot.inverse_dynamics(q, qd, gamma)
    return rel_error(tau_hat, tau), rel_error(tau_hat, torque_input(clean.tau, d))


def rigid_body_error(robot, noisy: Dataset, settings: FilterSettings, d: str) -> np.ndarray | None:
    try:
        from robodyn.models.rigid_body import RigidBody
    except ImportError:
        return None
    cut = int(0.7 * noisy.N)
    train, test = noisy.slice(0, cut), noisy.slice(cut, None)
    if settings.kind != "none":  # the fit forms its own differences: hand it filtered q and τ
        train = Dataset(train.t, smooth(train.q, TP, settings), smooth(train.tau, TP, settings))
    model = RigidBody(robot=robot, discretisation=d).fit(train)
    q, qd, gamma, tau = filtered_signals(test, settings, d)
    tau_hat = np.einsum("kij,kj->ki", model.inertia(q), gamma) + model.bias(q, qd)
    return rel_error(tau_hat, tau)


def table(title: str, header: list[str], rows: list[tuple[str, np.ndarray]]) -> str:
    lines = [f"**{title}**", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for label, values in rows:
        lines.append(f"| {label} | " + " | ".join(f"{v:.2f}" for v in values) + " |")
    return "\n".join(lines)


def study(friction: bool, trajectory, info, args) -> str:
    """The tables for one robot variant (friction on or off), as Markdown."""
    robot = robots.puma560(friction=friction)
    clean = simulate(robot, trajectory, ComputedTorque(robot), Tp=TP, T=args.duration, progress=False)
    quantised = Measurement(quantum=QUANTUM).apply(clean.q)
    rng = np.random.default_rng(args.seed)
    tau_rms = np.sqrt(np.mean(clean.tau**2, axis=0))
    noisy_tau = clean.tau + rng.normal(0.0, TORQUE_NOISE, clean.tau.shape) * tau_rms
    noisy = Dataset(clean.t, quantised, noisy_tau)
    header = ["signals"] + [f"q{j + 1}" for j in range(robot.n)]
    what = "with friction" if friction else "without friction"
    out = [f"### PUMA 560 {what}, Tp = {TP * 1e3:g} ms", "",
           f"Motor inertia on, {'Coulomb and viscous friction on' if friction else 'no friction'}; "
           f"optimised excitation (cond {info.condition_number:.1f}), computed torque, {clean.N} "
           f"samples; q quantised to 2π/2¹⁸ rad, τ + {TORQUE_NOISE * 100:g} % RMS white noise. RMS "
           "torque per joint (N·m): " + ", ".join(f"{v:.3g}" for v in tau_rms) + ".", ""]
    for d in ("paper", "zoh"):
        floor = true_model_errors(robot, clean, clean, FilterSettings(), d)[0]
        vs_pipeline = [("noise-free log, no filter", floor)]
        vs_clean = [("noise-free log, no filter", floor)]
        for label, settings in settings_grid():
            a, b = true_model_errors(robot, noisy, clean, settings, d)
            vs_pipeline.append((label, a))
            vs_clean.append((label, b))
        vs_pipeline += [(f"rigid-body LS, {label} (fit 70 %, test 30 %)", err) for label, settings in
                        (("none", FilterSettings()), ("Butterworth 10 Hz", FilterSettings("butterworth", cutoff_hz=10)))
                        if (err := rigid_body_error(robot, noisy, settings, d)) is not None]
        out += [table(f'"{d}": torque error % against the pipeline\'s τ', header, vs_pipeline), ""]
        if d == "zoh":
            out += [table(f'"{d}": torque error % of the same τ̂ against the noise-free τ', header,
                          vs_clean), ""]
    return "\n".join(out)


def main() -> None:
    global TP
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="s of log (default 60)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tp", type=float, default=TP, help="sampling period, s (default 0.01)")
    parser.add_argument("--friction", choices=("off", "on", "both"), default="both")
    parser.add_argument("--out", help="also write the Markdown here")
    args = parser.parse_args()
    TP = args.tp
    start = time.perf_counter()
    trajectory, info = optimise_excitation(robots.puma560(friction=True), paper_box(), harmonics=5,
                                           period=10.0, starts=2, time_budget=30.0, seed=args.seed)
    variants = {"off": [False], "on": [True], "both": [False, True]}[args.friction]
    text = "\n".join(study(friction, trajectory, info, args) for friction in variants)
    text += f"\n(measured in {time.perf_counter() - start:.0f} s; seed {args.seed})"
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    sys.exit(main())
