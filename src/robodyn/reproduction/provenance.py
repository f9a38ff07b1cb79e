"""Where a result came from: robodyn's version and commit, and the versions it ran with.

Kept in a module of its own so that every verb that writes results can record the same
provenance (``robodyn reproduce`` writes it into ``results.json`` under ``"environment"``
and into ``report.md``).

The git commit is read where robodyn runs from a source checkout (the package's own files
tracked by git in a work tree, and a ``git`` program on the PATH), or else from
``_build_commit.json``, which the build (``setup.py``) writes into an installed copy built
from a checkout (``pip install .`` in a clone). Anything else (a wheel built without git,
a repository git will not read, a damaged file) gives ``None``, never an error.
"""

from __future__ import annotations

import importlib
import json
import os
import platform
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

from .._version import __version__

__all__ = ["LIBRARIES", "environment", "git_state"]

#: key in :func:`environment` -> importable module whose ``__version__`` is recorded
LIBRARIES: dict[str, str] = {
    "numpy": "numpy",
    "scipy": "scipy",
    "pinocchio": "pinocchio",
    "matplotlib": "matplotlib",
}

#: written by the build into an installed copy (see setup.py)
BUILD_COMMIT_FILE = "_build_commit.json"
#: seconds a git call may take before the commit is reported unknown
_GIT_TIMEOUT_S = 5.0
_SHA = re.compile(r"[0-9a-f]{40}")


def _module_version(module: str) -> str | None:
    try:
        return str(importlib.import_module(module).__version__)
    except Exception:  # not installed, or broken: the provenance says so instead of failing
        return None


def _git(package_dir: Path, *args: str) -> str | None:
    """stdout of ``git -C package_dir args`` (stripped), or None if git fails in any way."""
    git = shutil.which("git")
    if git is None:
        return None
    # no optional locks: reading the state must not write the index of someone's work tree
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0", "LC_ALL": "C"}
    try:
        done = subprocess.run([git, "-C", str(package_dir), *args], capture_output=True, text=True,
                              timeout=_GIT_TIMEOUT_S, env=env, stdin=subprocess.DEVNULL, check=False)
    except (OSError, subprocess.SubprocessError, ValueError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_state(package_dir: str | os.PathLike | None = None) -> dict[str, Any]:
    """The commit of the source checkout robodyn runs from, and whether it is dirty.

    Parameters
    ----------
    package_dir : path, optional
        Folder of the package's source files (default: robodyn's own).

    Returns
    -------
    dict
        ``{"commit": <40 lowercase hex digits> or None, "dirty": bool or None}``. ``dirty``
        is True where tracked files differ from that commit (staged or not; untracked files
        are not counted); both are None where the folder is not a git-tracked source
        checkout or git cannot tell.
    """
    # the robodyn package's folder (this module lies in robodyn/reproduction/)
    folder = Path(package_dir) if package_dir is not None else Path(__file__).resolve().parents[1]
    unknown: dict[str, Any] = {"commit": None, "dirty": None}
    if not folder.is_dir():
        return unknown
    # a wheel installed into a virtual environment inside some checkout is not that checkout:
    # the package's own __init__.py must be one of git's tracked files
    if _git(folder, "ls-files", "--error-unmatch", "--", "__init__.py") is None:
        return _build_commit(folder) or unknown
    commit = _git(folder, "rev-parse", "--verify", "HEAD")
    if commit is None or not _SHA.fullmatch(commit):
        return unknown
    status = _git(folder, "status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def _build_commit(folder: Path) -> dict[str, Any] | None:
    """The commit recorded at build time beside the installed package, or None."""
    path = folder / BUILD_COMMIT_FILE
    try:
        if not path.is_file() or path.stat().st_size > 1024:
            return None
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict):
        return None
    commit, dirty = doc.get("commit"), doc.get("dirty")
    if not isinstance(commit, str) or not _SHA.fullmatch(commit) or not isinstance(dirty, bool):
        return None
    return {"commit": commit, "dirty": dirty}


def environment() -> dict[str, Any]:
    """Provenance of a run: robodyn's version and commit, Python's and the libraries' versions.

    Returns
    -------
    dict
        JSON-ready: ``robodyn`` (version), ``commit`` (40 hex digits or None), ``dirty``
        (bool or None; see :func:`git_state`), ``python``, ``numpy``, ``scipy``,
        ``pinocchio``, ``matplotlib`` (version strings, None where a library cannot be
        imported) and ``platform`` (operating system and processor, one string).
    """
    out: dict[str, Any] = {"robodyn": __version__, **git_state(), "python": platform.python_version()}
    for key, module in LIBRARIES.items():
        out[key] = _module_version(module)
    out["platform"] = platform.platform()
    return out
