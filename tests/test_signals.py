"""Real signals to a real ``robodyn`` process: every verb ends with 130 (SIGINT) or 143
(SIGTERM) and one line, removes its temporary files, leaves earlier results as they were,
and leaves no worker process behind.

Each process is started in a session of its own with SIGINT at its default (a background
shell job would ignore it), and the signal goes to the robodyn process alone, not its group.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads /proc for leftover workers")


def _start(argv: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "robodyn", *argv], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


#: one line per stage of ``robodyn reproduce`` when stderr is no terminal (robodyn.reproduction.stages)
STAGE_LINE = re.compile(r"robodyn reproduce: (\[\d+/\d+\]|done)")


def _session_members(sid: int) -> list[int]:
    members = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == sid:  # field 6 of stat, the session id
                members.append(int(entry.name))
    return members


def _handles(pid: int, signum: int) -> bool:
    """Whether the process has a handler for ``signum`` (its SigCgt mask in /proc)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    except OSError:
        pass
    return False


#: Seconds from a signal to the exit beyond which it was not acted on promptly: robodyn checks
#: its stop flag at every epoch, step and stage (well under a second of work); a loaded machine
#: may delay a process by seconds, so the bound is generous (the work the commands were given
#: would take hours).
LATE = 30.0


def _interrupt(process: subprocess.Popen, signum: int, after: float) -> tuple[int, str, float]:
    """Send ``signum`` ``after`` seconds after robodyn has installed its handler for it (a
    signal before that finds a Python still starting, on a loaded machine for over a
    second, and kills it as the default would); return the exit code, stderr, seconds to exit."""
    deadline = time.time() + 30
    while process.poll() is None and not _handles(process.pid, signum) and time.time() < deadline:
        time.sleep(0.01)
    time.sleep(after)
    sent = time.perf_counter()
    if process.poll() is None:
        os.kill(process.pid, signum)
    _, err = process.communicate(timeout=60)
    elapsed = time.perf_counter() - sent
    deadline = time.time() + 10
    while _session_members(process.pid) and time.time() < deadline:
        time.sleep(0.1)  # workers end with their caller; give them a moment
    assert not _session_members(process.pid), "worker processes were left behind"
    return process.returncode, _without_stage_lines(err), elapsed


def _without_stage_lines(err: str) -> str:
    """stderr less reproduce's stage lines (printed when stderr is not a terminal, as here)."""
    return "".join(line for line in err.splitlines(keepends=True) if not STAGE_LINE.match(line))


def _no_temporaries(folder: Path) -> None:
    left = [p.name for p in folder.rglob("*") if ".tmp" in p.name or p.name.startswith(".incomplete")]
    assert not left, left


@pytest.fixture(scope="module")
def puma_data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("signals")
    robot = rd.robots.puma560()
    data = rd.simulate(robot, rd.paper.train_trajectory(), rd.SlidingMode(robot), T=10.0, progress=False)
    data.save(folder / "train.npz")
    return folder


def test_sigint_during_training_ends_cleanly(puma_data):
    process = _start(["train", "--model", "niim", "--data", "train.npz", "--epochs", "100000",
                      "--out", "model.npz"], puma_data)
    code, err, elapsed = _interrupt(process, signal.SIGINT, 2.5)
    assert code == 130 and err == "robodyn: interrupted\n", err
    assert not (puma_data / "model.npz").exists()
    _no_temporaries(puma_data)
    # acted on at the next epoch (a fraction of a second here), not after the 100000 epochs
    # (hours): the bound is generous so that a loaded machine's scheduling cannot break it
    assert elapsed < LATE, elapsed


def test_sigterm_during_training_ends_cleanly(puma_data):
    process = _start(["train", "--model", "iim", "--data", "train.npz", "--epochs", "100000",
                      "--out", "model2.npz"], puma_data)
    code, err, _ = _interrupt(process, signal.SIGTERM, 2.5)
    assert code == 143 and err == "robodyn: interrupted\n", err
    assert not (puma_data / "model2.npz").exists()
    _no_temporaries(puma_data)


@pytest.mark.parametrize("after", [0.15, 0.3, 0.6])
def test_sigint_while_robodyn_loads_prints_one_line(tmp_path, after):
    # the first second of a reproduction: the interpreter's start, robodyn's imports, the
    # simulations
    process = _start(["reproduce", "--seeds", "1", "--out", "out"], tmp_path)
    code, err, _ = _interrupt(process, signal.SIGINT, after)
    assert code == 130 and err == "robodyn: interrupted\n", err
    assert not (tmp_path / "out" / "results.json").exists()


@pytest.mark.parametrize("after", [2.0, 5.0])
def test_an_interrupted_reproduction_leaves_the_previous_results_as_they_were(tmp_path, after):
    results = tmp_path / "results"
    results.mkdir()
    earlier = {"earlier": True}
    (results / "results.json").write_text(json.dumps(earlier))
    process = _start(["reproduce", "--seeds", "2", "--epochs", "300", "--out", "results"], tmp_path)
    code, err, elapsed = _interrupt(process, signal.SIGINT, after)
    assert code == 130 and err.strip().endswith("robodyn: interrupted"), err
    assert "Traceback" not in err
    assert json.loads((results / "results.json").read_text()) == earlier
    assert sorted(p.name for p in results.iterdir()) == ["results.json"]
    _no_temporaries(tmp_path)
    assert elapsed < LATE, elapsed  # at the next safe point, not at the end of the reproduction


def test_sigterm_while_writing_a_million_predictions_leaves_no_partial_file(tmp_path):
    t = np.arange(2000) * 0.01
    small = rd.Dataset(t, np.sin(t)[:, None], np.cos(t)[:, None])
    rd.IIM(epochs=2, progress=False).fit(small).save(tmp_path / "model.npz")
    t = np.arange(10**6) * 0.01
    rd.Dataset(t, np.sin(t)[:, None], np.cos(t)[:, None]).save(tmp_path / "big.npz")
    outcomes = []
    for after in (1.0, 2.0):
        out = tmp_path / f"pred{after}.csv"
        process = _start(["predict", "--model", "model.npz", "--data", "big.npz", "--out", out.name], tmp_path)
        code, err, _ = _interrupt(process, signal.SIGTERM, after)
        assert code in (0, 143), err
        assert (code == 0) == out.exists()
        outcomes.append(code)
        _no_temporaries(tmp_path)
    assert 143 in outcomes
