"""Build hook: record the git commit a wheel or an installed copy is built from.

``pip install .`` from a clone builds robodyn in the clone, where git can still tell the
commit; the installed package has no ``.git`` beside it. This hook writes
``robodyn/_build_commit.json`` (``{"commit": <40 hex digits>, "dirty": bool}``) into the
build, and :func:`robodyn.reproduction.provenance.git_state` reads it where no checkout is
found. Where git is missing or the source is not a checkout, nothing is written and the
commit stays unknown; the build never fails for it. Everything else is in ``pyproject.toml``.
"""

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


def _git(*args: str) -> str | None:
    git = shutil.which("git")
    if git is None:
        return None
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0", "LC_ALL": "C"}
    try:
        done = subprocess.run([git, "-C", str(HERE), *args], capture_output=True, text=True, timeout=10,
                              env=env, stdin=subprocess.DEVNULL, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


class BuildPyWithCommit(build_py):
    """``build_py`` that also writes the commit of the source checkout into the package."""

    def run(self) -> None:
        super().run()
        commit = _git("rev-parse", "--verify", "HEAD")
        if commit is None or not re.fullmatch(r"[0-9a-f]{40}", commit):
            return
        status = _git("status", "--porcelain", "--untracked-files=no")
        target = Path(self.build_lib) / "robodyn" / "_build_commit.json"
        target.write_text(json.dumps({"commit": commit, "dirty": bool(status)}) + "\n")


setup(cmdclass={"build_py": BuildPyWithCommit})
