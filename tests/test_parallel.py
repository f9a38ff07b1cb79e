"""fork_map: order, nesting, errors, and the worker count setting."""

import os

import pytest

from robodyn import parallel


def _square_with_pid(x):
    return x * x, os.getpid()


def test_results_come_back_in_order_from_other_processes(monkeypatch):
    monkeypatch.setenv("ROBODYN_WORKERS", "2")
    out = parallel.fork_map(_square_with_pid, range(5))
    assert [value for value, _ in out] == [0, 1, 4, 9, 16]
    assert os.getpid() not in {pid for _, pid in out}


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
