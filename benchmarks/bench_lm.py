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
epoch scales with the number of samples (time and peak memory).

Machines are shared and noisy: compare the ratios printed in one run, never absolute times
across runs. Nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import scipy
from scipy.linalg import blas
from scipy.optimize import least_squares
from threadpoolctl import threadpool_info, threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent))

import robodyn as rd  # noqa: E402
from naive_lm import joint_functions, naive_lm, niim_problem  # noqa: E402
from robodyn.lm import LMSettings, levenberg_marquardt  # noqa: E402
from robodyn.models._kernels import one_layer_jacobian  # noqa: E402
from robodyn.models.network import StructuredNetwork  # noqa: E402
from robodyn.models.problem import NetworkProblem  # noqa: E402
from robodyn.models.training import train_problems  # noqa: E402
from robodyn.parallel import cli_n_jobs, effective_n_jobs, parallel_map, single_threaded_blas, split_rows  # noqa: E402


def n_workers() -> int:
    """Worker processes robodyn's CLI uses here (ROBODYN_WORKERS or all cores)."""
    return effective_n_jobs(cli_n_jobs())

EPS = float(np.finfo(np.float64).eps)
PAPER_EPOCHS = 1000


# ----------------------------------------------------------------------------- helpers


def median_time(function, repeats: int) -> tuple[float, object]:
    """Median wall time (s) of ``repeats`` calls and the last call's return value."""
    times, value = [], None
    for _ in range(repeats):
        started = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - started)
    return statistics.median(times), value


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def print_environment() -> None:
    print("== Environment")
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    print(f"CPU            {cpu_model()}")
    print(f"cores          {os.cpu_count()} logical, {usable} usable by this process")
    print(f"load average   {' '.join(f'{v:.2f}' for v in os.getloadavg())} (1, 5, 15 min)")
    print(f"python         {platform.python_version()}  numpy {np.__version__}  "
          f"scipy {scipy.__version__}  robodyn {rd.__version__}")
    print(f"ROBODYN_WORKERS={os.environ.get('ROBODYN_WORKERS', '(unset)')} -> "
          f"{n_workers()} worker processes")
    if one_layer_jacobian() is None:
        print("compiled J     off (numba not installed, or ROBODYN_NUMBA=0): NumPy kernels only")
    else:
        import numba
        print(f"compiled J     numba {numba.__version__} (robodyn.models._kernels; ROBODYN_NUMBA=0 turns it off)")
    for lib in threadpool_info():
        print(f"threadpool     {lib['user_api']:6s} {lib['internal_api']:8s} "
              f"{lib.get('version') or '':14s} threads={lib['num_threads']:<3d} "
              f"{lib.get('architecture') or '':10s} {Path(lib['filepath']).name}")
    print()


def blas_threads() -> int:
    return max((lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"),
               default=1)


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


def compare_methods(args) -> tuple:
    E = args.epochs
    repeats = 1 if args.quick else 3  # MINPACK (slow; its ratio is large)
    close_repeats = 1 if args.quick else 5  # robodyn and the straightforward LM, in turns
    robot = rd.robots.puma560()
    train = rd.simulate(robot, rd.paper.train_trajectory(), rd.SlidingMode(robot), progress=False)
    chunk = rd.NIIM().chunk_size
    network, problem, (x, z, u, target) = niim_problem(train, chunk_size=chunk)
    B, P, N = network.n_out, network.n_params, problem.n_samples
    w0 = network.initial_weights(np.random.default_rng(0))
    functions = [joint_functions(network, b, x, z, u, target) for b in range(B)]

    print(f"== LM on the paper's NIIM: B={B} joints, P={P} weights/joint, N={N} patterns, "
          f"{E} epochs, Nguyen-Widrow seed 0, chunk_size={chunk}")
    fd_error = check_jacobian(network, x, z, u, target, w0)
    print(f"analytic Jacobian vs central differences (all joints, all {P} weights): "
          f"max |J - J_fd| / max |J| = {fd_error:.1e}")
    if fd_error > 1e-6:
        raise SystemExit("the analytic Jacobian disagrees with finite differences: not timing it")

    def epochs_label(result) -> str:
        lo, hi = int(result.n_epochs.min()), int(result.n_epochs.max())
        return f"{hi}" if lo == hi else f"{lo}-{hi}"

    def with_environment(function, **variables):
        # robodyn.parallel reads ROBODYN_WORKERS, and robodyn.models._kernels ROBODYN_NUMBA,
        # on every call
        saved = {name: os.environ.get(name) for name in variables}
        os.environ.update(variables)
        try:
            return function()
        finally:
            for name, value in saved.items():
                if value is None:
                    del os.environ[name]
                else:
                    os.environ[name] = value

    def timed(function):
        started = time.perf_counter()
        value = function()
        return time.perf_counter() - started, value

    def naive_per_epoch(runs) -> float:
        return sum(seconds / max(result.n_epochs, 1) for seconds, result in runs)

    # The straightforward LM builds J with NumPy (ROBODYN_NUMBA=0) as the issue defines it;
    # a third run gives it robodyn's compiled Jacobian kernel too, where numba is installed.
    naive_labels = [(f"naive NumPy LM, per joint, BLAS {blas_threads()} threads", None, "0"),
                    ("naive NumPy LM, per joint, BLAS 1 thread", 1, "0")]
    compiled = one_layer_jacobian() is not None
    if compiled:
        naive_labels.append((f"naive LM + compiled J, per joint, BLAS {blas_threads()} thr.", None, "1"))
    # The methods that are compared closely take turns within each repeat, so that a change
    # of load on the machine falls on all of them alike; the ratios are per repeat.
    run_robodyn(problem, w0, 2)  # warm-up: BLAS buffers, first-call costs
    samples: dict[str, list] = {"rd": [], "rd1": [], "rd_np": [],
                                **{label: [] for label, _, _ in naive_labels}}
    for _ in range(close_repeats):
        samples["rd"].append(timed(lambda: run_robodyn(problem, w0, E)))
        if n_workers() > 1:
            samples["rd1"].append(with_environment(lambda: timed(lambda: run_robodyn(problem, w0, E)),
                                                   ROBODYN_WORKERS="1"))
        if compiled:
            samples["rd_np"].append(with_environment(lambda: timed(lambda: run_robodyn(problem, w0, E)),
                                                     ROBODYN_NUMBA="0"))
        for label, limit, numba_flag in naive_labels:
            with threadpool_limits(limits=limit, user_api="blas"):
                samples[label].append(with_environment(lambda: run_naive(functions, w0, E),
                                                       ROBODYN_NUMBA=numba_flag))
    res_rd = samples["rd"][-1][1]
    epochs_rd = int(res_rd.n_epochs.max())
    per_epoch = [seconds / max(epochs_rd, 1) for seconds, _ in samples["rd"]]
    per_epoch_rd = statistics.median(per_epoch)
    t_rd = per_epoch_rd * max(epochs_rd, 1)

    rows = [(f"robodyn LM (batched), {n_workers()} workers", per_epoch_rd, res_rd.loss,
             epochs_label(res_rd))]
    for key, label in (("rd1", "robodyn LM (batched), 1 worker"),
                       ("rd_np", f"robodyn LM, {n_workers()} workers, NumPy J only")):
        if samples[key]:
            res_other = samples[key][-1][1]
            rows.append((label, statistics.median(t / max(int(res_other.n_epochs.max()), 1)
                                                  for t, _ in samples[key]),
                         res_other.loss, epochs_label(res_other)))

    # MINPACK: its own trust-region LM, so its losses differ; time per Jacobian evaluation.
    budgets = minpack_budgets(functions, w0, E)
    minpack_runs = [run_minpack(functions, w0, budgets) for _ in range(repeats)]
    per_joint = [statistics.median(run[b][0] / max(run[b][1].njev, 1) for run in minpack_runs)
                 for b in range(B)]
    last = minpack_runs[-1]
    njev = [r.njev for _, r in last]
    nfev = [r.nfev for _, r in last]
    rows.append(("scipy least_squares lm (MINPACK), per joint", sum(per_joint),
                 np.array([2 * r.cost / N for _, r in last]),
                 f"njev {min(njev)}-{max(njev)}, nfev {min(nfev)}-{max(nfev)}"))

    naive_rows, ratios = [], []
    for label, _, _ in naive_labels:
        runs = samples[label]
        results = [r for _, r in runs[-1]]
        rows.append((label, statistics.median(naive_per_epoch(run) for run in runs),
                     np.array([r.loss for r in results]), f"{min(r.n_epochs for r in results)}"))
        naive_rows.append(results)
        ratios.append((label, [naive_per_epoch(run) / rd for run, rd in zip(runs, per_epoch)]))

    print(f"time per epoch = one epoch of all {B} joints (per-joint methods: sum over joints of "
          f"time / epochs, MINPACK: time / njev); median of {close_repeats} repeats taken in turns "
          f"(MINPACK: of {repeats})")
    header = f"{'method':46s} {'ms/epoch':>9s} {'x robodyn':>9s} {'loss mean':>10s} {'loss max':>10s}  epochs"
    print(header)
    print("-" * len(header))
    for label, seconds, loss, epochs in rows:
        print(f"{label:46s} {1e3 * seconds:9.2f} {seconds / per_epoch_rd:9.2f} "
              f"{np.mean(loss):10.4g} {np.max(loss):10.4g}  {epochs}")
    for label, values in ratios:
        print(f"robodyn ({n_workers()} workers) vs {label}, repeat by repeat: "
              + " ".join(f"{v:.2f}x" for v in values) + f"; median {statistics.median(values):.2f}x")
    if samples["rd_np"]:
        values = [naive_per_epoch(run) / (t / max(epochs_rd, 1))
                  for run, (t, _) in zip(samples[naive_labels[0][0]], samples["rd_np"])]
        print(f"robodyn with NumPy J only vs {naive_labels[0][0]}, repeat by repeat: "
              + " ".join(f"{v:.2f}x" for v in values) + f"; median {statistics.median(values):.2f}x")
    naive = naive_rows[0]
    w_diff = max(np.max(np.abs(res_rd.w[b] - naive[b].w)) / np.max(np.abs(naive[b].w))
                 for b in range(B))
    l_diff = max(abs(res_rd.loss[b] - naive[b].loss) / naive[b].loss for b in range(B))
    print(f"robodyn vs naive after {E} epochs: weights differ by {w_diff:.1e} relative "
          f"(max-norm), losses by {l_diff:.1e} relative")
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
    return network, problem, w0, dict(per_epoch=per_epoch_rd, n_ne=instrumented.n_normal_equations,
                                      inputs=(x, z, u))


# ----------------------------------------------------------------------------- rates


def matmul_rates(repeats: int) -> dict[str, float]:
    print("== Dense matmul rate, 1000x1000 float64, 2*n^3 flops")
    rng = np.random.default_rng(0)
    A, Bm = rng.standard_normal((1000, 1000)), rng.standard_normal((1000, 1000))
    flops = 2 * 1000**3
    rates = {}
    for label, limit in (("1 thread", 1), (f"all threads ({blas_threads()})", None)):
        with threadpool_limits(limits=limit, user_api="blas"):
            A @ Bm  # warm-up
            t_np, _ = median_time(lambda: A @ Bm, repeats)
            blas.dgemm(1.0, A, Bm)
            t_sp, _ = median_time(lambda: blas.dgemm(1.0, A, Bm), repeats)
        rates[label] = flops / t_np
        print(f"{label:18s} numpy A @ B {flops / t_np / 1e9:7.1f} GFLOP/s   "
              f"scipy dgemm {flops / t_sp / 1e9:7.1f} GFLOP/s")
    print()
    return rates


def damped_step_time(problem, w0, repeats: int):
    """Time of one damping trial's solves, if robodyn.lm still has ``_damped_steps``."""
    try:
        from robodyn.lm import _damped_steps

        JtJ, Jte, _ = problem.normal_equations(w0)
        mu = np.full(problem.n_problems, 1e-3)
        _damped_steps(JtJ, Jte, mu)
        return median_time(lambda: _damped_steps(JtJ, Jte, mu), repeats)[0]
    except Exception:  # a private helper: its name or signature may change
        return None


def jtj_rate(network, problem, inputs, w0, rates, repeats: int) -> None:
    B, P, N = network.n_out, network.n_params, problem.n_samples
    K = P + 1  # robodyn forms [J e]ᵀ[J e]: JᵀJ, Jᵀe and eᵀe in one product
    flops = B * N * K * (K + 1)  # what a symmetric rank-k update computes: one triangle
    flops_general = 2 * B * N * K * K  # the count of a general product of the same shape
    print(f"== Rate of robodyn's JtJ (B={B}, N={N}, P={P}): [J e] (P+1 rows) by its transpose; "
          f"NumPy hands A @ A.T to BLAS syrk, which computes one triangle, N*(P+1)*(P+2) flops "
          f"per joint (a general product would do 2*N*(P+1)^2)")
    with single_threaded_blas():
        problem.normal_equations(w0)
        t_ne, _ = median_time(lambda: problem.normal_equations(w0), repeats)
        t_loss, _ = median_time(lambda: problem.loss(w0), repeats)
        t_fj, (_, jac) = median_time(
            lambda: network.forward_and_jacobian(w0, *inputs, spare_rows=1),
            repeats)
        jac_t = np.ascontiguousarray(jac.transpose(0, 2, 1))  # (B, P + 1, N), as robodyn holds it
        out = np.empty((B, K, K))

        def jtj_only(rows=slice(None)) -> None:
            # What NetworkProblem.normal_equations does for JtJ at the time of writing:
            # one stacked product of (b, P + 1, N) by its transpose, in this process.
            a = jac_t[rows]
            np.matmul(a, a.transpose(0, 2, 1), out=out[rows])

        jtj_only()
        t_jtj, _ = median_time(jtj_only, repeats)
        t_solve = damped_step_time(problem, w0, repeats)

        # As fit runs it: every process forms the JtJ of its own share of the joints at once.
        shares = split_rows(B, n_workers())
        loops = 50

        def share_loop(rows) -> None:
            for _ in range(loops):
                jtj_only(rows)

        parallel_map(share_loop, shares, n_jobs=n_workers())  # warm-up
        t_all, _ = median_time(lambda: parallel_map(share_loop, shares, n_jobs=n_workers()), 3)
    t_rest = max(t_ne - t_fj, 1e-12)
    one, every = rates["1 thread"], max(rates.values())
    rate_one, rate_all = flops / t_jtj, loops * flops / t_all
    print(f"normal_equations (forward+Jacobian, JtJ, Jte, loss) {1e3 * t_ne:8.2f} ms")
    print(f"  forward_and_jacobian alone                        {1e3 * t_fj:8.2f} ms")
    print(f"  JtJ alone (one process, replica)                  {1e3 * t_jtj:8.2f} ms = "
          f"{rate_one / 1e9:6.1f} GFLOP/s ({flops_general / t_jtj / 1e9:.1f} in general-product flops)")
    print(f"  normal_equations - forward_and_jacobian          {1e3 * t_rest:8.2f} ms "
          f"(JtJ + Jte + loss + overhead)")
    print(f"  JtJ on {len(shares)} processes at once, each its share of the joints: "
          f"{1e3 * t_all / loops:.2f} ms per JtJ of all joints = {rate_all / 1e9:.1f} GFLOP/s")
    print(f"loss alone (one damping trial)                      {1e3 * t_loss:8.2f} ms")
    if t_solve is not None:
        print(f"damped step (robodyn.lm._damped_steps, {B} Cholesky)  {1e3 * t_solve:8.2f} ms")
    print(f"JtJ at {100 * rate_one / one:.0f}% of the 1-thread matmul rate ({one / 1e9:.1f} GFLOP/s) "
          f"in one process, and at {100 * rate_all / every:.0f}% of the all-threads rate "
          f"({every / 1e9:.1f} GFLOP/s) on {len(shares)} processes (flops as computed)")
    print(f"so of a normal_equations call, {100 * t_fj / t_ne:.0f}% is forward_and_jacobian and "
          f"{100 * t_jtj / t_ne:.0f}% the JtJ kernel (timed separately; noisy machines may not add up)")
    print()


# ----------------------------------------------------------------------------- scaling


def synthetic_problem(network, N: int, chunk: int, rng):
    n = network.n_out
    x = rng.uniform(-1, 1, (N, n))
    z = np.hstack([x, rng.uniform(-1, 1, (N, n))])
    u = rng.uniform(-1, 1, (N, n))
    target = rng.uniform(-1, 1, (n, N))
    return NetworkProblem(network, x, z, u, target, chunk), x.nbytes + z.nbytes + u.nbytes + target.nbytes


def scaling(network, args) -> None:
    chunk = rd.NIIM().chunk_size
    sizes = [10**3, 10**4, 10**5] + ([] if args.quick else [10**6])
    print(f"== Scaling with the number of samples N (synthetic inputs, 6 joints, P={network.n_params}, "
          f"chunk_size={chunk})")
    print("epoch = LM time between the first and last epoch callbacks / epochs "
          "(excludes the normal equations at w0); NE+loss = one normal_equations + one loss;")
    print("peak = tracemalloc peak above the inputs during one normal_equations + one loss")
    header = (f"{'N':>9s} {'epochs':>6s} {'ms/epoch':>10s} {'us/sample':>10s} "
              f"{'NE+loss ms':>11s} {'us/sample':>10s} {'peak MB':>8s} {'inputs MB':>9s}")
    print(header)
    print("-" * len(header))
    rng = np.random.default_rng(0)
    w0 = network.initial_weights(np.random.default_rng(0))
    for N in sizes:
        problem, input_bytes = synthetic_problem(network, N, chunk, rng)
        epochs = 2 if N <= 10**5 else 1
        repeats = 1 if N >= 10**5 or args.quick else 3

        def lm_epoch_time() -> float:
            stamps = []
            with single_threaded_blas():
                result = levenberg_marquardt(problem, w0, LMSettings(epochs=epochs, min_grad=0),
                                             callback=lambda *a: stamps.append(time.perf_counter()))
            return (stamps[-1] - stamps[0]) / max(int(result.n_epochs.max()), 1)

        epoch_times = [lm_epoch_time() for _ in range(repeats)]
        t_epoch = statistics.median(epoch_times)

        def ne_and_loss() -> None:
            with single_threaded_blas():
                problem.normal_equations(w0)
                problem.loss(w0)

        t_ne, _ = median_time(ne_and_loss, repeats)
        tracemalloc.start()
        base, _ = tracemalloc.get_traced_memory()
        ne_and_loss()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f"{N:9d} {epochs:6d} {1e3 * t_epoch:10.1f} {1e6 * t_epoch / N:10.3f} "
              f"{1e3 * t_ne:11.1f} {1e6 * t_ne / N:10.3f} {(peak - base) / 2**20:8.1f} "
              f"{input_bytes / 2**20:9.1f}")
        del problem
    print()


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
