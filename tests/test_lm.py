"""Tests of robodyn.lm: known minima, batching, stopping, the mu schedule, settings.

Reference problems are from Moré, Garbow & Hillstrom, "Testing unconstrained optimization
software", ACM TOMS 7 (1981) 17-41 (MGH). Their f is the sum of squares; robodyn's loss is
the mean square, f / N.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from tolerances import flat_minimum_atol

from robodyn.lm import DenseProblem, LeastSquaresProblem, LMSettings, levenberg_marquardt

# ----------------------------------------------------------------------------- problems
# Every residual / Jacobian below is vectorised over the batch: w (B, P) -> (B, N) / (B, N, P).


def rosenbrock_r(w):
    x1, x2 = w[:, 0], w[:, 1]
    return np.stack([10 * (x2 - x1**2), 1 - x1], axis=1)


def rosenbrock_J(w):
    J = np.zeros((len(w), 2, 2))
    J[:, 0, 0] = -20 * w[:, 0]
    J[:, 0, 1] = 10
    J[:, 1, 0] = -1
    return J


def powell_r(w):
    x1, x2, x3, x4 = w.T
    return np.stack(
        [x1 + 10 * x2, 5**0.5 * (x3 - x4), (x2 - 2 * x3) ** 2, 10**0.5 * (x1 - x4) ** 2], axis=1
    )


def powell_J(w):
    x1, x2, x3, x4 = w.T
    J = np.zeros((len(w), 4, 4))
    J[:, 0, 0], J[:, 0, 1] = 1, 10
    J[:, 1, 2], J[:, 1, 3] = 5**0.5, -(5**0.5)
    J[:, 2, 1], J[:, 2, 2] = 2 * (x2 - 2 * x3), -4 * (x2 - 2 * x3)
    J[:, 3, 0], J[:, 3, 3] = 2 * 10**0.5 * (x1 - x4), -2 * 10**0.5 * (x1 - x4)
    return J


def freudenstein_roth_r(w):
    x1, x2 = w.T
    return np.stack(
        [-13 + x1 + ((5 - x2) * x2 - 2) * x2, -29 + x1 + ((x2 + 1) * x2 - 14) * x2], axis=1
    )


def freudenstein_roth_J(w):
    x2 = w[:, 1]
    J = np.zeros((len(w), 2, 2))
    J[:, :, 0] = 1
    J[:, 0, 1] = 10 * x2 - 3 * x2**2 - 2
    J[:, 1, 1] = 3 * x2**2 + 2 * x2 - 14
    return J


_rng = np.random.default_rng(20050911)
A_LIN = _rng.standard_normal((20, 5))
B_LIN = _rng.standard_normal(20)  # inconsistent: the minimum residual is nonzero


def linear_r(w):
    return w @ A_LIN.T - B_LIN


def linear_J(w):
    return np.broadcast_to(A_LIN, (len(w), *A_LIN.shape)).copy()


def exp_r(w):  # loss exp(2w): every step is accepted, the minimum is never reached
    return np.exp(w)


def exp_J(w):
    return np.exp(w)[:, :, None]


def atan_r(w):  # the undamped Gauss-Newton step overshoots for |w| > 1.39
    return np.arctan(w)


def atan_J(w):
    return (1 / (1 + w**2))[:, :, None]


# A 1-3-1 tanh network, w = [W1 (3), b1 (3), W2 (3), b2], fitted to a smooth function.
H = 3
X_NET = np.linspace(-2, 2, 41)
T_NET = np.sin(1.5 * X_NET) + 0.2 * X_NET


def net_r(w):
    W1, b1, W2, b2 = w[:, :H], w[:, H : 2 * H], w[:, 2 * H : 3 * H], w[:, 3 * H]
    a = np.tanh(W1[:, None, :] * X_NET[None, :, None] + b1[:, None, :])
    return np.einsum("bnh,bh->bn", a, W2) + b2[:, None] - T_NET


def net_J(w):
    W1, b1, W2 = w[:, :H], w[:, H : 2 * H], w[:, 2 * H : 3 * H]
    a = np.tanh(W1[:, None, :] * X_NET[None, :, None] + b1[:, None, :])
    d = W2[:, None, :] * (1 - a**2)
    return np.concatenate([d * X_NET[None, :, None], d, a, np.ones((*a.shape[:2], 1))], axis=2)


def solve(r, J, x0, **settings):
    return levenberg_marquardt(
        DenseProblem(r, J), np.atleast_2d(np.asarray(x0, float)), LMSettings(**settings)
    )


def mu_after_accepts(k, mu=1e-3, mu_dec=0.1):
    for _ in range(k):
        mu = max(mu * mu_dec, 1e-20)
    return mu


# ----------------------------------------------------------------------------- known minima


def test_rosenbrock_reaches_exact_minimum():
    res = solve(rosenbrock_r, rosenbrock_J, [-1.2, 1.0])
    assert res.stop_reason == ("min_grad",)
    np.testing.assert_allclose(res.w[0], [1.0, 1.0], rtol=0, atol=1e-7)
    assert res.loss[0] < 1e-15
    assert np.isfinite(res.loss_history[0, : res.n_epochs[0] + 1]).all()
    assert np.all(np.diff(res.loss_history[0, : res.n_epochs[0] + 1]) < 0)  # strictly decreasing
    # Without the gradient test it lands on the minimum exactly.
    res = solve(rosenbrock_r, rosenbrock_J, [-1.2, 1.0], min_grad=0.0)
    assert res.stop_reason == ("goal",)
    assert res.loss[0] == 0.0
    np.testing.assert_array_equal(res.w[0], [1.0, 1.0])


def test_powell_singular_converges_linearly_to_origin():
    res = solve(powell_r, powell_J, [3.0, -1.0, 0.0, 1.0])
    assert res.stop_reason == ("min_grad",)
    assert res.loss[0] < 1e-10
    assert np.abs(res.w[0]).max() < 3e-3
    # J is singular at the solution: convergence is linear, not quadratic. Without the
    # gradient test, 200 epochs push the loss below 1e-30 but no epoch gains more than a
    # bounded factor.
    res = solve(powell_r, powell_J, [3.0, -1.0, 0.0, 1.0], min_grad=0.0, epochs=200)
    assert res.stop_reason == ("epochs",)
    assert res.n_epochs[0] == 200
    assert res.loss[0] < 1e-30
    ratios = res.loss_history[0, 101:] / res.loss_history[0, 100:-1]
    assert np.all(ratios < 1) and np.all(ratios > 1e-3)


def test_freudenstein_roth_reaches_local_minimum():
    # From MGH's start LM goes downhill to the local minimum f = 48.9842 at (11.41, -0.8968),
    # not the global f = 0 at (5, 4).
    res = solve(freudenstein_roth_r, freudenstein_roth_J, [0.5, -2.0])
    np.testing.assert_allclose(2 * res.loss[0], 48.98425367924, rtol=1e-10)
    np.testing.assert_allclose(res.w[0], [11.4127789, -0.8968053], atol=1e-6)
    # From near (5, 4) it finds the global zero.
    res = solve(freudenstein_roth_r, freudenstein_roth_J, [6.0, 3.5], min_grad=0.0)
    np.testing.assert_allclose(res.w[0], [5.0, 4.0], atol=1e-10)
    assert res.loss[0] < 1e-20


def test_linear_least_squares_matches_lstsq():
    # min_grad is absolute (||J^T e|| < 1e-7 already holds ~3e-10 from the solution), so
    # it is switched off: LM then walks on until no step lowers the loss, and stops on mu.
    # Stopping because no step lowers the loss leaves LM where the loss stops resolving
    # steps: ‖A Δx‖² ≲ ε‖r*‖², i.e. ‖Δx‖ ≲ √ε ‖r*‖/σ_min = 1.5e-8 here, ×10 for the constant (measured 1.3e-10 on
    # one machine, more on others: the last steps depend on the rounding of the BLAS build).
    # The loss itself is then within a few ulps of the minimum (10⁻¹² ≫ 20 ε).
    x_ref = np.linalg.lstsq(A_LIN, B_LIN, rcond=None)[0]
    r_min = np.linalg.norm(A_LIN @ x_ref - B_LIN)
    res = solve(linear_r, linear_J, np.zeros(5), min_grad=0.0)
    assert res.stop_reason == ("mu_max",)
    atol = flat_minimum_atol(r_min, np.linalg.svd(A_LIN, compute_uv=False)[-1])  # 1.5e-7
    np.testing.assert_allclose(res.w[0], x_ref, rtol=0, atol=atol)
    np.testing.assert_allclose(res.loss[0], np.mean((A_LIN @ x_ref - B_LIN) ** 2), rtol=1e-12)
    g = A_LIN.T @ (A_LIN @ res.w[0] - B_LIN)
    assert np.linalg.norm(g) < 1e-7


# ----------------------------------------------------------------------------- batching

PADDED = [  # (residual, jacobian, n_params, start)
    (rosenbrock_r, rosenbrock_J, 2, [-1.2, 1.0]),
    (powell_r, powell_J, 4, [3.0, -1.0, 0.0, 1.0]),
    (freudenstein_roth_r, freudenstein_roth_J, 2, [0.5, -2.0]),
    (linear_r, linear_J, 5, np.zeros(5)),
    (exp_r, exp_J, 1, [0.0]),
]
P_PAD, N_PAD = 5, 20


def padded_problem(members):
    """One batch of different MGH problems, padded with zero residuals and dummy params."""

    def residual(w):
        e = np.zeros((len(w), N_PAD))
        for b, (r, _, p, _) in enumerate(members):
            rb = r(w[b : b + 1, :p])[0]
            e[b, : rb.size] = rb
        return e

    def jacobian(w):
        J = np.zeros((len(w), N_PAD, P_PAD))
        for b, (_, jac, p, _) in enumerate(members):
            Jb = jac(w[b : b + 1, :p])[0]
            J[b, : Jb.shape[0], :p] = Jb
        return J

    w0 = np.zeros((len(members), P_PAD))
    for b, (_, _, p, x0) in enumerate(members):
        w0[b, :p] = x0
    return DenseProblem(residual, jacobian, n_problems=len(members), n_params=P_PAD), w0


def test_batch_members_keep_their_own_state_and_match_solving_alone():
    settings = LMSettings(epochs=60, min_grad=0.0)
    problem, w0 = padded_problem(PADDED)
    batch = levenberg_marquardt(problem, w0, settings)
    # Each member ends in its own way, with its own mu.
    assert batch.stop_reason == ("goal", "epochs", "mu_max", "mu_max", "epochs")
    assert len(set(batch.mu.tolist())) >= 4
    np.testing.assert_array_equal(batch.w[0, 2:], 0.0)  # dummy parameters never move
    np.testing.assert_array_equal(batch.w[1, 4:], 0.0)
    for b, member in enumerate(PADDED):
        prob1, w01 = padded_problem([member])
        alone = levenberg_marquardt(prob1, w01, settings)
        assert alone.stop_reason[0] == batch.stop_reason[b]
        assert alone.n_epochs[0] == batch.n_epochs[b]
        assert alone.mu[0] == batch.mu[b]
        np.testing.assert_allclose(alone.w[0], batch.w[b], rtol=0, atol=1e-12)
        np.testing.assert_allclose(alone.loss[0], batch.loss[b], rtol=1e-12, atol=1e-300)
        # the history grows with the epochs run: alone it ends where this member stopped
        width = alone.loss_history.shape[1]
        np.testing.assert_allclose(
            alone.loss_history[0], batch.loss_history[b, :width], rtol=1e-12, atol=1e-300
        )
        assert np.isnan(batch.loss_history[b, width:]).all()
    # A member that stopped early has NaN history afterwards and was never touched again.
    n0 = batch.n_epochs[0]
    assert n0 < 60
    assert np.isnan(batch.loss_history[0, n0 + 1 :]).all()
    assert np.isfinite(batch.loss_history[1]).all()


def test_batched_rosenbrock_from_several_starts():
    starts = np.array([[-1.2, 1.0], [2.0, -2.0], [0.0, 0.0], [1.0, 1.0]])
    batch = levenberg_marquardt(DenseProblem(rosenbrock_r, rosenbrock_J), starts)
    assert batch.stop_reason[3] == "goal" and batch.n_epochs[3] == 0  # started at the minimum
    assert np.isnan(batch.loss_history[3, 1:]).all()
    np.testing.assert_allclose(batch.w, np.ones((4, 2)), atol=1e-7)
    for b in range(4):
        alone = solve(rosenbrock_r, rosenbrock_J, starts[b])
        np.testing.assert_array_equal(alone.w[0], batch.w[b])
        assert alone.n_epochs[0] == batch.n_epochs[b]
        assert alone.mu[0] == batch.mu[b]


class PoisonAfterFirstCall(DenseProblem):
    """Returns NaN for the rows in ``poison`` on every call after the first: a solver that
    reads back rows of stopped problems would carry the NaN into their result."""

    def __init__(self, *args, poison, **kwargs):
        super().__init__(*args, **kwargs)
        self.poison, self.calls = poison, 0

    def residual(self, w):
        e = super().residual(w)
        self.calls += 1
        if self.calls > 1:
            e[self.poison] = np.nan
        return e


def test_stopped_problems_are_never_read_back():
    starts = np.array([[-1.2, 1.0], [2.0, -2.0], [0.0, 0.0], [1.0, 1.0]])
    problem = PoisonAfterFirstCall(rosenbrock_r, rosenbrock_J, poison=[3])
    calls = {"n": 0}

    def validation(w):
        calls["n"] += 1
        v = np.sum((w - 1.0) ** 2, axis=1)
        if calls["n"] > 1:
            v[3] = np.nan
        return v

    clean = levenberg_marquardt(DenseProblem(rosenbrock_r, rosenbrock_J), starts)
    for res in (
        levenberg_marquardt(PoisonAfterFirstCall(rosenbrock_r, rosenbrock_J, poison=[3]), starts),
        levenberg_marquardt(problem, starts, validation=validation),
    ):
        assert res.stop_reason[3] == "goal"
        assert res.loss[3] == 0.0 and res.mu[3] == 1e-3
        np.testing.assert_array_equal(res.w[3], [1.0, 1.0])
        np.testing.assert_array_equal(res.w[:3], clean.w[:3])
        np.testing.assert_array_equal(res.loss[:3], clean.loss[:3])


class BufferedProblem(DenseProblem):
    """Returns its normal equations in buffers it owns and overwrites on every call, made
    read-only (as a problem may, to guard its state): the solver must copy what it keeps."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.buffers = None

    def normal_equations(self, w):
        JtJ, Jte, loss = super().normal_equations(w)
        if self.buffers is None:
            self.buffers = tuple(np.empty_like(a) for a in (JtJ, Jte, loss))
        for buffer, value in zip(self.buffers, (JtJ, Jte, loss)):
            buffer.flags.writeable = True
            buffer[...] = value
            buffer.flags.writeable = False
        return self.buffers


def test_arrays_returned_by_the_problem_are_neither_written_nor_kept():
    starts = np.array([[-1.2, 1.0], [2.0, -2.0], [0.5, 0.5]])
    clean = levenberg_marquardt(DenseProblem(rosenbrock_r, rosenbrock_J), starts)
    buffered = levenberg_marquardt(BufferedProblem(rosenbrock_r, rosenbrock_J), starts)
    # the starts converge in different epochs, so later calls return fewer moved rows
    assert len(set(clean.n_epochs.tolist())) > 1
    np.testing.assert_array_equal(buffered.w, clean.w)
    np.testing.assert_array_equal(buffered.loss_history, clean.loss_history)


class IndefiniteProblem:
    """e = w (N = P = 1) with a wrong, negative JtJ = -0.3 for problem 0 (a protocol
    implementation need not be a DenseProblem). JtJ + mu I is not positive definite
    until mu > 0.3, so Cholesky fails for the first trials of problem 0."""

    n_problems, n_params = 2, 1

    def loss(self, w):
        return w[:, 0] ** 2

    def normal_equations(self, w):
        JtJ = np.array([[[-0.3]], [[1.0]]])
        return JtJ, w.copy(), self.loss(w)


def test_failed_cholesky_counts_as_rejected_trial():
    res = levenberg_marquardt(IndefiniteProblem(), np.ones((2, 1)), LMSettings(epochs=1))
    # Problem 0: mu = 1e-3, 1e-2, 1e-1 fail to factorise and count as rejected; mu = 1
    # gives dw = -1 / 0.7 and lowers the loss, so it is accepted and mu becomes 1 * 0.1.
    mu0 = 1e-3 * 10.0 * 10.0 * 10.0
    assert res.mu[0] == mu0 * 0.1
    np.testing.assert_allclose(res.w[0, 0], 1 - 1 / (-0.3 + mu0), rtol=1e-15)
    # Problem 1, in the same stacked factorisation, is unaffected: one accepted trial.
    assert res.mu[1] == 1e-3 * 0.1
    np.testing.assert_allclose(res.w[1, 0], 1 - 1 / (1 + 1e-3), rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------- network vs scipy


def test_network_jacobian_matches_central_differences():
    w = np.random.default_rng(3).standard_normal((2, 3 * H + 1))
    J = net_J(w)
    h = 1e-6
    for j in range(w.shape[1]):
        dw = np.zeros_like(w)
        dw[:, j] = h
        fd = (net_r(w + dw) - net_r(w - dw)) / (2 * h)
        np.testing.assert_allclose(J[:, :, j], fd, rtol=1e-7, atol=1e-8)


def test_network_fit_agrees_with_scipy_minpack():
    w0 = np.random.default_rng(1).standard_normal((8, 3 * H + 1))[[1, 3, 4]]
    res = levenberg_marquardt(DenseProblem(net_r, net_J), w0)
    for b in range(3):
        ref = least_squares(
            lambda p: net_r(p[None])[0],
            w0[b],
            jac=lambda p: net_J(p[None])[0],
            method="lm",
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
        )
        ref_loss = np.mean(ref.fun**2)
        assert ref_loss < 1e-8  # a good fit, not a poor local minimum
        np.testing.assert_allclose(res.loss[b], ref_loss, rtol=1e-5)
        np.testing.assert_allclose(res.loss[b], np.mean(net_r(res.w[b : b + 1]) ** 2), rtol=1e-12)


def test_finite_difference_fallback():
    w = np.random.default_rng(4).standard_normal((3, 3 * H + 1))
    JtJ, Jte, loss = DenseProblem(net_r, net_J).normal_equations(w)
    JtJ_fd, Jte_fd, loss_fd = DenseProblem(net_r).normal_equations(w)
    np.testing.assert_array_equal(loss_fd, loss)
    np.testing.assert_allclose(JtJ_fd, JtJ, rtol=1e-6, atol=1e-6 * np.abs(JtJ).max())
    np.testing.assert_allclose(Jte_fd, Jte, rtol=1e-6, atol=1e-6 * np.abs(Jte).max())
    res = solve(rosenbrock_r, None, [-1.2, 1.0])
    np.testing.assert_allclose(res.w[0], [1.0, 1.0], atol=1e-6)


def test_dense_problem_satisfies_protocol():
    assert isinstance(DenseProblem(rosenbrock_r, rosenbrock_J), LeastSquaresProblem)


# ----------------------------------------------------------------------------- stopping


def test_stop_epochs():
    res = solve(rosenbrock_r, rosenbrock_J, [-1.2, 1.0], epochs=3)
    assert res.stop_reason == ("epochs",)
    assert res.n_epochs[0] == 3
    assert res.loss_history.shape == (1, 4)
    assert np.isfinite(res.loss_history).all()
    np.testing.assert_allclose(res.loss_history[0, 0], (4.4**2 + 2.2**2) / 2, rtol=1e-14)
    assert res.loss[0] == res.loss_history[0, 3]
    # Three more epochs from where it stopped continue the same path as six epochs at once
    # (mu carried over by hand).
    six = solve(rosenbrock_r, rosenbrock_J, [-1.2, 1.0], epochs=6)
    more = solve(rosenbrock_r, rosenbrock_J, res.w[0], epochs=3, mu=float(res.mu[0]))
    np.testing.assert_array_equal(more.w, six.w)


def test_stop_goal():
    res = solve(rosenbrock_r, rosenbrock_J, [-1.2, 1.0], goal=1e-3)
    n = res.n_epochs[0]
    assert res.stop_reason == ("goal",)
    assert res.loss[0] <= 1e-3 < res.loss_history[0, n - 1]
    assert np.isnan(res.loss_history[0, n + 1 :]).all()


def test_stop_min_grad():
    res = solve(linear_r, linear_J, np.zeros(5), min_grad=1e-3)
    assert res.stop_reason == ("min_grad",)
    g = A_LIN.T @ (A_LIN @ res.w[0] - B_LIN)
    assert np.linalg.norm(g) < 1e-3
    # ... and it stopped at the first epoch where that held.
    short = solve(linear_r, linear_J, np.zeros(5), epochs=int(res.n_epochs[0]) - 1)
    g = A_LIN.T @ (A_LIN @ short.w[0] - B_LIN)
    assert np.linalg.norm(g) >= 1e-3


def test_stop_mu_max_when_no_step_reduces_the_loss():
    # r(w) = w^2 + 1 at w = 0: the gradient is exactly 0 and so is every step, so every
    # trial is rejected and mu climbs by mu_inc past mu_max within the first epoch.
    problem = DenseProblem(lambda w: w**2 + 1, lambda w: (2 * w)[:, :, None])
    res = levenberg_marquardt(problem, np.zeros((1, 1)), LMSettings(min_grad=0.0))
    mu = 1e-3
    while mu <= 1e10:
        mu *= 10.0
    assert res.stop_reason == ("mu_max",)
    assert res.n_epochs[0] == 1
    assert res.mu[0] == mu
    assert res.w[0, 0] == 0.0 and res.loss[0] == 1.0
    np.testing.assert_array_equal(res.loss_history[0, :2], [1.0, 1.0])
    # With the default min_grad the zero gradient stops it first, before any trial.
    res = levenberg_marquardt(problem, np.zeros((1, 1)))
    assert res.stop_reason == ("min_grad",) and res.n_epochs[0] == 0 and res.mu[0] == 1e-3


def test_stop_order_goal_before_min_grad():
    problem = DenseProblem(lambda w: w, lambda w: np.ones((len(w), 1, 1)))
    res = levenberg_marquardt(problem, np.zeros((1, 1)))  # loss 0 and gradient 0
    assert res.stop_reason == ("goal",) and res.n_epochs[0] == 0


EXP_BUMP = np.array([5.0, 4, 5, 6, 7, 8, 9, 3, 4, 5, 6, 7, 8, 9] + [10.0] * 30)


def exp_validations(w):
    """Four validation losses along the exp problem's path w_k ~ -k (k = epochs done)."""
    k = np.rint(-w[:, 0]).astype(int)
    return np.array(
        [
            (w[0, 0] + 2.3) ** 2,  # lowest after 2 epochs, then rises for good
            np.exp(w[1, 0]),  # improves every epoch
            max(w[2, 0] + 2.5, 0.0),  # improves for 3 epochs, then exactly flat
            EXP_BUMP[k[3]],  # rises for 5 epochs, improves once at epoch 7, rises again
        ]
    )


def test_stop_max_fail_restores_best_validation_weights():
    problem = DenseProblem(exp_r, exp_J)
    w0 = np.zeros((4, 1))
    settings = LMSettings(min_grad=0.0, epochs=30)
    res = levenberg_marquardt(problem, w0, settings, validation=exp_validations)
    # As trainlm: a rise counts as a failure, an improvement resets the count, an equal
    # validation loss does neither.
    assert res.stop_reason == ("max_fail", "epochs", "epochs", "max_fail")
    assert res.n_epochs.tolist() == [8, 30, 30, 13]
    path = [
        levenberg_marquardt(problem, w0[:1], LMSettings(min_grad=0.0, epochs=k)) for k in range(31)
    ]
    for b, best_epoch in enumerate([2, 30, 3, 7]):
        np.testing.assert_array_equal(res.w[b], path[best_epoch].w[0])
        assert res.loss[b] == path[best_epoch].loss[0] == res.loss_history[b, best_epoch]
    v = res.val_history[0]
    assert np.nanargmin(v) == 2
    assert np.all(np.diff(v[2:9]) > 0) and np.isnan(v[9:]).all()
    np.testing.assert_allclose(v[2], (path[2].w[0, 0] + 2.3) ** 2, rtol=1e-15)
    np.testing.assert_array_equal(res.val_history[3, :14], EXP_BUMP[:14])
    assert np.isnan(res.val_history[3, 14:]).all()


def test_stop_order_epochs_before_max_fail_and_mu_max_before_epochs():
    # Member 0 reaches 6 failures exactly at the last epoch: 'epochs' is tested first,
    # and its best-validation weights are still the ones returned.
    problem = DenseProblem(exp_r, exp_J)
    res = levenberg_marquardt(
        problem, np.zeros((4, 1)), LMSettings(min_grad=0.0, epochs=8), exp_validations
    )
    assert res.stop_reason[0] == "epochs"
    two = levenberg_marquardt(problem, np.zeros((1, 1)), LMSettings(min_grad=0.0, epochs=2))
    np.testing.assert_array_equal(res.w[0], two.w[0])
    # An exhausted damping search in the last epoch is reported as 'mu_max'.
    flat = DenseProblem(lambda w: w**2 + 1, lambda w: (2 * w)[:, :, None])
    res = levenberg_marquardt(flat, np.zeros((1, 1)), LMSettings(min_grad=0.0, epochs=1))
    assert res.stop_reason == ("mu_max",)
    # A loss at the goal wins over the epoch limit.
    zero = DenseProblem(lambda w: w, lambda w: np.ones((len(w), 1, 1)))
    res = levenberg_marquardt(zero, np.zeros((1, 1)), LMSettings(epochs=0))
    assert res.stop_reason == ("goal",)


def test_callback_called_once_per_epoch():
    calls = []
    starts = np.array([[-1.2, 1.0], [1.0, 1.0]])
    res = levenberg_marquardt(
        DenseProblem(rosenbrock_r, rosenbrock_J),
        starts,
        LMSettings(epochs=10),
        callback=lambda epoch, loss, active: calls.append((epoch, loss, active)),
    )
    assert [c[0] for c in calls] == list(range(11))
    for epoch, loss, active in calls:
        np.testing.assert_array_equal(active, res.n_epochs > epoch)
        np.testing.assert_array_equal(loss[0], res.loss_history[0, epoch])
    assert not calls[-1][2].any()


# ----------------------------------------------------------------------------- mu schedule


def test_mu_schedule_on_linear_problem():
    # A quadratic: the first damped steps all lower the loss (the third would already be
    # below what the loss can resolve), so mu goes 1e-3 -> 1e-4 -> 1e-5.
    for k in range(3):
        res = solve(linear_r, linear_J, np.zeros(5), epochs=k, min_grad=0.0)
        assert res.mu[0] == mu_after_accepts(k)
        assert res.n_epochs[0] == k


def test_mu_schedule_reaches_floor():
    # exp(w): every step is accepted, so after k epochs mu = max(1e-3 * 0.1**k, 1e-20).
    for k in (0, 1, 5, 16, 17, 18, 25):
        res = solve(exp_r, exp_J, [0.0], epochs=k, min_grad=0.0)
        assert res.mu[0] == mu_after_accepts(k)
        np.testing.assert_allclose(res.mu[0], max(1e-3 * 0.1**k, 1e-20), rtol=1e-13)
    assert res.mu[0] == 1e-20


def test_mu_increases_after_rejected_trials():
    # atan from w = 2: trials with mu = 1e-3 and 1e-2 overshoot (|atan| grows), mu = 0.1 is
    # accepted, so after one epoch mu = 1e-3 * 10 * 10 * 0.1 and w = 2 - J r / (J^2 + 0.1).
    res = solve(atan_r, atan_J, [2.0], epochs=1)
    assert res.mu[0] == 1e-3 * 10.0 * 10.0 * 0.1
    J, r = 1 / 5, np.arctan(2.0)
    np.testing.assert_allclose(res.w[0, 0], 2 - J * r / (J**2 + 1e-3 * 10.0 * 10.0), rtol=1e-14)


# ----------------------------------------------------------------------------- validation of input


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"epochs": -1}, "epochs"),
        ({"epochs": 2.5}, "epochs"),
        ({"epochs": True}, "epochs"),
        ({"mu": 0.0}, "mu must be > 0"),
        ({"mu": float("nan")}, "finite"),
        ({"mu_dec": 1.0}, "mu_dec"),
        ({"mu_dec": 0.0}, "mu_dec"),
        ({"mu_inc": 1.0}, "mu_inc"),
        ({"mu_max": 1e-4}, "mu_max"),
        ({"min_grad": -1.0}, "min_grad"),
        ({"goal": -1.0}, "goal"),
        ({"max_fail": 0}, "max_fail"),
        ({"mu": "1e-3"}, "real number"),
    ],
)
def test_settings_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LMSettings(**kwargs)


def test_settings_are_frozen():
    with pytest.raises(AttributeError):
        LMSettings().mu = 1.0  # type: ignore[misc]


def test_bad_inputs_are_refused():
    problem = DenseProblem(rosenbrock_r, rosenbrock_J, n_problems=1, n_params=2)
    with pytest.raises(ValueError, match=r"w0 must have shape \(B, P\)"):
        levenberg_marquardt(problem, np.zeros(2))
    with pytest.raises(ValueError, match="n_problems=1"):
        levenberg_marquardt(problem, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="non-finite"):
        levenberg_marquardt(problem, np.array([[np.nan, 1.0]]))
    bad = DenseProblem(lambda w: w[:, 0], rosenbrock_J)
    with pytest.raises(ValueError, match="residual_fn returned shape"):
        levenberg_marquardt(bad, np.zeros((1, 2)))
    bad = DenseProblem(rosenbrock_r, lambda w: np.zeros((1, 2)))
    with pytest.raises(ValueError, match="jacobian_fn returned shape"):
        levenberg_marquardt(bad, np.zeros((1, 2)))
    nan = DenseProblem(lambda w: np.sqrt(np.maximum(w, 0)) / np.sign(w), lambda w: w[:, :, None])
    with pytest.raises(ValueError, match=r"not finite for problems \[1\]"):
        with np.errstate(invalid="ignore", divide="ignore"):
            levenberg_marquardt(nan, np.array([[1.0], [0.0]]))


def test_w0_is_not_modified():
    w0 = np.array([[-1.2, 1.0]])
    solve(rosenbrock_r, rosenbrock_J, w0)
    np.testing.assert_array_equal(w0, [[-1.2, 1.0]])


def test_damped_step_does_not_depend_on_the_memory_layout_of_jtj():
    """A problem may return JᵀJ in Fortran order: the damping must still be added."""
    from robodyn.lm import _damped_steps

    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 40, 5))
    jtj = np.einsum("bnp,bnq->bpq", J, J)
    jte = rng.normal(size=(3, 5))
    mu = np.array([1e-3, 1.0, 10.0])
    expected = np.stack([-np.linalg.solve(jtj[k] + mu[k] * np.eye(5), jte[k]) for k in range(3)])
    fortran = np.asfortranarray(jtj)
    for rows in (None, np.array([0, 1, 2])):
        for layout in (jtj, fortran, jtj.transpose(0, 2, 1)):  # JᵀJ is symmetric
            dw, ok = _damped_steps(layout, jte, mu, rows)
            assert ok.all()
            np.testing.assert_allclose(dw, expected, rtol=1e-10, atol=0)
    np.testing.assert_array_equal(fortran, jtj)  # the input is left as it was
