"""The rate parts of ``bench_lm.py``: the dense matmul rate, the rate of robodyn's JᵀJ on the
paper's problem, and how an epoch scales with the number of samples (time and peak memory).

Imported by path from ``bench_lm.py``, which runs them after the method comparison.
"""

from __future__ import annotations

import statistics
import time
import tracemalloc

import numpy as np
from scipy.linalg import blas
from threadpoolctl import threadpool_limits

import robodyn as rd
from bench_helpers import blas_threads, median_time, n_workers
from robodyn.lm import LMSettings, levenberg_marquardt
from robodyn.models.problem import NetworkProblem
from robodyn.parallel import parallel_map, single_threaded_blas, split_rows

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
