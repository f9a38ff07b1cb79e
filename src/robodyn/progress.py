"""Progress bars (tqdm) that start no thread.

tqdm normally starts a monitor thread with its first bar. robodyn forks worker processes
while bars are open (:func:`robodyn.parallel.fork_map`), and forking a process that runs
other threads is a hazard (a lock held by the other thread stays held in the child; Python
3.12 and later warn about it). These bars do without the monitor, which only refreshes a
bar that has stopped moving.
"""

from __future__ import annotations

from tqdm.auto import tqdm as _tqdm

__all__ = ["progress_bar"]


class _Bar(_tqdm):
    monitor_interval = 0  # no monitor thread


def progress_bar(*args, **kwargs) -> _tqdm:
    """``tqdm.auto.tqdm(*args, **kwargs)`` without its monitor thread."""
    return _Bar(*args, **kwargs)
