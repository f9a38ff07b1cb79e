"""Coarse-grained parallelism over independent problems: one process per core.

The per-joint problems of training are small (P ≈ 131, N ≈ 1000). Measured on the 2-core
machines this project runs on:

- OpenBLAS's own threads cost more than they give at that size, and on a loaded machine
  their spinning makes a 131×131 factorisation 10–100 times slower; so BLAS runs on one
  thread (:func:`single_threaded_blas`).
- Python threads do not help either: one LM epoch is hundreds of NumPy calls of 10–500 µs,
  and the GIL hand-offs between them serialise two threads almost completely.
- Independent processes, each solving its own group of joints from start to end, do
  scale (they share nothing but the input arrays, inherited by ``fork``).

Set ``ROBODYN_WORKERS`` to choose the number of processes (default: the usable cores;
1 runs everything in the calling process).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import Iterator

__all__ = ["n_workers", "split_rows", "single_threaded_blas", "fork_map"]


def n_workers() -> int:
    """Worker processes for independent problems: ``ROBODYN_WORKERS`` or the usable cores;
    1 inside a worker process (no nested forking)."""
    if _IN_WORKER:
        return 1
    configured = os.environ.get("ROBODYN_WORKERS")
    if configured:
        try:
            value = int(configured)
        except ValueError:
            value = 0
        if value < 1:
            raise ValueError(f"ROBODYN_WORKERS must be a positive integer, got {configured!r}")
        return value
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def split_rows(count: int, parts: int | None = None) -> list[slice]:
    """Split ``range(count)`` into at most ``parts`` contiguous, nearly equal slices
    (default: :func:`n_workers` parts)."""
    parts = max(1, min(count, n_workers() if parts is None else parts))
    bounds = [round(i * count / parts) for i in range(parts + 1)]
    return [slice(bounds[i], bounds[i + 1]) for i in range(parts) if bounds[i + 1] > bounds[i]]


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Limit BLAS/LAPACK to one thread inside the block (threadpoolctl)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


def fork_map(function: Callable, items: Sequence, *, poll: Callable[[int], None] | None = None,
             poll_interval: float = 0.2) -> list:
    """``[function(item) for item in items]`` on :func:`n_workers` forked processes.

    Children inherit the parent's memory (``fork``), so ``function`` may be a closure
    over large arrays; only the items' indices go out and the results come back
    (pickled). Inside a child, :func:`n_workers` is 1, so nested calls run inline. Runs
    inline when there is one item, one worker, or no ``fork`` on this platform. ``poll``
    is called with the number of finished items every ``poll_interval`` seconds while
    waiting (progress bars).
    """
    items = list(items)
    workers = min(len(items), n_workers())
    if workers <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        results = []
        for item in items:
            results.append(function(item))
            if poll is not None:
                poll(len(results))
        return results
    global _FORKED
    _FORKED = (function, items)  # inherited by the children, which look items up by index
    try:
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = [pool.submit(_call_forked, index) for index in range(len(items))]
            pending = set(futures)
            while pending:
                done, pending = wait(pending, timeout=poll_interval, return_when=FIRST_EXCEPTION)
                if poll is not None:
                    poll(len(futures) - len(pending))
                if any(f.exception() is not None for f in done):
                    for future in pending:
                        future.cancel()
                    break
            return [future.result() for future in futures]
    finally:
        _FORKED = None


_FORKED: tuple[Callable, list] | None = None
_IN_WORKER = False


def _call_forked(index: int):
    global _IN_WORKER
    _IN_WORKER = True
    assert _FORKED is not None, "fork_map's function was not inherited"
    function, items = _FORKED
    return function(items[index])
