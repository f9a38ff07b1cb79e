"""A signal is a stop request that robodyn honours wherever it lands: during numba's JIT
compilation (a fresh cache: a signal handler that raised was swallowed in numba's ctypes
callback there, and training went on), right after start-up, during Levenberg–Marquardt
epochs inline and on worker processes; a second signal ends the process at once. Then the
request itself (robodyn.interrupt) in the loops that honour it, bounded by the work done.

Each moment is found from a marker robodyn leaves, never from a fixed sleep: its signal
handler in /proc (start-up), numba's cache folder (compilation), the progress counters of
training in TMPDIR (epochs). The timeouts are generous: they only end a run that would
otherwise hang, on a machine that may be loaded (a fresh numba compilation alone takes
seconds on a quiet one).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd
from robodyn import cli, interrupt
from robodyn.io.atomic import atomic_write

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads /proc for markers and leftover workers")

#: Seconds to wait for a marker or an exit: a bound on a hang, not a speed requirement.
PATIENCE = 300


def _start(argv: list[str], cwd: Path, **env: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "robodyn", *argv], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, **env},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _handles(pid: int, signum: int) -> bool:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    except OSError:
        pass
    return False


def _session_members(sid: int) -> list[int]:
    members = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == sid:
                members.append(int(entry.name))
    return members


def _wait_for(process: subprocess.Popen, ready) -> None:
    deadline = time.monotonic() + PATIENCE
    while not ready():
        assert process.poll() is None, process.communicate()[1]
        assert time.monotonic() < deadline, "robodyn never reached the moment the test waits for"
        time.sleep(0.005)


def _finish(process: subprocess.Popen, folder: Path) -> tuple[int, str]:
    _, err = process.communicate(timeout=PATIENCE)
    deadline = time.monotonic() + 30
    while _session_members(process.pid) and time.monotonic() < deadline:
        time.sleep(0.05)  # workers end with their caller
    assert not _session_members(process.pid), "worker processes were left behind"
    left = [p.name for p in folder.rglob("*") if ".tmp" in p.name or p.name.startswith(".incomplete")]
    assert not left, left
    return process.returncode, err


def _compiling(cache: Path) -> bool:
    """numba has made its cache folder for the kernel (at its decoration, just before the
    compilation) and written no index yet (it does once the compilation is done)."""
    folders = [p for p in cache.iterdir() if p.is_dir()] if cache.exists() else []
    return bool(folders) and not any(cache.rglob("*.nbi"))


def _epochs_running(tmp: Path) -> bool:
    """Training's progress counters (robodyn.parallel.ProgressBoard) show epochs done."""
    for board in tmp.glob("robodyn-progress-*.bin"):
        try:
            if np.fromfile(board, dtype=np.int64).max(initial=0) > 0:
                return True
        except (OSError, ValueError):
            pass
    return False


@pytest.fixture(scope="module")
def train_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("moments")
    robot = rd.robots.puma560()
    data = rd.simulate(robot, rd.paper.train_trajectory(), rd.SlidingMode(robot), T=5.0, progress=False)
    data.save(folder / "train.npz")
    return folder / "train.npz"


def _train(folder: Path, train_file: Path, workers: int) -> subprocess.Popen:
    (folder / "tmp").mkdir()
    return _start(["train", "--model", "niim", "--data", str(train_file), "--epochs", "100000",
                   "--out", "model.npz"], folder, NUMBA_CACHE_DIR=str(folder / "numba"),
                  TMPDIR=str(folder / "tmp"), ROBODYN_WORKERS=str(workers))


@pytest.mark.parametrize("workers", [1, 2])
def test_sigterm_during_jit_compilation_stops_training(tmp_path, train_file, workers):
    pytest.importorskip("numba")
    process = _train(tmp_path, train_file, workers)
    _wait_for(process, lambda: _compiling(tmp_path / "numba"))
    os.kill(process.pid, signal.SIGTERM)
    code, err = _finish(process, tmp_path)
    assert code == 143 and err == "robodyn: interrupted\n", err
    assert not (tmp_path / "model.npz").exists()


@pytest.mark.parametrize("workers", [1, 2])
def test_sigterm_during_lm_epochs_stops_training(tmp_path, train_file, workers):
    process = _train(tmp_path, train_file, workers)
    _wait_for(process, lambda: _epochs_running(tmp_path / "tmp"))
    os.kill(process.pid, signal.SIGTERM)
    code, err = _finish(process, tmp_path)
    assert code == 143 and err == "robodyn: interrupted\n", err
    assert not (tmp_path / "model.npz").exists()


def test_sigterm_right_after_start_up(tmp_path, train_file):
    process = _train(tmp_path, train_file, 2)
    _wait_for(process, lambda: _handles(process.pid, signal.SIGTERM))
    os.kill(process.pid, signal.SIGTERM)
    code, err = _finish(process, tmp_path)
    assert code == 143 and err == "robodyn: interrupted\n", err
    assert not (tmp_path / "model.npz").exists()


def test_a_second_signal_ends_the_process_at_once(tmp_path, train_file):
    # the first one, during the compilation, is honoured only once the compilation is
    # done; the second is not kept waiting
    pytest.importorskip("numba")
    process = _train(tmp_path, train_file, 1)
    _wait_for(process, lambda: _compiling(tmp_path / "numba"))
    os.kill(process.pid, signal.SIGINT)
    os.kill(process.pid, signal.SIGTERM)
    code, err = _finish(process, tmp_path)
    assert code in (130, 143) and err == "robodyn: interrupted\n", err
    assert not (tmp_path / "model.npz").exists()


# -- the request, in process --------------------------------------------------------------------
@pytest.fixture
def clean_request():
    interrupt.clear()
    yield
    interrupt.clear()


def test_the_handler_records_the_request_and_raises_nothing(clean_request):
    cli._on_signal(signal.SIGTERM, None)  # returns: nothing is raised into the code it lands in
    assert interrupt.requested() == signal.SIGTERM
    with pytest.raises(interrupt.Interrupted) as caught:
        interrupt.check()
    assert caught.value.signum == signal.SIGTERM


def test_a_signal_that_lands_in_a_ctypes_callback_is_not_lost(clean_request):
    # what happened inside numba's JIT compiler: the signal arrived while native code ran
    # and Python handled it in the next Python code, a ctypes callback, which swallows any
    # exception raised in it ("Exception ignored on calling ctypes callback function")
    import ctypes

    def callback() -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(100):  # Python runs the handler here, inside the callback
            pass

    previous = cli._install_signal_handlers()
    try:
        ctypes.CFUNCTYPE(None)(callback)()
        with pytest.raises(interrupt.Interrupted):  # the request outlived the callback
            interrupt.check()
    finally:
        cli._restore_signal_handlers(previous)


def test_main_puts_the_handlers_it_replaced_back_and_forgets_the_request(clean_request, capsys):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    assert cli.main(["--version"]) == 0
    assert {s: signal.getsignal(s) for s in before} == before
    assert interrupt.requested() is None


def test_the_lm_stops_at_the_epoch_after_the_request(clean_request):
    from robodyn.lm import LMSettings, levenberg_marquardt

    seen = []

    def callback(epoch, loss, active):
        seen.append(epoch)
        if epoch == 3:
            interrupt.request(signal.SIGINT)

    with pytest.raises(interrupt.Interrupted):
        levenberg_marquardt(_Quadratic(), np.ones((1, 3)), LMSettings(epochs=1000, goal=0.0, min_grad=0.0),
                            callback=callback)
    assert seen == [0, 1, 2, 3]  # the epoch after the request never starts


class _Quadratic:
    """Residuals r = A w − b of a small least-squares problem (never converging to 0 loss)."""

    n_problems, n_params = 1, 3

    def __init__(self):
        rng = np.random.default_rng(0)
        self.A = rng.normal(size=(20, 3))
        self.b = rng.normal(size=20)

    def loss(self, w):
        r = w @ self.A.T - self.b
        return np.mean(r * r, axis=1)

    def normal_equations(self, w):
        r = w @ self.A.T - self.b
        return (self.A.T @ self.A)[None] / 20, (r @ self.A) / 20, np.mean(r * r, axis=1)


def test_simulate_stops_at_the_sample_after_the_request(clean_request):
    robot = rd.robots.planar2()
    reference = rd.CosineTrajectory(q_min=(-0.5, 0.2), q_max=(0.7, 1.4), omega=(1.3, 2.1), phi=(0.0, 0.5))
    calls = []

    class Requesting(rd.SlidingMode):
        def torque(self, *args):
            calls.append(args[0])
            if len(calls) == 5:
                interrupt.request(signal.SIGTERM)
            return super().torque(*args)

    with pytest.raises(interrupt.Interrupted):
        rd.simulate(robot, reference, Requesting(robot), T=1.0, progress=False)
    assert len(calls) == 5  # of the 100 samples: the sixth never starts


def test_no_output_is_put_in_place_after_a_request(clean_request, tmp_path):
    def write(f):
        f.write("complete content\n")
        interrupt.request(signal.SIGTERM)  # arrives while the file is written

    with pytest.raises(interrupt.Interrupted):
        atomic_write(tmp_path / "out.csv", write, text=True)
    assert list(tmp_path.iterdir()) == []


def test_parallel_map_stops_its_workers_on_a_request(clean_request):
    from robodyn.parallel import parallel_map

    def slow(seconds):
        time.sleep(seconds)  # far longer than the test: only a stopped worker ends it early
        return seconds

    threading.Timer(0.5, interrupt.request, args=(signal.SIGTERM,)).start()
    started = []
    with pytest.raises(interrupt.Interrupted):
        parallel_map(slow, [PATIENCE, PATIENCE], n_jobs=2, poll=lambda done: started.append(done))
    assert all(done == 0 for done in started)  # no item finished: the workers were stopped
