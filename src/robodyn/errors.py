"""Typed exceptions of robodyn.

Every exception robodyn raises on purpose derives from :class:`RobodynError`, and its message
is one line that names the file (or ``<array>`` for in-memory input), the key or column at
fault, and the fix, in the form ``"<source>: <problem>; fix: <what to do>"``.

The command line maps :class:`RobodynError` (and :class:`ValueError`) to exit status 2 and
prints that one line, so these messages are what a user sees.

Hierarchy
---------
- :class:`RobodynError` (``Exception``): base class.
- :class:`DataError` (also ``ValueError``): bad dataset input (arrays, ``.npz``/``.csv`` files,
  dataset ``meta``).
- :class:`ModelFileError` (also ``ValueError``): bad model file.
- :class:`UsageError` (also ``ValueError``): an option or argument that cannot be used as given
  (e.g. ``degrees=True`` for an ``.npz`` dataset).
- :class:`OutputError` (also ``OSError``): an output path that cannot be written (missing or
  read-only directory, target is a directory, disk full). It is an ``OSError`` because the
  cause is the file system, not the values; it is still a :class:`RobodynError`, so the CLI
  reports it as bad input (exit 2).
"""

from __future__ import annotations

__all__ = ["RobodynError", "DataError", "ModelFileError", "UsageError", "OutputError"]


class RobodynError(Exception):
    """Base class of every error robodyn raises on purpose (one-line message)."""


class DataError(RobodynError, ValueError):
    """Bad dataset input: missing key/column, wrong shape, NaN/Inf, non-uniform time, ..."""


class ModelFileError(RobodynError, ValueError):
    """Bad model file: missing weights, unknown format version, mismatch with the data."""


class UsageError(RobodynError, ValueError):
    """An option or argument that cannot be used as given."""


class OutputError(RobodynError, OSError):
    """An output path that cannot be written (directory missing or read-only, disk full)."""
