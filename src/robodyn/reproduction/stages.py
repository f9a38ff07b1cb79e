"""One line per stage of a long command, for a log file (no terminal, so no progress bar).

``robodyn reproduce`` runs for minutes with its second part; where stderr is not a
terminal its progress bars are off, and these lines say what runs, how long it has run
and roughly how long is left::

    robodyn reproduce: [7/8] second part: fit and evaluate 40 models … 41 s elapsed, ~2 min left
    robodyn reproduce: [7/8] second part: 12 of 40 fits done … 20 min elapsed, ~40 min left

The estimate of what is left is ``elapsed · (1 − f) / f``, with ``f`` the share of the work
done: each stage carries a share (its part of a default run's time on 2 cores), and a stage
that counts items (fits) adds its share in proportion to the items finished. A rough guide
that steadies as the run goes; nothing is estimated before the first stage has finished.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Callable, TextIO

__all__ = ["StageLog", "format_duration"]


def format_duration(seconds: float) -> str:
    """``"41 s"``, ``"12 min"``, ``"1 h 04 min"``: a duration for people (seconds ≥ 0)."""
    seconds = max(0.0, float(seconds))
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = round(seconds / 60)
    if minutes < 90:
        return f"{minutes} min"
    return f"{minutes // 60} h {minutes % 60:02d} min"


class StageLog:
    """Announce stages (and counted items within one) as lines on a stream.

    Parameters
    ----------
    stages : sequence of (str, float)
        Each stage's key and its share of the run's time (any positive scale; normalised).
    prefix : str
        Start of every line (``"robodyn reproduce"``).
    stream : text file, optional
        Where the lines go (default: ``sys.stderr`` at each line).
    enabled : bool
        False: every call is a no-op (the bars show instead, or silence was asked for).
    clock : callable, optional
        Seconds, monotonic (default :func:`time.perf_counter`; tests pass their own).
    """

    def __init__(self, stages, *, prefix: str, stream: TextIO | None = None, enabled: bool = True,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.keys = [key for key, _ in stages]
        total = float(sum(share for _, share in stages))
        self.shares = [share / total for _, share in stages]
        self.prefix, self.stream, self.enabled, self.clock = prefix, stream, enabled, clock
        self.started = clock()
        self.index = -1
        self.decile = 0

    def _done_share(self, fraction: float = 0.0) -> float:
        return sum(self.shares[: self.index]) + self.shares[self.index] * fraction

    def _line(self, text: str, fraction: float = 0.0) -> None:
        elapsed = self.clock() - self.started
        done = self._done_share(fraction)
        left = f", ~{format_duration(elapsed * (1 - done) / done)} left" if done > 1e-9 else ""
        stream = self.stream if self.stream is not None else sys.stderr
        print(f"{self.prefix}: [{self.index + 1}/{len(self.keys)}] {text} … "
              f"{format_duration(elapsed)} elapsed{left}", file=stream, flush=True)

    def start(self, key: str, text: str | None = None) -> None:
        """Stage ``key`` begins (the stages come in the order given); ``text`` describes it."""
        self.index = self.keys.index(key)
        self.decile = 0
        if self.enabled:
            self._line(text or key)

    def advance(self, done: int, total: int, what: str = "fits") -> None:
        """``done`` of the current stage's ``total`` items have finished: a line at each
        tenth passed (repeated calls with the same count print nothing)."""
        if not self.enabled or total <= 0:
            return
        decile = math.floor(10 * done / total)
        if decile > self.decile and done < total:
            self.decile = decile
            self._line(f"{self.keys[self.index]}: {done} of {total} {what} done", done / total)

    def finish(self, text: str = "done") -> None:
        """The run has ended: its total time."""
        if self.enabled:
            stream = self.stream if self.stream is not None else sys.stderr
            print(f"{self.prefix}: {text} in {format_duration(self.clock() - self.started)}", file=stream,
                  flush=True)
