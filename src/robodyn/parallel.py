"""Coarse-grained parallelism over independent problems: one process per core.

The per-joint problems of training are small (P ≈ 131, N ≈ 1000). Measured on the 2-core
machines this project runs on:

- OpenBLAS's own threads cost more than they give at that size, and on a loaded machine
  their spinning makes a 131×131 factorisation 10–100 times slower; so BLAS runs on one
  thread (:func:`single_threaded_blas`).
- Python threads do not help either: one LM epoch is hundreds of NumPy calls of 10–500 µs,
  and the GIL hand-offs between them serialise two threads almost completely.
- Independent processes, each solving its own share of the problems from start to end, do
  scale (they share nothing but the input arrays, inherited by ``fork``).

:func:`fork_map` forks one process fewer than it uses: the calling process takes items
too. Its BLAS is limited to one thread before the fork, so the children inherit that
setting instead of each changing it themselves (which, measured, cost 10–20 ms a child and
left OpenBLAS threads spinning beside the work).

Set ``ROBODYN_WORKERS`` to choose the number of processes (default: the usable cores;
1 runs everything in the calling process).
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import selectors
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from typing import Iterator

__all__ = ["n_workers", "split_rows", "single_threaded_blas", "fork_map"]


def n_workers() -> int:
    """Worker processes for independent problems: ``ROBODYN_WORKERS`` or the usable cores;
    1 while this thread works on an item of :func:`fork_map` (no nested forking)."""
    if getattr(_WORKER, "active", False):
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
    """Limit BLAS/LAPACK to one thread inside the block (threadpoolctl).

    The limit is process-wide: the first block to enter sets it and the last to leave
    restores the previous setting, so nested blocks and blocks in other threads share one
    limit. Processes forked inside a block inherit it and leave it alone.
    """
    global _BLAS_DEPTH, _BLAS_LIMITER
    with _BLAS_LOCK:
        if _BLAS_DEPTH == 0:
            from threadpoolctl import threadpool_limits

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


def fork_map(function: Callable, items: Sequence, *, poll: Callable[[int], None] | None = None,
             poll_interval: float = 0.2) -> list:
    """``[function(item) for item in items]`` on :func:`n_workers` processes.

    The calling process is one of them; the others are forked from it, so ``function`` may
    be a closure over large arrays: only the results travel (pickled, so they must be
    picklable). Items are handed out one at a time to whichever process is free. While a
    process works on an item beside the others, :func:`n_workers` is 1 there, so nested
    calls run inline, and BLAS runs on one thread. Runs inline, with neither of those
    settings, when there is one item, one worker, or no ``fork`` on this platform.

    ``poll`` is called with the number of finished items after each item the calling
    process finishes, every ``poll_interval`` seconds while it waits for the others, and
    once at the end (progress bars). If ``function`` raises, no further items are started,
    the other workers are stopped, and the error of the lowest-numbered failed item is
    raised here (a forked worker's traceback comes with it as a note).
    """
    items = list(items)
    workers = min(len(items), n_workers())
    if workers <= 1 or not hasattr(os, "fork"):
        results = []
        for item in items:
            results.append(function(item))
            if poll is not None:
                poll(len(results))
        return results
    with single_threaded_blas():  # before the fork: the children inherit it
        return _ForkedMap(function, items).run(workers - 1, poll, poll_interval)


_WORKER = threading.local()  # .active: this thread works on a fork_map item
_BLAS_LOCK = threading.Lock()
_BLAS_DEPTH = 0
_BLAS_LIMITER = None  # a forked worker inherits the limit and a depth of 1 or more


def _end_with(parent: int) -> None:
    """Have the kernel end this (forked) process when ``parent`` ends, however it ends, so
    that a killed caller leaves no worker computing (Linux ``PR_SET_PDEATHSIG``; elsewhere
    nothing is done)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent ended before the request was made
        os._exit(1)


@contextmanager
def _as_worker() -> Iterator[None]:
    previous = getattr(_WORKER, "active", False)
    _WORKER.active = True
    try:
        yield
    finally:
        _WORKER.active = previous


def _sendable(index: int, ok: bool, value: object) -> bytes:
    """The pickled message (index, ok, value), or an error message the parent can read when
    the value cannot make the round trip (an unpicklable result, or an exception class
    that cannot be rebuilt from its pickle)."""
    try:
        payload = pickle.dumps((index, ok, value), protocol=pickle.HIGHEST_PROTOCOL)
        if not ok:
            pickle.loads(payload)  # exceptions with custom __init__ may not unpickle
        return payload
    except Exception as problem:  # noqa: BLE001 - reported to the caller instead
        if ok:
            text = f"fork_map: the result of item {index} could not be sent back: {problem!r}"
        else:
            notes = "\n".join(getattr(value, "__notes__", []))
            text = (f"fork_map: item {index} failed with {value!r}, which could not be sent back "
                    f"({problem!r})" + (f"\n{notes}" if notes else ""))
        return pickle.dumps((index, False, RuntimeError(text)), protocol=pickle.HIGHEST_PROTOCOL)


class _ForkedMap:
    """One :func:`fork_map` call: a shared item counter, the children, their result pipes."""

    def __init__(self, function: Callable, items: list):
        self.function, self.items = function, items
        context = multiprocessing.get_context("fork")
        self._next = context.RawValue("q", 0)
        self._lock = context.Lock()
        self.results: dict[int, tuple[bool, object]] = {}  # index -> (ok, value or error)
        self._results_lock = threading.Lock()
        self._reader_error: BaseException | None = None

    def _take(self) -> int:
        """The next item's index (len(items) or more: none left)."""
        with self._lock:
            index = self._next.value
            self._next.value = index + 1
        return index

    def _stop(self) -> None:
        # a timeout: a worker stopped by a signal while holding the lock must not hang us
        locked = self._lock.acquire(timeout=1.0)
        try:
            self._next.value = len(self.items)
        finally:
            if locked:
                self._lock.release()

    def _record(self, index: int, ok: bool, value: object) -> None:
        with self._results_lock:
            self.results[index] = (ok, value)

    def _finished(self) -> int:
        with self._results_lock:
            return len(self.results)

    def _failed(self) -> bool:
        with self._results_lock:
            return self._reader_error is not None or any(not ok for ok, _ in self.results.values())

    def _compute(self, index: int, *, in_child: bool) -> tuple[bool, object]:
        """Run one item; an Exception is returned (and stops the hand-out), not raised.
        A KeyboardInterrupt or SystemExit goes through: the caller then stops everything."""
        try:
            with _as_worker():
                return True, self.function(self.items[index])
        except Exception as error:  # noqa: BLE001 - carried to the caller, re-raised there
            self._stop()
            if in_child:  # the traceback does not survive pickling: keep it as text
                error.add_note(f"in fork_map's worker process {os.getpid()}, item {index}:\n"
                               + traceback.format_exc().rstrip())
            return False, error

    def run(self, children: int, poll, poll_interval: float) -> list:
        pids: list[int] = []
        unread: list[int] = []  # pipe ends no reader thread owns yet: closed here if need be
        reader = None
        completed = False
        parent = os.getpid()
        try:
            for _ in range(children):
                sys.stdout.flush()  # or the children would write the pending output again
                sys.stderr.flush()
                read_end, write_end = os.pipe()
                unread += [read_end, write_end]
                pid = os.fork()
                if pid == 0:
                    for fd in unread:  # its own read end, and the read ends of earlier children
                        if fd != write_end:
                            os.close(fd)
                    self._child(write_end, parent)  # never returns
                pids.append(pid)
                os.close(write_end)
                unread.remove(write_end)
            reader = threading.Thread(target=self._read_results, args=(list(unread),), daemon=True)
            reader.start()
            unread = []  # the reader closes them from now on
            while True:
                index = self._take()
                if index >= len(self.items):
                    break
                ok, value = self._compute(index, in_child=False)
                self._record(index, ok, value)
                if poll is not None:
                    poll(self._finished())
                if not ok:
                    break
            terminated = False
            while reader.is_alive():
                if not terminated and self._failed():  # no need to wait for the others' results
                    self._terminate(pids)
                    terminated = True
                reader.join(poll_interval)
                if poll is not None:
                    poll(self._finished())
            if poll is not None:
                poll(self._finished())
            completed = True
        finally:
            if not completed:  # interrupted or broken: stop the children, do not wait for them
                self._stop()
                self._terminate(pids)
            for fd in unread:
                os.close(fd)
            for pid in pids:
                try:
                    os.waitpid(pid, 0)
                except ChildProcessError:
                    pass
        return self._collect()

    def _terminate(self, pids: list[int]) -> None:
        for pid in pids:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass

    def _collect(self) -> list:
        errors = [value for index, (ok, value) in sorted(self.results.items()) if not ok]
        if errors:
            raise errors[0]
        if self._reader_error is not None:
            raise RuntimeError("fork_map: a worker's message could not be read") from self._reader_error
        missing = [i for i in range(len(self.items)) if i not in self.results]
        if missing:
            raise RuntimeError(f"fork_map: a worker process ended without returning the results of "
                               f"items {missing} (killed by a signal, or out of memory?)")
        return [self.results[i][1] for i in range(len(self.items))]

    def _child(self, write_end: int, parent: int) -> None:
        """A forked worker: take items until none are left, send each result, exit."""
        global _BLAS_LOCK
        status = 0
        try:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            _end_with(parent)
            _BLAS_LOCK = threading.Lock()  # another thread of the parent may have held it
            with os.fdopen(write_end, "wb") as out:
                while True:
                    index = self._take()
                    if index >= len(self.items):
                        break
                    ok, value = self._compute(index, in_child=True)
                    payload = _sendable(index, ok, value)
                    out.write(len(payload).to_bytes(8, "little"))
                    out.write(payload)
                    out.flush()
                    if not ok:
                        break
        except BaseException:  # noqa: BLE001 - the parent reports the missing results
            status = 1
        finally:
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(status)

    def _read_results(self, pipes: list[int]) -> None:
        """Reader thread of the calling process: decode the children's messages until every
        pipe is closed (a child that ends closes its pipe). A message that cannot be decoded
        stops the hand-out and is reported by :meth:`_collect`; the pipes are read to their
        end all the same, so that no child blocks writing."""
        buffers = {fd: bytearray() for fd in pipes}
        try:
            with selectors.DefaultSelector() as selector:
                for fd in pipes:
                    selector.register(fd, selectors.EVENT_READ)
                open_pipes = set(pipes)
                while open_pipes:
                    for key, _ in selector.select():
                        fd = key.fd
                        chunk = os.read(fd, 1 << 20)
                        if not chunk:
                            selector.unregister(fd)
                            open_pipes.discard(fd)
                            continue
                        if self._reader_error is not None:
                            continue  # read to the end so that no child blocks, keep nothing
                        buffer = buffers[fd]
                        buffer += chunk
                        while len(buffer) >= 8 and self._reader_error is None:
                            size = int.from_bytes(buffer[:8], "little")
                            if len(buffer) < 8 + size:
                                break
                            try:
                                with memoryview(buffer) as view:
                                    index, ok, value = pickle.loads(view[8:8 + size])
                            except Exception as error:  # noqa: BLE001 - reported by _collect
                                with self._results_lock:
                                    self._reader_error = error
                                self._stop()
                                break
                            del buffer[:8 + size]
                            self._record(index, ok, value)
        finally:
            for fd in pipes:
                os.close(fd)
