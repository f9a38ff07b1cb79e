"""Coarse-grained parallelism over independent problems, through joblib.

The per-joint problems of training are small (P ≈ 131, N ≈ 1000), and what scales on the
2-core machines this project runs on is independent processes, each solving its own share
from start to end (Python threads serialise on the GIL between hundreds of small NumPy
calls; BLAS threads cost more than they give at this size). :func:`parallel_map` runs the
shares on joblib's worker processes (loky: fresh processes, reused from call to call, safe
inside Jupyter and on macOS, where forking a process that runs threads or BLAS is not), and
through joblib's backends (``joblib.parallel_config``) the same code can run on a Dask or
Ray cluster.

``n_jobs`` follows scikit-learn: ``None`` means one process unless a
``joblib.parallel_config`` says otherwise, ``-1`` all cores, ``-2`` all but one, a positive
number that many. The command line's default is ``ROBODYN_WORKERS`` (or all cores).

Each worker limits BLAS to one thread while it works (:func:`single_threaded_blas`).
Results do not depend on the number of workers: the items are independent.
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from . import interrupt
from .checks import is_int
from .errors import SettingsError

__all__ = ["CONNECT_TIMEOUT", "ProgressBoard", "cli_n_jobs", "connect_scheduler", "effective_n_jobs",
           "on_scheduler", "parallel_map", "shutdown_workers", "single_threaded_blas", "split_rows"]

#: How long to try to reach a Dask scheduler before giving up, s.
CONNECT_TIMEOUT = 10


def effective_n_jobs(n_jobs: int | None) -> int:
    """The number of processes ``n_jobs`` asks for (scikit-learn's convention, through joblib)."""
    if n_jobs is not None and (not is_int(n_jobs) or n_jobs == 0):
        raise SettingsError(f"n_jobs must be None or a non-zero integer, got {n_jobs!r}; "
                            "fix: pass None (one process), -1 (all cores) or a number of processes")
    import joblib  # deferred: joblib, only when the work runs in worker processes

    return max(1, int(joblib.effective_n_jobs(None if n_jobs is None else int(n_jobs))))


def cli_n_jobs() -> int:
    """The command line's worker count: ``ROBODYN_WORKERS`` if set, else -1 (all cores)."""
    configured = os.environ.get("ROBODYN_WORKERS", "").strip()
    if not configured:
        return -1
    try:
        value = int(configured)
    except ValueError:
        value = 0
    if value < 1:
        raise SettingsError(f"ROBODYN_WORKERS must be a positive integer, got {configured[:20]!r}; "
                            "fix: set it to a number of processes, e.g. ROBODYN_WORKERS=2, or unset it")
    return value


def connect_scheduler(scheduler: str):
    """A ``distributed.Client`` of the Dask scheduler at ``scheduler`` (``tcp://host:8786``),
    not made the default client, or a one-line SettingsError naming the fix."""
    try:
        from distributed import Client  # deferred: distributed, optional (robodyn[cluster])
    except ImportError:
        raise SettingsError("--scheduler needs dask.distributed, which is not installed; fix: "
                            "pip install 'robodyn[cluster]', or drop --scheduler to run in this process") from None
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise SettingsError(f"--scheduler {scheduler[:80]}: cannot reach the scheduler "
                            f"({' '.join(str(exc).split())[:120]}); fix: start one (dask scheduler) and give its "
                            "address, e.g. tcp://10.0.0.5:8786, or drop --scheduler") from None


@contextmanager
def on_scheduler(scheduler: str | None) -> Iterator[None]:
    """Inside the block, :func:`parallel_map` runs its items on the workers of the Dask
    scheduler at ``scheduler`` (joblib's Dask backend; ``n_jobs=-1``: every worker thread);
    None: nothing changes. The client is closed at the end."""
    if scheduler is None:
        yield
        return
    import joblib  # deferred: joblib, only when the work runs in worker processes

    client = connect_scheduler(scheduler)
    try:
        with joblib.parallel_config(backend="dask", client=client):
            yield
    finally:
        client.close()


def split_rows(count: int, parts: int) -> list[slice]:
    """Split ``range(count)`` into at most ``parts`` contiguous, nearly equal slices."""
    parts = max(1, min(count, parts))
    bounds = [round(i * count / parts) for i in range(parts + 1)]
    return [slice(bounds[i], bounds[i + 1]) for i in range(parts) if bounds[i + 1] > bounds[i]]


_BLAS_LOCK = threading.Lock()
_BLAS_DEPTH = 0
_BLAS_LIMITER = None


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Limit BLAS/LAPACK to one thread inside the block (threadpoolctl).

    The limit is process-wide: the first block to enter sets it and the last to leave
    restores the previous setting, so nested blocks and blocks in other threads share one
    limit.
    """
    global _BLAS_DEPTH, _BLAS_LIMITER
    with _BLAS_LOCK:
        if _BLAS_DEPTH == 0:
            _BLAS_LIMITER = threadpool_limits(limits=1, user_api="blas")
        _BLAS_DEPTH += 1
    try:
        yield
    finally:
        with _BLAS_LOCK:
            _BLAS_DEPTH -= 1
            if _BLAS_DEPTH == 0 and _BLAS_LIMITER is not None:
                _BLAS_LIMITER.restore_original_limits()
                _BLAS_LIMITER = None


class ProgressBoard:
    """A small array of counters that worker processes write and the caller reads.

    Backed by a memory-mapped temporary file, so it travels to any worker by its path (no
    shared-memory tracker involved); :meth:`close` removes the file. Use as a context manager.
    """

    def __init__(self, size: int):
        handle, self.path = tempfile.mkstemp(prefix="robodyn-progress-", suffix=".bin")
        with os.fdopen(handle, "wb") as f:
            f.write(b"\0" * (8 * max(1, size)))
        self.size = size
        self._view: np.ndarray | None = None

    def _array(self) -> np.ndarray:
        if self._view is None:
            self._view = np.memmap(self.path, dtype=np.int64, mode="r+", shape=(max(1, self.size),))
        return self._view

    def __getstate__(self) -> dict:
        return {"path": self.path, "size": self.size, "_view": None}

    def write(self, index, values) -> None:
        """Set counters ``index`` (an index or slice) to ``values``."""
        self._array()[index] = values

    def read(self) -> np.ndarray:
        """A copy of the counters, (size,) int64."""
        return np.array(self._array()[: self.size])

    def close(self) -> None:
        self._view = None
        try:
            os.unlink(self.path)
        except OSError:
            pass

    def __enter__(self) -> "ProgressBoard":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


def _in_one_blas_thread(function: Callable, item: Any) -> Any:
    with single_threaded_blas():
        return function(item)


def parallel_map(function: Callable, items: Sequence, *, n_jobs: int | None = None,
                 poll: Callable[[int], None] | None = None, poll_interval: float = 0.2) -> list:
    """``[function(item) for item in items]``, on up to ``n_jobs`` worker processes.

    ``function`` may be a closure over arrays (joblib pickles it with cloudpickle); its
    results must be picklable. With one item or one process it runs here, inline. Workers
    run BLAS on one thread. ``poll(finished)`` is called after each item that finishes and
    every ``poll_interval`` seconds while the workers run (progress bars); it runs in a
    thread of the caller.
    """
    items = list(items)
    workers = min(len(items), effective_n_jobs(n_jobs))
    if workers <= 1:
        results = []
        for item in items:
            interrupt.check()
            results.append(function(item))
            if poll is not None:
                poll(len(results))
        return results
    import joblib  # deferred: joblib, only when the work runs in worker processes

    finished = [0]
    stop = threading.Event()

    def ticker() -> None:
        while not stop.wait(poll_interval):
            poll(finished[0])

    thread = threading.Thread(target=ticker, daemon=True) if poll is not None else None
    if thread is not None:
        thread.start()
    try:
        results = []
        runner = joblib.Parallel(n_jobs=workers, return_as="generator")
        # the workers never see a stop request: on one, stop them, which ends the wait here
        with interrupt.watch(shutdown_workers):
            try:
                for result in runner(joblib.delayed(_in_one_blas_thread)(function, item) for item in items):
                    results.append(result)
                    finished[0] = len(results)
            except Exception:
                interrupt.check()  # the workers' end was the stop request's doing
                raise
        interrupt.check()
    finally:
        stop.set()
        if thread is not None:
            thread.join()
    if poll is not None:
        poll(len(results))
    return results


#: loky's own threads, which may fail while the pool they serve is killed on a stop request
_POOL_THREADS = ("ExecutorManagerThread", "QueueFeederThread")


def _quiet_pool_threads() -> None:
    """After a stop request, a failure inside loky's threads (a work item gone from its
    queue as the pool is killed: ``KeyError``) is the stop's doing, not news: it must not
    reach the user as a traceback beside ``robodyn: interrupted``. Other threads' failures
    are reported as before."""
    previous = threading.excepthook
    if getattr(previous, "robodyn_quiet_pool", False):
        return

    def hook(args: threading.ExceptHookArgs) -> None:
        name = getattr(args.thread, "name", "") or ""
        if not any(name.startswith(prefix) for prefix in _POOL_THREADS):
            previous(args)

    hook.robodyn_quiet_pool = True  # type: ignore[attr-defined]
    threading.excepthook = hook


def shutdown_workers() -> None:
    """Stop joblib's worker processes now (after an interrupt), releasing what they hold.

    Does nothing if no worker was ever started in this process. The executor that runs is
    stopped as it is: asking loky for "the reusable executor" with other arguments than
    joblib's would first wait for the running work to finish, however long it takes.
    """
    if "joblib.externals.loky" not in sys.modules:
        return
    from joblib.externals.loky import reusable_executor  # deferred: joblib, only when the work runs in worker processes

    executor = getattr(reusable_executor, "_executor", None)
    if executor is None:
        return
    _quiet_pool_threads()
    try:
        executor.shutdown(wait=True, kill_workers=True)
    except Exception:  # already broken or shut down: nothing left to stop
        pass
