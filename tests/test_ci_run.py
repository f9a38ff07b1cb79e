""".ci/run: the README's test command first, exactly as written, then the slow tests; pytest's
"no tests collected" (exit status 5) fails the run with a message, never silently."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def ci_run(tmp_path: Path, readme_command: str, slow_status: int) -> subprocess.CompletedProcess:
    """.ci/run in a copy of the repository's skeleton whose README's command is
    `readme_command` and whose `.venv` holds a `python` that exits `slow_status` (and logs)."""
    (tmp_path / ".ci").mkdir()
    shutil.copy(ROOT / ".ci" / "run", tmp_path / ".ci" / "run")
    (tmp_path / "README.md").write_text(f"# x\n\n<!-- test-command -->\n```\n{readme_command}\n```\n")
    bin_dir = tmp_path / ".venv" / "bin"
    bin_dir.mkdir(parents=True)
    (bin_dir / "activate").write_text(f'PATH="{bin_dir}:$PATH"\n')
    (bin_dir / "python").write_text(f'#!/usr/bin/env bash\necho "slow: $*" >> "{tmp_path}/log"\nexit {slow_status}\n')
    (bin_dir / "python").chmod(0o755)
    return subprocess.run(["bash", str(tmp_path / ".ci" / "run")], capture_output=True, text=True,
                          timeout=600)  # a hang guard: the run takes milliseconds


def test_the_readme_command_runs_first_then_the_slow_tests(tmp_path):
    done = ci_run(tmp_path, 'echo "readme ran" >> log', 0)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "log").read_text().splitlines() == [
        "readme ran", "slow: -m pytest -q -m slow and not full --durations=10"]
    assert "+ echo \"readme ran\" >> log" in done.stdout  # echoed as the README writes it


@pytest.mark.parametrize("readme_status, slow_status, label", [(5, 0, "the README's test command"),
                                                                (0, 5, "the slow tests")])
def test_no_tests_collected_fails_with_a_message(tmp_path, readme_status, slow_status, label):
    done = ci_run(tmp_path, f"exit {readme_status}", slow_status)
    assert done.returncode == 5
    assert f".ci/run: {label} collected no tests (pytest exit status 5)" in done.stderr


def test_a_failing_readme_command_stops_the_run(tmp_path):
    done = ci_run(tmp_path, "exit 1", 0)
    assert done.returncode == 1 and "the README's test command failed (exit status 1)" in done.stderr
    assert not (tmp_path / "log").exists()  # the slow tests did not run
