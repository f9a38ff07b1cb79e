"""The command line's one channel for warnings: ``robodyn: warning: <message>`` on stderr.

Inside :func:`warning_channel` (the whole of a verb's run, :func:`robodyn.cli.main`) every
Python warning that reaches ``warnings.showwarning`` (robodyn's own
``RankDeficientWarning``, ``SingularInertiaWarning``, ``LogWarning``, and any a library
raises and its filters let through) is printed as one line, without the source path and
line Python's default format adds. Robodyn's own warnings are said once per message: one
that every episode or chunk repeats is printed once. The verbs' own findings (training
advice, log warnings) go through :func:`say`, the same channel.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["say", "warning_channel"]

#: The messages already said in this run (robodyn's own warnings and :func:`say`).
_said: set[str] = set()


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def say(message: object) -> None:
    """Print ``robodyn: warning: <message>`` (one line) on stderr, once per message."""
    text = _one_line(message)
    if text in _said:
        return
    _said.add(text)
    print(f"robodyn: warning: {text}", file=sys.stderr)


def _show(message, category, filename, lineno, file=None, line=None) -> None:
    if getattr(category, "__module__", "").split(".")[0] == "robodyn":
        say(message)
    else:  # a library's: its filters already decided how often; name its kind
        print(f"robodyn: warning: {_one_line(message)} ({category.__name__})", file=sys.stderr)


@contextmanager
def warning_channel() -> Iterator[None]:
    """Route every warning shown inside the block to :func:`say`'s one-line format; the
    warning filters and ``showwarning`` are restored on exit."""
    _said.clear()
    with warnings.catch_warnings():  # the filters stay the user's (-W, PYTHONWARNINGS)
        warnings.showwarning = _show
        yield
