"""A straightforward NumPy Levenberg-Marquardt: the reference robodyn's LM is checked against.

One problem (one joint) at a time, the textbook way: build the dense Jacobian J (N, P),
form ``J.T @ J``, solve ``(JᵀJ + mu I) dw = -Jᵀe`` with ``np.linalg.solve``, and follow
MATLAB trainlm's damping schedule, the same one :func:`robodyn.lm.levenberg_marquardt`
follows. Nothing is batched, chunked, reused or parallelised on purpose: this is what
robodyn's LM is timed against (``bench_lm.py``) and must agree with to rounding
(``tests/test_lm_reference.py``).

The loss is MATLAB's ``mse``: the mean of ``e**2`` over the N samples, ``e = model - target``.

Not part of the package: imported by path from the benchmark and the test.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["NaiveLMResult", "joint_functions", "naive_lm"]

#: trainlm never lets mu fall below this after an accepted step (as robodyn.lm.MU_FLOOR).
MU_FLOOR = 1e-20


@dataclass(frozen=True)
class NaiveLMResult:
    """w (P,), loss (mean squared residual at w), epochs run, stop reason, loss after
    0, 1, ... epochs (epochs + 1 entries, NaN after the stop), final mu."""

    w: np.ndarray
    loss: float
    n_epochs: int
    stop_reason: str
    loss_history: np.ndarray
    mu: float


def naive_lm(
    residual: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray],
    w0: np.ndarray,
    *,
    epochs: int,
    mu: float = 1e-3,
    mu_dec: float = 0.1,
    mu_inc: float = 10.0,
    mu_max: float = 1e10,
    min_grad: float = 0.0,
    goal: float = 0.0,
) -> NaiveLMResult:
    """Levenberg-Marquardt on one problem with trainlm's schedule.

    Parameters
    ----------
    residual : callable
        ``residual(w (P,)) -> e (N,)``, ``e = model - target``.
    jacobian : callable
        ``jacobian(w (P,)) -> J (N, P)``, ``J = de/dw``.
    w0 : ndarray, shape (P,)
        Initial parameters (not modified).
    epochs, mu, mu_dec, mu_inc, mu_max, min_grad, goal
        As :class:`robodyn.lm.LMSettings` (``min_grad`` defaults to 0 here: off).
    """
    w = np.array(w0, dtype=np.float64, copy=True)
    P = w.size
    eye = np.eye(P)

    def loss_of(e: np.ndarray) -> float:
        return float(np.mean(e**2))

    e = residual(w)
    J = jacobian(w)
    JtJ, Jte, loss = J.T @ J, J.T @ e, loss_of(e)
    history = np.full(epochs + 1, np.nan)
    history[0] = loss
    reason = ""
    epoch = 0
    for epoch in range(epochs + 1):
        # trainlm's stopping tests, in its order
        if loss <= goal:
            reason = "goal"
        elif mu > mu_max:
            reason = "mu_max"
        elif np.linalg.norm(Jte) < min_grad:
            reason = "min_grad"
        elif epoch == epochs:
            reason = "epochs"
        if reason:
            break
        accepted = False
        while mu <= mu_max:
            dw = -np.linalg.solve(JtJ + mu * eye, Jte)
            trial = w + dw
            trial_loss = loss_of(residual(trial))
            if trial_loss < loss:
                w = trial
                mu = max(mu * mu_dec, MU_FLOOR)
                accepted = True
                break
            mu *= mu_inc
        if accepted:
            e = residual(w)
            J = jacobian(w)
            JtJ, Jte, loss = J.T @ J, J.T @ e, loss_of(e)
        history[epoch + 1] = loss
    return NaiveLMResult(w=w, loss=loss, n_epochs=epoch, stop_reason=reason,
                         loss_history=history, mu=mu)


def joint_functions(network, joint: int, x, z, u, target):
    """``residual(w (P,))`` and ``jacobian(w (P,))`` of one joint of a structured network.

    ``network`` is a :class:`robodyn.models.network.StructuredNetwork` with ``n_out`` joints;
    joint ``joint`` alone is evaluated through a one-joint network of the same structure
    (the joints share x, z, u and differ only in their weights and target), with the
    network's own analytic Jacobian. ``target`` is (B, N) as in ``NetworkProblem``.
    """
    from robodyn.models.network import StructuredNetwork

    single = StructuredNetwork(1, network.n_u, network.n_x, network.n_z,
                               network.hidden, network.activation.name)
    t = np.ascontiguousarray(target[joint])

    def residual(w: np.ndarray) -> np.ndarray:
        return single.forward(w[None, :], x, z, u)[0] - t

    def jacobian(w: np.ndarray) -> np.ndarray:
        _, jac = single.forward_and_jacobian(w[None, :], x, z, u)
        return jac[0]  # (N, P), a view of the contiguous (P, N) block

    return residual, jacobian


def niim_problem(dataset, *, hidden=(2,), activation="bipolar", chunk_size=20000):
    """The NIIM training problem on ``dataset``: exactly what ``NIIM().fit`` solves, built by
    the same function (:func:`robodyn.models.problem.build_problem`).

    Returns ``(network, problem, (x, z, u, target))``: the
    :class:`~robodyn.models.network.StructuredNetwork`, the
    :class:`~robodyn.models.problem.NetworkProblem` and its scaled inputs x (N, n),
    z (N, 2n), u (N, n) and target (n, N).
    """
    from robodyn.models.problem import build_problem

    setup = build_problem(dataset, target="tau", hidden=tuple(hidden), activation=activation,
                          chunk_size=chunk_size, keep_arrays=True)
    return setup.network, setup.problem, setup.arrays
