"""parallel_map (joblib underneath): order, errors, BLAS threads, the n_jobs convention, the
progress board, and the CLI's worker-count setting."""

from __future__ import annotations

import os

import numpy as np
import pytest

from robodyn import parallel
from robodyn.errors import SettingsError


def _square_with_pid(x):
    return x * x, os.getpid()


def test_results_come_back_in_order_from_worker_processes():
    out = parallel.parallel_map(_square_with_pid, range(6), n_jobs=2)
    assert [value for value, _ in out] == [0, 1, 4, 9, 16, 25]
    assert os.getpid() not in {pid for _, pid in out}  # worker processes, not this one


def test_one_job_runs_inline_in_this_process():
    out = parallel.parallel_map(_square_with_pid, [1, 2, 3], n_jobs=None)
    assert {pid for _, pid in out} == {os.getpid()}
    assert parallel.parallel_map(_square_with_pid, [4], n_jobs=-1)[0][1] == os.getpid()  # one item


def test_closures_over_arrays_travel_to_the_workers():
    data = np.arange(10.0)

    def weighted(k):
        return float(data @ data) * k

    assert parallel.parallel_map(weighted, [1, 2], n_jobs=2) == [285.0, 570.0]


def test_workers_run_blas_on_one_thread():
    def blas_threads(_):
        from threadpoolctl import threadpool_info

        return {d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"}

    assert all(threads == {1} for threads in parallel.parallel_map(blas_threads, range(2), n_jobs=2))


def test_an_error_in_a_worker_is_raised_here():
    def fail_on_two(x):
        if x == 2:
            raise ZeroDivisionError("two")
        return x

    with pytest.raises(ZeroDivisionError, match="two"):
        parallel.parallel_map(fail_on_two, [1, 2, 3], n_jobs=2)


def test_poll_sees_every_item_finish():
    seen = []
    parallel.parallel_map(abs, [-1, -2, -3], n_jobs=2, poll=seen.append, poll_interval=0.01)
    assert seen and seen[-1] == 3 and seen == sorted(seen)


@pytest.mark.parametrize("n_jobs, expected", [(None, 1), (1, 1), (3, 3)])
def test_n_jobs_follows_scikit_learn(n_jobs, expected):
    assert parallel.effective_n_jobs(n_jobs) == expected
    assert parallel.effective_n_jobs(-1) == os.cpu_count()


@pytest.mark.parametrize("bad", [0, 1.5, "2", True])
def test_bad_n_jobs_is_refused(bad):
    with pytest.raises(SettingsError, match="n_jobs"):
        parallel.effective_n_jobs(bad)


def test_cli_worker_count_from_the_environment(monkeypatch):
    monkeypatch.delenv("ROBODYN_WORKERS", raising=False)
    assert parallel.cli_n_jobs() == -1
    monkeypatch.setenv("ROBODYN_WORKERS", "3")
    assert parallel.cli_n_jobs() == 3
    for bad in ("0", "-2", "two"):
        monkeypatch.setenv("ROBODYN_WORKERS", bad)
        with pytest.raises(SettingsError, match="ROBODYN_WORKERS"):
            parallel.cli_n_jobs()


def test_split_rows_covers_every_row_once():
    for count in range(1, 9):
        for parts in range(1, 5):
            slices = parallel.split_rows(count, parts)
            rows = [r for s in slices for r in range(count)[s]]
            assert rows == list(range(count)) and len(slices) == min(count, parts)


def test_progress_board_is_shared_with_workers_and_removed_after():
    with parallel.ProgressBoard(4) as board:
        def mark(i):
            board.write(i, 10 * (i + 1))
            return i

        parallel.parallel_map(mark, range(4), n_jobs=2)
        assert board.read().tolist() == [10, 20, 30, 40]
        path = board.path
    assert not os.path.exists(path)


def test_after_a_stop_a_failure_in_the_pools_threads_is_not_printed(capsys, monkeypatch):
    """Stopping the pool on a stop request can make loky's manager thread fail (a work item
    gone from its queue: KeyError); that traceback reached the user beside "robodyn:
    interrupted". Other threads' failures still reach the hook."""
    import threading

    from robodyn import parallel

    seen = []
    monkeypatch.setattr(threading, "excepthook", lambda args: seen.append(args.thread.name))
    parallel._quiet_pool_threads()

    def fail():
        raise KeyError(1)

    for name in ("ExecutorManagerThread", "other-thread"):
        thread = threading.Thread(target=fail, name=name)
        thread.start()
        thread.join()
    assert seen == ["other-thread"]
