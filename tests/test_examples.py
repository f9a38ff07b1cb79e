"""The examples a newcomer runs must run."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parents[1] / "examples").glob("*.py"))
#: s: a guard against a hung example, not a speed test: an example's minute of CPU work can
#: take ten times that on a machine shared by many jobs.
HANG_GUARD = 1800


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(script):
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=HANG_GUARD)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip(), f"{script.name} printed nothing"


def test_there_are_examples():
    assert EXAMPLES
