"""fork_map: order, nesting, errors, and the worker count setting."""

import multiprocessing
import os
import time

import pytest

from robodyn import parallel


def _square_with_pid(x):
    return x * x, os.getpid()


def both_processes(function):
    """``function`` wrapped so that the first item each of two processes takes waits for the
    other process to take one too: both are then sure to work, however slowly the forked
    one starts on a loaded machine."""
    barrier = multiprocessing.get_context("fork").Barrier(2)
    started = {"here": False}  # each process has its own copy after the fork

    def wrapped(x):
        if not started["here"]:
            started["here"] = True
            barrier.wait(timeout=60)
        return function(x)

    return wrapped


def test_results_come_back_in_order_from_two_processes(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "2")
    out = parallel.fork_map(both_processes(_square_with_pid), range(6))
    assert [value for value, _ in out] == [0, 1, 4, 9, 16, 25]
    pids = {pid for _, pid in out}
    # the calling process works too, beside one forked worker
    assert len(pids) == 2 and os.getpid() in pids


def test_children_inherit_single_threaded_blas_and_the_caller_gets_its_setting_back(monkeypatch):
    from threadpoolctl import threadpool_info, threadpool_limits

    monkeypatch.setenv("ROBODYN_WORKERS", "2")

    def blas_threads(_):
        return os.getpid(), {d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"}

    with threadpool_limits(limits=2, user_api="blas"):
        out = parallel.fork_map(both_processes(blas_threads), range(4))
        assert len({pid for pid, _ in out}) == 2
        assert all(threads == {1} for _, threads in out)
        assert {d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"} == {2}


def test_a_worker_that_dies_is_reported_not_waited_for(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "2")
    caller = os.getpid()

    def die_in_the_child(x):
        if os.getpid() != caller:
            os._exit(3)  # as if killed: no result, no error message
        return x

    with pytest.raises(RuntimeError, match="ended without returning"):
        parallel.fork_map(both_processes(die_in_the_child), range(4))


def test_nested_calls_run_inline_in_the_worker(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "2")

    def outer(x):
        inner = parallel.fork_map(_square_with_pid, [x, x + 1])
        return os.getpid(), [pid for _, pid in inner], parallel.n_workers()

    for pid, inner_pids, workers in parallel.fork_map(outer, [1, 2]):
        assert inner_pids == [pid, pid] and workers == 1


def test_an_error_in_a_worker_reaches_the_caller(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "2")

    def fail_on_two(x):
        if x == 2:
            raise ValueError("two is bad")
        return x

    with pytest.raises(ValueError, match="two is bad"):
        parallel.fork_map(fail_on_two, [1, 2, 3])


def test_an_error_in_a_forked_worker_carries_its_traceback(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "2")
    caller = os.getpid()

    def fail_in_the_child(x):
        if os.getpid() != caller:
            raise KeyError("bad item in the child")
        return x

    with pytest.raises(KeyError, match="bad item") as caught:
        parallel.fork_map(both_processes(fail_in_the_child), range(4))
    notes = "\n".join(getattr(caught.value, "__notes__", []))
    assert "worker process" in notes and "fail_in_the_child" in notes


def test_one_worker_runs_inline(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "1")
    assert {pid for _, pid in parallel.fork_map(_square_with_pid, [1, 2])} == {os.getpid()}


def test_worker_setting_is_validated(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "zero")
    with pytest.raises(ValueError, match="ROBODYN_WORKERS"):
        parallel.n_workers()


def test_split_rows_covers_everything_once():
    for count in range(1, 9):
        for parts in range(1, 5):
            slices = parallel.split_rows(count, parts)
            covered = [i for s in slices for i in range(count)[s]]
            assert covered == list(range(count)) and len(slices) == min(count, parts)


@pytest.mark.skipif(not os.sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_caller_leaves_no_worker_behind(tmp_path):
    """kill -9 of the calling process ends its forked worker too (no orphan left computing)."""
    import signal
    import subprocess
    import sys

    script = tmp_path / "caller.py"
    script.write_text(
        "import os, sys, time\n"
        "os.environ['ROBODYN_WORKERS'] = '2'\n"
        "from robodyn import parallel\n"
        "def work(i):\n"
        "    os.write(1, f'worker {os.getpid()}\\n'.encode())  # one write: lines cannot interleave\n"
        "    time.sleep(60)\n"
        "parallel.fork_map(work, [0, 1])\n")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    pids = {int(proc.stdout.readline().split()[1]) for _ in range(2)}
    assert proc.pid in pids and len(pids) == 2  # the caller and one forked worker
    child = (pids - {proc.pid}).pop()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        try:  # reap it if it is ours (it is not: it was the killed caller's child)
            os.waitpid(child, os.WNOHANG)
        except ChildProcessError:
            pass
        time.sleep(0.05)
    else:
        os.kill(child, signal.SIGKILL)
        pytest.fail("the forked worker outlived its killed caller")


class _FitError(Exception):
    """Pickles, but cannot be rebuilt from its pickle (a custom __init__)."""

    def __init__(self, joint, why):
        super().__init__(f"joint {joint}: {why}")


def test_an_error_that_cannot_be_sent_back_is_reported_not_hung(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "2")
    caller = os.getpid()

    def fail_in_the_child(x):
        if os.getpid() != caller:
            raise _FitError(3, "diverged")
        return x

    started = time.monotonic()
    with pytest.raises(RuntimeError, match="diverged"):
        parallel.fork_map(both_processes(fail_in_the_child), range(4))
    assert time.monotonic() - started < 30


def test_a_failure_stops_the_other_workers_instead_of_waiting_for_them(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "2")
    caller = os.getpid()

    def fail_here_sleep_there(x):
        if os.getpid() == caller:
            raise ValueError("failed in the caller")
        time.sleep(60)  # the forked worker's long item: stopped, not waited for

    started = time.monotonic()
    with pytest.raises(ValueError, match="failed in the caller"):
        parallel.fork_map(both_processes(fail_here_sleep_there), range(2))
    assert time.monotonic() - started < 20


def test_poll_sees_every_item_finished_at_the_end(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "2")
    seen = []

    def slow_poll(finished):
        seen.append(finished)
        time.sleep(0.3)  # the other worker finishes meanwhile

    parallel.fork_map(both_processes(_square_with_pid), range(2), poll=slow_poll)
    assert seen[-1] == 2


def test_output_printed_before_the_fork_is_written_once(tmp_path):
    import subprocess
    import sys

    script = tmp_path / "caller.py"
    script.write_text(
        "import os\n"
        "os.environ['ROBODYN_WORKERS'] = '2'\n"
        "from robodyn import parallel\n"
        "print('before the fork')\n"  # still in the buffer: stdout is a file, not a terminal
        "parallel.fork_map(abs, [-1, -2, -3, -4])\n")
    out = tmp_path / "out.txt"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    with open(out, "w") as f:
        subprocess.run([sys.executable, str(script)], stdout=f, env=env, check=True, timeout=120)
    assert out.read_text().count("before the fork") == 1


def test_fork_map_from_two_threads_leaves_the_settings_as_they_were(monkeypatch):
    import threading

    from threadpoolctl import threadpool_info, threadpool_limits

    monkeypatch.setenv("ROBODYN_WORKERS", "2")

    def blas_threads():
        return {d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"}

    def slow(x):
        time.sleep(0.1 * (x + 1))
        return x

    with threadpool_limits(limits=2, user_api="blas"):
        errors = []

        def call(n):
            try:
                assert parallel.fork_map(slow, range(n)) == list(range(n))
            except BaseException as error:  # noqa: BLE001
                errors.append(error)

        threads = [threading.Thread(target=call, args=(n,)) for n in (3, 4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        assert not errors
        assert parallel.n_workers() == 2  # not stuck at a worker's 1
        assert blas_threads() == {2}  # the limit was lifted once both calls ended
