"""Progress bars (tqdm) that start no thread.

tqdm normally starts a monitor thread with its first bar, which only refreshes a bar that
has stopped moving. robodyn's bars do without it: a library that starts threads behind its
caller's back makes forking unsafe for the caller (a lock held by that thread stays held in
the child; Python 3.12 and later warn about it).
"""

from __future__ import annotations

from tqdm.auto import tqdm as _tqdm

__all__ = ["progress_bar"]


class _Bar(_tqdm):
    monitor_interval = 0  # no monitor thread


def progress_bar(*args, **kwargs) -> _tqdm:
    """``tqdm.auto.tqdm(*args, **kwargs)`` without its monitor thread."""
    return _Bar(*args, **kwargs)
