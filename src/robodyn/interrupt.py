"""A stop request: set by the command line's signal handlers, honoured at safe points.

A signal handler that raises lands wherever the interpreter happens to be: inside numba's
JIT compiler a ``ctypes`` callback swallowed the exception, and a SIGTERM was lost while
training went on. So the handlers of :mod:`robodyn.cli` only record the request
(:func:`request`), and robodyn's long loops call :func:`check` at points where stopping
leaves nothing half done: every Levenberg–Marquardt epoch and damping trial, every
simulated sample, every iteration of an excitation optimisation, every episode of a fit,
every item of a parallel map and every chunk of a prediction, and before an output file is
renamed into place (:mod:`robodyn.io.atomic`). There :func:`check` raises
:class:`Interrupted`, and the clean-up (``finally`` blocks, temporary files) runs as for
any other exception.

Worker processes never see the request: :func:`robodyn.parallel.parallel_map` stops its
workers when one arrives (:func:`watch`). Code that never installs robodyn's handlers
(the Python API in a notebook) is not affected: nothing there sets a request.

A second signal ends the process at once, without waiting for a safe point; the temporary
files and folders registered with :func:`temporary` are removed first
(:func:`remove_temporaries`), so no half-written file is left even then.
"""

from __future__ import annotations

import os
import shutil
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["Interrupted", "check", "clear", "remove_temporaries", "request", "requested", "temporary", "watch"]

#: The signal number of the pending request, or None. A plain global: the signal handler
#: writes it (one store, safe at any moment), the loops read it.
_pending: int | None = None
#: Temporary files and folders that exist now (see :func:`temporary`).
_temporaries: dict[str, None] = {}


class Interrupted(BaseException):
    """A stop request honoured at a safe point.

    A ``BaseException``, like ``KeyboardInterrupt``: ``except Exception`` lets it through.

    Parameters
    ----------
    signum : int
        The signal that asked for the stop (``signal.SIGINT``, ``signal.SIGTERM``).
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)


def request(signum: int) -> None:
    """Record a stop request (what a signal handler calls; it does nothing else)."""
    global _pending
    _pending = int(signum)


def requested() -> int | None:
    """The signal number of the pending stop request, or None."""
    return _pending


def clear() -> None:
    """Forget the pending request (the command line does it when it starts a run)."""
    global _pending
    _pending = None


def check() -> None:
    """Raise :class:`Interrupted` if a stop was requested; otherwise return at once."""
    if _pending is not None:
        raise Interrupted(_pending)


@contextmanager
def watch(on_request: Callable[[], None], interval: float = 0.05) -> Iterator[None]:
    """Call ``on_request()`` once, from a thread of its own, if a stop is requested inside
    the block (checked every ``interval`` s); for code that waits on other processes and
    so reaches no :func:`check` of its own."""
    stop = threading.Event()

    def watcher() -> None:
        while not stop.wait(interval):
            if _pending is not None:
                on_request()
                return

    thread = threading.Thread(target=watcher, name="robodyn-interrupt-watch", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


@contextmanager
def temporary(path: str | os.PathLike[str]) -> Iterator[None]:
    """Register the temporary file or folder ``path`` while the block runs, for
    :func:`remove_temporaries` (the block itself removes it or puts it in place)."""
    key = os.fspath(path)
    _temporaries[key] = None
    try:
        yield
    finally:
        _temporaries.pop(key, None)


def remove_temporaries() -> None:
    """Remove every registered temporary file and folder now (before an immediate exit)."""
    for key in list(_temporaries):
        if os.path.isdir(key) and not os.path.islink(key):
            shutil.rmtree(key, ignore_errors=True)
        else:
            try:
                os.unlink(key)
            except OSError:
                pass
