"""Atomic file output.

A file robodyn writes is either the complete new content or, if anything fails, the old
content untouched: the bytes go to a temporary file in the target's directory, are flushed
and fsync'ed, and the temporary file is then renamed onto the target with :func:`os.replace`
(atomic on POSIX and Windows within one file system). If writing raises, the temporary file
is removed, so nothing is left behind.

Failures of the file system are reported as :class:`robodyn.errors.OutputError` (a
``RobodynError`` and an ``OSError``) with a one-line message naming the path and the fix.
Call :func:`check_writable` before long work so that it does not run only to fail at the end.

Temporary files are named ``.<stem>.<random>.tmp<suffix>`` beside the target (the stem cut
short where the name would pass the file system's limit); they keep the target's suffix so
that writers which append an extension (``numpy.savez`` adds ``.npz``) do not rename them.
A target name longer than the file system allows is refused by :func:`check_writable`,
before any work.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO, Any

from robodyn import interrupt
from robodyn.errors import OutputError, RobodynError

__all__ = ["check_writable", "check_name_length", "atomic_write", "atomic_path"]

_FIX_DIR = "create it first (mkdir -p {d!s}) or choose another output path"


def check_writable(path: str | os.PathLike[str]) -> Path:
    """Check, without writing anything, that `path` can be (over)written atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The output file.

    Returns
    -------
    pathlib.Path
        `path` as a :class:`~pathlib.Path`.

    Raises
    ------
    OutputError
        If the directory of `path` does not exist, is not a directory or is not writable,
        if `path` is an existing directory, or if `path` is an existing read-only file.
    """
    target = Path(path)
    parent = target.parent
    check_name_length(target)
    if target.is_dir():
        raise OutputError(
            f"cannot write '{target}': it is a directory; fix: give a file name, "
            f"e.g. '{target / 'out'}' with the right extension"
        )
    if not parent.exists():
        raise OutputError(
            f"cannot write '{target}': directory '{parent}' does not exist; "
            f"fix: {_FIX_DIR.format(d=parent)}"
        )
    if not parent.is_dir():
        raise OutputError(
            f"cannot write '{target}': '{parent}' is not a directory; "
            "fix: choose an output path inside an existing directory"
        )
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(
            f"cannot write '{target}': directory '{parent}' is not writable; "
            "fix: change its permissions or choose another output path"
        )
    # os.replace would overwrite a read-only file in a writable directory; respect the intent.
    if target.exists() and not os.access(target, os.W_OK):
        raise OutputError(
            f"cannot write '{target}': the file exists and is read-only; "
            "fix: make it writable (chmod u+w) or choose another output path"
        )
    return target


def _name_max(directory: Path) -> int:
    """The longest file name the file system of ``directory`` allows, bytes (255 if unknown)."""
    try:
        return int(os.pathconf(directory if directory.exists() else ".", "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def check_name_length(target: str | os.PathLike[str]) -> None:
    """Refuse (OutputError) a name or path longer than the file system allows."""
    target = Path(target)
    limit = _name_max(target.parent)
    length = len(os.fsencode(target.name))
    if length > limit:
        raise OutputError(
            f"cannot write '{str(target)[:60]}…': the file name has {length} bytes, more than the "
            f"{limit} its file system allows; fix: choose a shorter output name")
    if len(os.fsencode(str(target.absolute()))) >= 4096:
        raise OutputError(f"cannot write '{str(target)[:60]}…': the path is longer than the system allows; "
                          "fix: choose a shorter output path")


def _temp_name(target: Path, token: str) -> str:
    """``.<stem>.<token>.tmp<suffix>``, the stem shortened to keep within the name limit."""
    extra = f"..{token}.tmp{target.suffix}"
    room = _name_max(target.parent) - len(os.fsencode(extra))
    stem = os.fsencode(target.stem)[: max(0, room)].decode("utf-8", "ignore")
    return f".{stem}.{token}.tmp{target.suffix}"


def _create_temp(target: Path) -> tuple[int, Path]:
    """Create and open a fresh temporary file beside `target`; return (fd, path)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    last: OSError | None = None
    for _ in range(100):
        tmp = target.with_name(_temp_name(target, secrets.token_hex(4)))
        try:
            # Mode 0o666 so that the umask, not mkstemp's 0o600, decides the permissions.
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError as exc:
            last = exc
        except OSError as exc:
            raise _output_error(target, exc) from exc
    raise _output_error(target, last if last is not None else OSError("no free name"))


def _output_error(target: Path, exc: BaseException) -> OutputError:
    reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
    reason = " ".join(str(reason).split())
    return OutputError(
        f"could not write '{target}': {reason}; "
        "fix: check free space and permissions, or choose another output path"
    )


def _remove_quietly(path: Path) -> None:
    with suppress(OSError):
        path.unlink(missing_ok=True)


def _fsync_dir(directory: Path) -> None:
    """Persist the rename itself; not possible everywhere (e.g. Windows), hence best effort."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_BINARY", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fail(tmp: Path, target: Path, exc: BaseException) -> BaseException:
    """Clean up after a failed write and return the exception to raise."""
    _remove_quietly(tmp)
    if isinstance(exc, OSError) and not isinstance(exc, RobodynError):
        return _output_error(target, exc)
    return exc


def atomic_write(
    path: str | os.PathLike[str],
    write_fn: Callable[[IO[Any]], object],
    *,
    text: bool = False,
) -> Path:
    """Write a file atomically through an open file object.

    Parameters
    ----------
    path : str or os.PathLike
        The target file; its directory must exist and be writable (see
        :func:`check_writable`, called first).
    write_fn : callable
        ``write_fn(f)`` writes the whole content to the open file object `f` (binary, or
        text if `text`). Writing through `f` rather than a file name keeps writers such as
        ``numpy.savez`` from appending an extension.
    text : bool, default False
        Open `f` in text mode (UTF-8, ``"\\n"`` line endings) instead of binary.

    Returns
    -------
    pathlib.Path
        The target path.

    Raises
    ------
    OutputError
        If the target cannot be written (see :func:`check_writable`) or the file system
        fails while writing; the target is then untouched and no temporary file remains.
    Exception
        Whatever `write_fn` raises, unchanged (``OSError`` becomes :class:`OutputError`),
        after the same clean-up.
    """
    with atomic_path(path) as tmp:
        if text:
            f = open(tmp, "w", encoding="utf-8", newline="\n")
        else:
            f = open(tmp, "wb")
        with f:
            write_fn(f)
    return Path(path)


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Context manager yielding a temporary path to write by name; renamed onto `path` on success.

    Use it for writers that only take a file name. The temporary path has the same suffix
    as `path`. On a clean exit the file is fsync'ed and renamed onto `path`; if the body
    raises, the temporary file is removed and the target is untouched.

    Parameters
    ----------
    path : str or os.PathLike
        The target file (checked with :func:`check_writable` first).

    Yields
    ------
    pathlib.Path
        The temporary file (already created, empty) to write.

    Raises
    ------
    OutputError
        As for :func:`atomic_write`.
    """
    target = check_writable(path)
    fd, tmp = _create_temp(target)
    os.close(fd)
    try:
        with interrupt.temporary(tmp):  # removed even if a second signal ends the process
            yield tmp
            _fsync_file(tmp)
            interrupt.check()  # after a stop request no output is put in place, however complete
            os.replace(tmp, target)
    except BaseException as exc:
        err = _fail(tmp, target, exc)
        if err is exc:
            raise
        raise err from exc
    _fsync_dir(target.parent)
