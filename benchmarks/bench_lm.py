"""Time robodyn's Levenberg-Marquardt against MINPACK and a straightforward NumPy LM.

Run on demand (not part of the test suite)::

    python benchmarks/bench_lm.py [--epochs E] [--quick]

One run measures, on the paper's NIIM problem (PUMA 560 ``paper-train``, 6 joints,
P = 131 weights per joint, N = 998 patterns) from the same initial weights (Nguyen-Widrow,
seed 0):

1. robodyn's LM (``levenberg_marquardt`` on ``NetworkProblem``), all joints as one batch,
   run as ``StructuredModel.fit`` runs it (single-threaded BLAS, joints split over worker processes);
2. ``scipy.optimize.least_squares(method="lm")`` (MINPACK lmder) per joint with the same
   analytic Jacobian; "per epoch" is time per Jacobian evaluation (njev);
3. ``naive_lm`` (benchmarks/naive_lm.py): one joint at a time, ``J.T @ J``,
   ``np.linalg.solve``, the same trainlm damping schedule;

then the machine's dense matmul rate, the rate at which robodyn forms JᵀJ, and how an
epoch scales with the number of samples (time and peak memory): those parts are in
``bench_lm_rates.py``, and what the benchmarks share in ``bench_helpers.py``.

Machines are shared and noisy: compare the ratios printed in one run, never absolute times
across runs. Nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent))

import robodyn as rd  # noqa: E402
from bench_helpers import (EPS, PAPER_EPOCHS, blas_threads, n_workers, print_environment, timed,  # noqa: E402
                           with_environment)
from bench_lm_rates import jtj_rate, matmul_rates, scaling  # noqa: E402
from naive_lm import joint_functions, naive_lm, niim_problem  # noqa: E402
from robodyn.lm import LMSettings, levenberg_marquardt  # noqa: E402
from robodyn.models._kernels import one_layer_jacobian  # noqa: E402
from robodyn.models.network import StructuredNetwork  # noqa: E402
from robodyn.models.training import train_problems  # noqa: E402
from robodyn.parallel import single_threaded_blas  # noqa: E402


# ----------------------------------------------------------------------------- the problem


def check_jacobian(network, x, z, u, target, w0) -> float:
    """Max over joints of max|J − J_fd| / max|J|, central differences, every parameter."""
    worst = 0.0
    for joint in range(network.n_out):
        residual, jacobian = joint_functions(network, joint, x, z, u, target)
        w = w0[joint]
        J = np.array(jacobian(w))
        J_fd = np.empty_like(J)
        for j in range(w.size):
            h = 1e-6 * max(1.0, abs(w[j]))
            wp, wm = w.copy(), w.copy()
            wp[j] += h
            wm[j] -= h
            J_fd[:, j] = (residual(wp) - residual(wm)) / (wp[j] - wm[j])
        worst = max(worst, float(np.max(np.abs(J - J_fd)) / np.max(np.abs(J))))
    return worst


class TimedProblem:
    """Delegates to a problem, counting its calls and the time spent in them, so that one
    LM run says where its time goes."""

    def __init__(self, problem):
        self.problem = problem
        self.n_problems, self.n_params = problem.n_problems, problem.n_params
        self.n_loss = self.n_normal_equations = 0
        self.t_loss = self.t_normal_equations = 0.0

    @property
    def supports_rows(self):
        return getattr(self.problem, "supports_rows", False)

    def loss(self, w, rows=None):
        started = time.perf_counter()
        value = self.problem.loss(w, rows=rows) if rows is not None else self.problem.loss(w)
        self.t_loss += time.perf_counter() - started
        self.n_loss += 1
        return value

    def normal_equations(self, w, rows=None):
        started = time.perf_counter()
        value = (self.problem.normal_equations(w, rows=rows) if rows is not None
                 else self.problem.normal_equations(w))
        self.t_normal_equations += time.perf_counter() - started
        self.n_normal_equations += 1
        return value


def run_robodyn(problem, w0, epochs: int):
    # StructuredModel.fit's path: the joints split over worker processes, single-threaded BLAS
    return train_problems(problem, w0, LMSettings(epochs=epochs, min_grad=0), n_jobs=n_workers())


def minpack_budgets(functions, w0, epochs: int) -> list[int]:
    """Per joint, the max_nfev at which MINPACK makes about ``epochs`` Jacobian evaluations.

    MINPACK caps function evaluations, not iterations; its rejected steps cost one each.
    """
    budgets = []
    for joint, (residual, jacobian) in enumerate(functions):
        budget = epochs + 1
        for _ in range(6):
            result = least_squares(residual, w0[joint], jac=jacobian, method="lm",
                                   ftol=EPS, xtol=EPS, gtol=EPS, max_nfev=budget)
            if result.njev >= epochs or result.status != 0:  # enough, or it converged
                break
            budget += epochs - result.njev
        budgets.append(budget)
    return budgets


def run_minpack(functions, w0, budgets):
    """least_squares(method='lm') per joint; returns per-joint (seconds, result)."""
    out = []
    for joint, (residual, jacobian) in enumerate(functions):
        started = time.perf_counter()
        result = least_squares(residual, w0[joint], jac=jacobian, method="lm",
                               ftol=EPS, xtol=EPS, gtol=EPS, max_nfev=budgets[joint])
        out.append((time.perf_counter() - started, result))
    return out


def run_naive(functions, w0, epochs: int):
    """naive_lm per joint; returns per-joint (seconds, result)."""
    out = []
    for joint, (residual, jacobian) in enumerate(functions):
        started = time.perf_counter()
        result = naive_lm(residual, jacobian, w0[joint], epochs=epochs)
        out.append((time.perf_counter() - started, result))
    return out


def paper_problem():
    """The paper's NIIM problem (network, NetworkProblem, w0, per-joint functions, inputs),
    its analytic Jacobian checked against central differences first."""
    robot = rd.robots.puma560()
    train = rd.simulate(robot, rd.paper.train_trajectory(), rd.SlidingMode(robot), progress=False)
    chunk = rd.NIIM().chunk_size
    network, problem, (x, z, u, target) = niim_problem(train, chunk_size=chunk)
    w0 = network.initial_weights(np.random.default_rng(0))
    functions = [joint_functions(network, b, x, z, u, target) for b in range(network.n_out)]
    return network, problem, w0, functions, (x, z, u, target)


def epochs_label(result) -> str:
    lo, hi = int(result.n_epochs.min()), int(result.n_epochs.max())
    return f"{hi}" if lo == hi else f"{lo}-{hi}"


def naive_per_epoch(runs) -> float:
    return sum(seconds / max(result.n_epochs, 1) for seconds, result in runs)


def naive_variants() -> list[tuple[str, int | None, str]]:
    """(label, BLAS threads, ROBODYN_NUMBA) of the straightforward LM's rows. It builds J with
    NumPy (ROBODYN_NUMBA=0) as the issue defines it; a third row gives it robodyn's compiled
    Jacobian kernel too, where numba is installed."""
    labels = [(f"naive NumPy LM, per joint, BLAS {blas_threads()} threads", None, "0"),
              ("naive NumPy LM, per joint, BLAS 1 thread", 1, "0")]
    if one_layer_jacobian() is not None:
        labels.append((f"naive LM + compiled J, per joint, BLAS {blas_threads()} thr.", None, "1"))
    return labels


def take_turns(problem, w0, functions, E: int, repeats: int, naive_labels) -> dict[str, list]:
    """The methods compared closely, taking turns within each repeat, so that a change of load
    on the machine falls on all of them alike; (seconds, result) per repeat and method."""
    run_robodyn(problem, w0, 2)  # warm-up: BLAS buffers, first-call costs
    samples: dict[str, list] = {"rd": [], "rd1": [], "rd_np": [], **{label: [] for label, _, _ in naive_labels}}
    for _ in range(repeats):
        samples["rd"].append(timed(lambda: run_robodyn(problem, w0, E)))
        if n_workers() > 1:
            samples["rd1"].append(with_environment(lambda: timed(lambda: run_robodyn(problem, w0, E)),
                                                   ROBODYN_WORKERS="1"))
        if one_layer_jacobian() is not None:
            samples["rd_np"].append(with_environment(lambda: timed(lambda: run_robodyn(problem, w0, E)),
                                                     ROBODYN_NUMBA="0"))
        for label, limit, numba_flag in naive_labels:
            with threadpool_limits(limits=limit, user_api="blas"):
                samples[label].append(with_environment(lambda: run_naive(functions, w0, E),
                                                       ROBODYN_NUMBA=numba_flag))
    return samples


def robodyn_rows(samples) -> tuple[list, list[float]]:
    """The rows of robodyn's runs and its time per epoch, repeat by repeat."""
    res_rd = samples["rd"][-1][1]
    per_epoch = [seconds / max(int(res_rd.n_epochs.max()), 1) for seconds, _ in samples["rd"]]
    rows = [(f"robodyn LM (batched), {n_workers()} workers", statistics.median(per_epoch), res_rd.loss,
             epochs_label(res_rd))]
    for key, label in (("rd1", "robodyn LM (batched), 1 worker"),
                       ("rd_np", f"robodyn LM, {n_workers()} workers, NumPy J only")):
        if samples[key]:
            res_other = samples[key][-1][1]
            rows.append((label, statistics.median(t / max(int(res_other.n_epochs.max()), 1)
                                                  for t, _ in samples[key]),
                         res_other.loss, epochs_label(res_other)))
    return rows, per_epoch


def minpack_row(functions, w0, E: int, repeats: int, N: int) -> tuple:
    """MINPACK: its own trust-region LM, so its losses differ; time per Jacobian evaluation."""
    budgets = minpack_budgets(functions, w0, E)
    runs = [run_minpack(functions, w0, budgets) for _ in range(repeats)]
    per_joint = [statistics.median(run[b][0] / max(run[b][1].njev, 1) for run in runs)
                 for b in range(len(functions))]
    last = runs[-1]
    njev = [r.njev for _, r in last]
    nfev = [r.nfev for _, r in last]
    return ("scipy least_squares lm (MINPACK), per joint", sum(per_joint),
            np.array([2 * r.cost / N for _, r in last]), f"njev {min(njev)}-{max(njev)}, nfev {min(nfev)}-{max(nfev)}")


def print_table(rows, per_epoch_rd: float, header_note: str) -> None:
    print(header_note)
    header = f"{'method':46s} {'ms/epoch':>9s} {'x robodyn':>9s} {'loss mean':>10s} {'loss max':>10s}  epochs"
    print(header)
    print("-" * len(header))
    for label, seconds, loss, epochs in rows:
        print(f"{label:46s} {1e3 * seconds:9.2f} {seconds / per_epoch_rd:9.2f} "
              f"{np.mean(loss):10.4g} {np.max(loss):10.4g}  {epochs}")


def print_ratios(samples, naive_labels, per_epoch: list[float], E: int) -> None:
    """robodyn against each straightforward row, repeat by repeat, and how far they differ."""
    for label, _, _ in naive_labels:
        values = [naive_per_epoch(run) / rd for run, rd in zip(samples[label], per_epoch)]
        print(f"robodyn ({n_workers()} workers) vs {label}, repeat by repeat: "
              + " ".join(f"{v:.2f}x" for v in values) + f"; median {statistics.median(values):.2f}x")
    epochs_rd = int(samples["rd"][-1][1].n_epochs.max())
    if samples["rd_np"]:
        values = [naive_per_epoch(run) / (t / max(epochs_rd, 1))
                  for run, (t, _) in zip(samples[naive_labels[0][0]], samples["rd_np"])]
        print(f"robodyn with NumPy J only vs {naive_labels[0][0]}, repeat by repeat: "
              + " ".join(f"{v:.2f}x" for v in values) + f"; median {statistics.median(values):.2f}x")
    res_rd, naive = samples["rd"][-1][1], [r for _, r in samples[naive_labels[0][0]][-1]]
    B = len(naive)
    w_diff = max(np.max(np.abs(res_rd.w[b] - naive[b].w)) / np.max(np.abs(naive[b].w)) for b in range(B))
    l_diff = max(abs(res_rd.loss[b] - naive[b].loss) / naive[b].loss for b in range(B))
    print(f"robodyn vs naive after {E} epochs: weights differ by {w_diff:.1e} relative "
          f"(max-norm), losses by {l_diff:.1e} relative")


def where_time_goes(problem, w0, E: int, t_rd: float, epochs_rd: int) -> int:
    """robodyn at the paper's epochs, and one instrumented run in one process; returns the
    normal equations' calls."""
    instrumented = TimedProblem(problem)
    started = time.perf_counter()
    with single_threaded_blas():  # in this process, so that the timers see every call
        levenberg_marquardt(instrumented, w0, LMSettings(epochs=E, min_grad=0))
    t_total = time.perf_counter() - started
    t_rest = t_total - instrumented.t_normal_equations - instrumented.t_loss
    t_paper, res_paper = timed(lambda: run_robodyn(problem, w0, PAPER_EPOCHS))
    print(f"robodyn LM at the paper's {PAPER_EPOCHS} epochs (what fit runs by default): "
          f"{1e3 * t_paper / max(int(res_paper.n_epochs.max()), 1):.2f} ms/epoch, {t_paper:.2f} s in all "
          f"(the fixed costs, forking and the normal equations at w0, spread over more epochs)")
    print(f"robodyn LM total {1e3 * t_rd:.0f} ms for {epochs_rd} epochs (includes the normal "
          f"equations at w0). In one more, instrumented run in one process of {1e3 * t_total:.0f} ms: "
          f"{instrumented.n_normal_equations} x normal_equations = {1e3 * instrumented.t_normal_equations:.0f} ms, "
          f"{instrumented.n_loss} x loss (damping trials) = {1e3 * instrumented.t_loss:.0f} ms, the rest "
          f"(Cholesky solves, LM bookkeeping) = {1e3 * t_rest:.0f} ms")
    print()
    return instrumented.n_normal_equations


def compare_methods(args) -> tuple:
    E = args.epochs
    repeats = 1 if args.quick else 3  # MINPACK (slow; its ratio is large)
    close_repeats = 1 if args.quick else 5  # robodyn and the straightforward LM, in turns
    network, problem, w0, functions, (x, z, u, target) = paper_problem()
    B, P, N = network.n_out, network.n_params, problem.n_samples
    print(f"== LM on the paper's NIIM: B={B} joints, P={P} weights/joint, N={N} patterns, "
          f"{E} epochs, Nguyen-Widrow seed 0, chunk_size={problem.chunk_size}")
    fd_error = check_jacobian(network, x, z, u, target, w0)
    print(f"analytic Jacobian vs central differences (all joints, all {P} weights): "
          f"max |J - J_fd| / max |J| = {fd_error:.1e}")
    if fd_error > 1e-6:
        raise SystemExit("the analytic Jacobian disagrees with finite differences: not timing it")
    naive_labels = naive_variants()
    samples = take_turns(problem, w0, functions, E, close_repeats, naive_labels)
    rows, per_epoch = robodyn_rows(samples)
    rows.append(minpack_row(functions, w0, E, repeats, N))
    for label, _, _ in naive_labels:
        runs = samples[label]
        results = [r for _, r in runs[-1]]
        rows.append((label, statistics.median(naive_per_epoch(run) for run in runs),
                     np.array([r.loss for r in results]), f"{min(r.n_epochs for r in results)}"))
    per_epoch_rd = statistics.median(per_epoch)
    print_table(rows, per_epoch_rd,
                f"time per epoch = one epoch of all {B} joints (per-joint methods: sum over joints of "
                f"time / epochs, MINPACK: time / njev); median of {close_repeats} repeats taken in turns "
                f"(MINPACK: of {repeats})")
    print_ratios(samples, naive_labels, per_epoch, E)
    epochs_rd = int(samples["rd"][-1][1].n_epochs.max())
    n_ne = where_time_goes(problem, w0, E, per_epoch_rd * max(epochs_rd, 1), epochs_rd)
    return network, problem, w0, dict(per_epoch=per_epoch_rd, n_ne=n_ne, inputs=(x, z, u))


# ----------------------------------------------------------------------------- main


def reproduce_time() -> None:
    """Wall time of ``robodyn reproduce --seeds 1 --no-beyond`` end to end, as a user runs it
    (the paper part only: with the second part the command runs for the better part of an
    hour). ``bench_reproduce.py`` sets it beside the yardstick of issue 20."""
    from bench_reproduce import reproduce_seconds

    print("== End to end: robodyn reproduce --seeds 1 --no-beyond (a new process: imports, "
          "2 simulations, 2 fits, evaluation, figures, files)")
    try:
        seconds, timing = reproduce_seconds()
    except SystemExit as failure:
        print(failure)
    else:
        stages = ", ".join(f"{key} {value:.1f} s" for key, value in timing.items())
        print(f"wall time {seconds:.1f} s ({stages}; target: 3 s on a quiet machine, "
              f"a quarter of a 1000-epoch naive NIIM fit: benchmarks/bench_reproduce.py)")
    print()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--epochs", type=int, default=200,
                        help="LM epochs of the method comparison (default 200)")
    parser.add_argument("--quick", action="store_true",
                        help="skip N = 1e6 in the scaling and use fewer repeats")
    args = parser.parse_args(argv)
    if args.epochs < 1:
        parser.error("--epochs must be >= 1")
    started = time.perf_counter()
    print_environment()
    reproduce_time()
    network, problem, w0, summary = compare_methods(args)
    cheap = 3 if args.quick else 7
    rates = matmul_rates(cheap)
    jtj_rate(network, problem, summary["inputs"], w0, rates, cheap)
    scaling(StructuredNetwork(network.n_out, network.n_u, network.n_x, network.n_z,
                              network.hidden, network.activation.name), args)
    print(f"load average at the end {' '.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"benchmark took {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
