"""What the LM benchmarks share: the machine's description, timers, the worker count.

Imported by path from ``bench_lm.py`` and ``bench_lm_rates.py`` (benchmarks/ is not a package).
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import scipy
from threadpoolctl import threadpool_info

import robodyn as rd
from robodyn.models._kernels import one_layer_jacobian
from robodyn.parallel import cli_n_jobs, effective_n_jobs

def n_workers() -> int:
    """Worker processes robodyn's CLI uses here (ROBODYN_WORKERS or all cores)."""
    return effective_n_jobs(cli_n_jobs())

EPS = float(np.finfo(np.float64).eps)
PAPER_EPOCHS = 1000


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


def with_environment(function, **variables):
    """``function()`` with the environment variables set, restored after. robodyn.parallel
    reads ROBODYN_WORKERS, and robodyn.models._kernels ROBODYN_NUMBA, on every call."""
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
    """(wall seconds, value) of one call."""
    started = time.perf_counter()
    value = function()
    return time.perf_counter() - started, value
