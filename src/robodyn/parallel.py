"""Coarse-grained parallelism over independent problems, with single-threaded BLAS.

The per-joint problems of training are small (P ≈ 131, N ≈ 1000): OpenBLAS's own threads
cost more than they give at that size, and on a loaded machine its spinning threads make a
131×131 factorisation 10–100 times slower. robodyn therefore runs BLAS on one thread per
worker and spreads independent problems (joints) over a pool of workers, one per core.
NumPy and LAPACK release the GIL, so threads suffice.

Set ``ROBODYN_WORKERS`` to choose the pool size (default: the number of usable cores).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Iterator, TypeVar

__all__ = ["n_workers", "map_parallel", "single_threaded_blas", "split_rows"]

T = TypeVar("T")
_POOL: ThreadPoolExecutor | None = None


def n_workers() -> int:
    """Worker threads for independent problems: ``ROBODYN_WORKERS`` or the usable cores."""
    configured = os.environ.get("ROBODYN_WORKERS")
    if configured:
        try:
            return max(1, int(configured))
        except ValueError:
            raise ValueError(f"ROBODYN_WORKERS must be a positive integer, got {configured!r}") from None
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _pool() -> ThreadPoolExecutor:
    global _POOL
    workers = n_workers()
    if _POOL is None or _POOL._max_workers != workers:
        _POOL = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="robodyn")
    return _POOL


def map_parallel(function: Callable[[T], object], items: Iterable[T]) -> list:
    """``[function(item) for item in items]``, spread over the worker threads.

    Runs inline when there is one worker or one item (no thread overhead).
    """
    items = list(items)
    if len(items) <= 1 or n_workers() == 1:
        return [function(item) for item in items]
    return list(_pool().map(function, items))


def split_rows(count: int, parts: int | None = None) -> list[slice]:
    """Split ``range(count)`` into at most ``parts`` contiguous slices (default: workers)."""
    parts = max(1, min(count, n_workers() if parts is None else parts))
    bounds = [round(i * count / parts) for i in range(parts + 1)]
    return [slice(bounds[i], bounds[i + 1]) for i in range(parts) if bounds[i + 1] > bounds[i]]


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Limit BLAS/LAPACK to one thread inside the block (threadpoolctl)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield
