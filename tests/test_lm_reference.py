"""robodyn's batched, chunked LM against the straightforward one (benchmarks/naive_lm.py).

The fast path (all joints in one batch, JᵀJ accumulated over chunks of samples by
symmetric rank-k updates, Cholesky solves on worker threads) must give the training result
of the textbook implementation (one joint at a time, dense J, ``J.T @ J``,
``np.linalg.solve``, the same trainlm μ schedule): they differ only in the order of
floating-point operations.

Units: q in rad, τ in N·m; the problem itself is on scaled (dimensionless) signals.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd
from robodyn.lm import LMSettings, levenberg_marquardt
from robodyn.models.problem import NetworkProblem
from robodyn.parallel import single_threaded_blas

NAIVE_LM_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "naive_lm.py"


def _import_naive_lm():
    # benchmarks/ is not a package; import the one reference implementation by path.
    spec = importlib.util.spec_from_file_location("robodyn_bench_naive_lm", NAIVE_LM_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up here
    spec.loader.exec_module(module)
    return module


naive = _import_naive_lm()

EPOCHS = 20


@pytest.fixture(scope="module")
def planar_problem():
    """The NIIM problem of a 2.02 s planar-arm run: n = 2, hidden (2,), P = 31, N = 200."""
    robot = rd.robots.planar2()
    trajectory = rd.CosineTrajectory(q_min=(-0.5, 0.2), q_max=(1.0, 1.5),
                                     omega=(2.0, 3.1), phi=(0.0, 0.7))
    data = rd.simulate(robot, trajectory, rd.SlidingMode(robot), T=2.02, progress=False)
    network, problem, signals = naive.niim_problem(data)
    assert (network.n_out, network.n_params, problem.n_samples) == (2, 31, 200)
    return network, problem, signals


def test_batched_lm_matches_one_joint_at_a_time(planar_problem):
    network, problem, (x, z, u, target) = planar_problem
    w0 = network.initial_weights(np.random.default_rng(0))
    with single_threaded_blas():  # as StructuredModel.fit runs it
        fast = levenberg_marquardt(problem, w0, LMSettings(epochs=EPOCHS, min_grad=0))
    for joint in range(network.n_out):
        residual, jacobian = naive.joint_functions(network, joint, x, z, u, target)
        ref = naive.naive_lm(residual, jacobian, w0[joint], epochs=EPOCHS)
        # Both ran every epoch and the loss really fell, so the comparison is not vacuous.
        assert fast.n_epochs[joint] == ref.n_epochs == EPOCHS
        assert fast.stop_reason[joint] == ref.stop_reason == "epochs"
        assert ref.loss < 0.5 * ref.loss_history[0]
        assert fast.mu[joint] == ref.mu  # the same accept/reject decisions, epoch by epoch
        # Measured: weights agree to ~5e-12 and losses to ~1e-14 relative over 20 epochs
        # (and still at 100): the two differ only by rounding, not chaotically.
        scale = np.max(np.abs(ref.w))
        assert np.max(np.abs(fast.w[joint] - ref.w)) <= 1e-8 * scale
        np.testing.assert_allclose(fast.loss[joint], ref.loss, rtol=1e-10, atol=0)
        np.testing.assert_allclose(fast.loss_history[joint], ref.loss_history, rtol=1e-10, atol=0)


def test_chunked_accumulation_equals_one_chunk(planar_problem):
    network, problem, (x, z, u, target) = planar_problem
    w = network.initial_weights(np.random.default_rng(1))
    # 200 samples in chunks of 37: five full chunks and a partial one of 15.
    chunked = NetworkProblem(network, x, z, u, target, chunk_size=37)
    whole = NetworkProblem(network, x, z, u, target, chunk_size=10**6)
    with single_threaded_blas():
        jtj_c, jte_c, loss_c = chunked.normal_equations(w)
        jtj_w, jte_w, loss_w = whole.normal_equations(w)
        loss_only_c, loss_only_w = chunked.loss(w), whole.loss(w)

    # Reference from the dense Jacobian of all samples at once, to be sure both are right.
    y, jac = network.forward_and_jacobian(w, x, z, u)
    e = y - target
    np.testing.assert_allclose(loss_w, np.mean(e**2, axis=1), rtol=1e-12, atol=0)

    for b in range(network.n_out):
        # Relative to the largest entry: single entries of JᵀJ may cancel to near zero.
        jtj_scale = np.max(np.abs(jtj_w[b]))
        jte_scale = np.max(np.abs(jte_w[b]))
        assert np.max(np.abs(jtj_c[b] - jtj_w[b])) <= 1e-12 * jtj_scale
        assert np.max(np.abs(jte_c[b] - jte_w[b])) <= 1e-12 * jte_scale
        assert np.max(np.abs(jtj_w[b] - jac[b].T @ jac[b])) <= 1e-12 * jtj_scale
        assert np.max(np.abs(jte_w[b] - jac[b].T @ e[b])) <= 1e-12 * jte_scale
        assert np.max(np.abs(jtj_c[b] - jtj_c[b].T)) <= 1e-12 * jtj_scale  # both triangles
    np.testing.assert_allclose(loss_c, loss_w, rtol=1e-12, atol=0)
    np.testing.assert_allclose(loss_only_c, loss_w, rtol=1e-12, atol=0)
    np.testing.assert_allclose(loss_only_w, loss_w, rtol=1e-12, atol=0)


def test_reused_forward_pass_gives_the_normal_equations_of_a_fresh_evaluation(planar_problem):
    """normal_equations reuses loss()'s forward pass only where the weights are the same."""
    network, _, (x, z, u, target) = planar_problem
    rng = np.random.default_rng(7)
    w_a, w_b, w_c = (network.initial_weights(rng) for _ in range(3))
    B = network.n_out
    assert B >= 2

    def fresh(w, rows=None):
        return NetworkProblem(network, x, z, u, target, chunk_size=10**6).normal_equations(w, rows)

    with single_threaded_blas():
        # evaluated at w_a for every row: reused, and exactly what a fresh problem gives
        problem = NetworkProblem(network, x, z, u, target, chunk_size=10**6)
        problem.loss(w_a)
        assert problem._cached_forward(w_a, np.arange(B)) is not None
        for reused, computed in zip(problem.normal_equations(w_a), fresh(w_a)):
            np.testing.assert_array_equal(reused, computed)
        # rows evaluated in different calls, as when joints accept their steps in
        # different damping trials: row 0 at w_a, the others at w_b
        problem.loss(w_b, rows=np.arange(1, B))
        mixed = w_b.copy()
        mixed[0] = w_a[0]
        assert problem._cached_forward(mixed, np.arange(B)) is not None
        for reused, computed in zip(problem.normal_equations(mixed), fresh(mixed)):
            np.testing.assert_array_equal(reused, computed)
        # other weights than any evaluated: no reuse, and still the right answer
        assert problem._cached_forward(w_c, np.arange(B)) is None
        for got, computed in zip(problem.normal_equations(w_c, np.array([1, 0])), fresh(w_c, [1, 0])):
            np.testing.assert_array_equal(got, computed)
        # more than one chunk: loss keeps nothing
        chunked = NetworkProblem(network, x, z, u, target, chunk_size=37)
        chunked.loss(w_a)
        assert chunked._cached_forward(w_a, np.arange(B)) is None


def test_forward_reuse_is_not_fooled_by_a_rows_array_changed_afterwards(planar_problem):
    network, _, (x, z, u, target) = planar_problem
    w = network.initial_weights(np.random.default_rng(8))
    with single_threaded_blas():
        problem = NetworkProblem(network, x, z, u, target, chunk_size=10**6)
        rows = np.array([0, 1])
        problem.loss(w, rows)
        rows[:] = [1, 0]  # the caller reuses its array
        got = problem.normal_equations(w, rows)
        expected = NetworkProblem(network, x, z, u, target, chunk_size=10**6).normal_equations(w, [1, 0])
        for a, b in zip(got, expected):
            np.testing.assert_array_equal(a, b)
        assert problem._cached_forward(w, np.array([], dtype=np.intp)) is None
