"""The batched Levenberg–Marquardt solver, in named steps.

One epoch of every problem still running: the stop tests (:func:`_stop_tests`), the damping
search (:func:`_damping_search`), the new normal equations where a step was accepted, the
validation bookkeeping (:class:`_Validation`). :func:`levenberg_marquardt` strings them
together; the arithmetic is MATLAB trainlm's (see its docstring).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from .. import interrupt
from ..errors import SettingsError
from .problems import FloatArray, LeastSquaresProblem
from .settings import MU_FLOOR, LMSettings, StopReason

__all__ = ["LMResult", "levenberg_marquardt"]

BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class LMResult:
    """Outcome of :func:`levenberg_marquardt`.

    Attributes
    ----------
    w : ndarray, shape (B, P)
        Final parameters; with validation, each problem's best-validation parameters.
    loss : ndarray, shape (B,)
        Training loss (mean squared residual) at ``w``.
    n_epochs : ndarray of int, shape (B,)
        Epochs each problem ran before it stopped.
    stop_reason : tuple of StopReason, length B
        Why each problem stopped (a ``str`` enum: 'goal', 'mu_max', 'min_grad', 'epochs',
        'max_fail').
    loss_history : ndarray, shape (B, max(n_epochs) + 1)
        Training loss after 0, 1, ... epochs; NaN after the problem stopped. It grows with
        the epochs run, not with the epoch limit.
    val_history : ndarray, shape (B, max(n_epochs) + 1), or None
        Validation loss likewise; None without validation.
    mu : ndarray, shape (B,)
        Damping of each problem when it stopped.
    """

    w: FloatArray
    loss: FloatArray
    n_epochs: NDArray[np.int64]
    stop_reason: tuple[StopReason, ...]
    loss_history: FloatArray
    val_history: FloatArray | None
    mu: FloatArray


def _readonly(a: np.ndarray) -> np.ndarray:
    # User callbacks get views they cannot write into, so they cannot corrupt solver state.
    v = a.view()
    v.flags.writeable = False
    return v


def _check_outputs(name: str, arrays: dict[str, tuple[np.ndarray, tuple[int, ...]]]) -> None:
    for what, (a, shape) in arrays.items():
        if a.shape != shape:
            raise SettingsError(f"{name} returned {what} of shape {a.shape}, expected {shape}")


def _damped_steps(
    JtJ: FloatArray, Jte: FloatArray, mu: FloatArray, rows: np.ndarray | None = None
) -> tuple[FloatArray, BoolArray]:
    """``dw[k] = -(JtJ[r] + mu[k] I)^-1 Jte[r]`` by Cholesky, for the problems ``r = rows[k]``
    (default: all K stacked problems).

    Returns ``dw`` (K, P) and ``ok`` (K,): False where the damped matrix is not numerically
    positive definite (or the step is not finite); the caller treats such a trial as
    rejected, so ``mu`` grows until the factorisation succeeds, which is the fallback.
    ``JtJ`` and ``Jte`` are not modified.
    """
    A = JtJ.copy() if rows is None else JtJ[rows]  # the one copy: fancy indexing copies
    if not A.flags.c_contiguous:  # (a problem may return JtJ in any layout)
        A = np.ascontiguousarray(A)  # the reshape below must be a view, and A[k].T Fortran
    K, P, _ = A.shape
    A.reshape(K, P * P)[:, :: P + 1] += mu[:, None]  # add mu to the diagonals in place
    # the right-hand sides -Jte, a new C-ordered array that posv overwrites row by row with
    # the steps (solving for -b gives exactly the negated solution: no pass to negate after)
    dw = np.negative(Jte if rows is None else Jte[rows])
    failed = []
    for k in range(K):
        # LAPACK posv (potrf + potrs in one call) on A[k].T: the Fortran-ordered view of a
        # symmetric matrix is the matrix itself, so it factorises in place with no copy
        # (measured 2-3x faster than np.linalg.cholesky on the stack, which copies).
        info = lapack.dposv(A[k].T, dw[k], lower=1, overwrite_a=1, overwrite_b=1)[2]
        if info != 0:
            failed.append(k)  # not numerically positive definite: a rejected trial
    ok = np.isfinite(dw).all(axis=1)
    ok[failed] = False
    dw[~ok] = 0.0
    return dw, ok


class _Calls:
    """The problem's ``loss`` and ``normal_equations`` (and the validation loss), shape-checked
    and always compact: the rows asked for, in that order."""

    def __init__(self, problem: LeastSquaresProblem, B: int, P: int,
                 validation: Callable[[FloatArray], FloatArray] | None):
        self.problem, self.B, self.P, self.validation = problem, B, P, validation
        self.row_selection = bool(getattr(problem, "supports_rows", False))

    def normal_equations(self, w: FloatArray, rows: np.ndarray | None = None):
        selecting = rows is not None and self.row_selection
        out = (self.problem.normal_equations(_readonly(w), rows=rows) if selecting
               else self.problem.normal_equations(_readonly(w)))
        JtJ, Jte, loss = (np.asarray(a, dtype=np.float64) for a in out)
        K = len(rows) if selecting else self.B
        _check_outputs("problem.normal_equations",
                       {"JtJ": (JtJ, (K, self.P, self.P)), "Jte": (Jte, (K, self.P)), "loss": (loss, (K,))})
        if rows is not None and not selecting:
            return JtJ[rows], Jte[rows], loss[rows]
        return JtJ, Jte, loss

    def loss(self, w: FloatArray, rows: np.ndarray) -> FloatArray:
        if self.row_selection:
            loss = np.asarray(self.problem.loss(_readonly(w), rows=rows), dtype=np.float64)
            _check_outputs("problem.loss", {"loss": (loss, (len(rows),))})
            return loss
        loss = np.asarray(self.problem.loss(_readonly(w)), dtype=np.float64)
        _check_outputs("problem.loss", {"loss": (loss, (self.B,))})
        return loss[rows]

    def validation_loss(self, w: FloatArray) -> FloatArray:
        v = np.asarray(self.validation(_readonly(w)), dtype=np.float64)
        _check_outputs("validation", {"validation loss": (v, (self.B,))})
        return v


class _Validation:
    """trainlm's validation bookkeeping: best loss, its weights, consecutive failures."""

    def __init__(self, vloss: FloatArray, w: FloatArray, loss: FloatArray):
        self.best_val, self.best_w, self.best_loss = vloss.copy(), w.copy(), loss.copy()
        self.n_fail = np.zeros(vloss.shape[0], dtype=np.int64)

    def update(self, vloss: FloatArray, w: FloatArray, loss: FloatArray, active: BoolArray) -> None:
        improved = active & (vloss < self.best_val)
        worse = active & (vloss > self.best_val)
        self.best_val[improved] = vloss[improved]
        self.best_w[improved] = w[improved]
        self.best_loss[improved] = loss[improved]
        self.n_fail[improved] = 0
        self.n_fail[worse] += 1


def _stop_tests(s: LMSettings, epoch: int, loss, mu, Jte, validation: _Validation | None):
    """The stop tests in trainlm's order: (reason, mask where it holds)."""
    grad_norm = np.sqrt(np.add.reduce(Jte * Jte, axis=1))  # np.linalg.norm's sum, fewer calls
    tests = [
        (StopReason.GOAL, loss <= s.goal),
        (StopReason.MU_MAX, mu > s.mu_max),
        (StopReason.MIN_GRAD, grad_norm < s.min_grad),
        (StopReason.EPOCHS, np.full(loss.shape, epoch == s.epochs)),
    ]
    if validation is not None:
        tests.append((StopReason.MAX_FAIL, validation.n_fail >= s.max_fail))
    return tests


def _damping_search(calls: _Calls, s: LMSettings, w, loss, mu, JtJ, Jte, active: BoolArray) -> BoolArray:
    """One epoch's damping search of every active problem; updates ``w`` and ``mu`` in place
    and returns the mask of problems whose step was accepted.

    All problems still searching take a trial together (one stacked Cholesky); a trial is
    accepted where its loss is lower, else ``mu`` grows, until ``mu`` passes ``mu_max``.
    """
    searching = active.copy()
    accepted = np.zeros(active.shape, dtype=bool)
    while searching.any():
        interrupt.check()  # a stop request ends the fit between trials, never inside one
        idx = np.flatnonzero(searching)
        dw, ok = _damped_steps(JtJ, Jte, mu[idx], idx)
        better = np.zeros(idx.size, dtype=bool)
        if ok.any():
            trial_w = w.copy()
            trial_w[idx[ok]] += dw[ok]
            trial_loss = calls.loss(trial_w, idx)  # only the searching rows are evaluated
            better = ok & (trial_loss < loss[idx])
            acc = idx[better]
            w[acc] = trial_w[acc]
            accepted[acc] = True
            mu[acc] = np.maximum(mu[acc] * s.mu_dec, MU_FLOOR)
        rej = idx[~better]
        mu[rej] *= s.mu_inc
        searching[idx[better]] = False
        searching[rej[mu[rej] > s.mu_max]] = False
    return accepted


def _check_inputs(problem, w0, settings, validation, callback) -> FloatArray:
    if not isinstance(settings, LMSettings):
        raise SettingsError(f"settings must be an LMSettings, got {type(settings).__name__}")
    w = np.array(w0, dtype=np.float64, copy=True)
    if w.ndim != 2 or w.shape[0] < 1 or w.shape[1] < 1:
        raise SettingsError(f"w0 must have shape (B, P) with B, P >= 1, got shape {w.shape}; "
                            "for a single problem pass w0[None, :]")
    nb, npar = getattr(problem, "n_problems", None), getattr(problem, "n_params", None)
    if (nb is not None and nb != w.shape[0]) or (npar is not None and npar != w.shape[1]):
        raise SettingsError(f"w0 has shape {w.shape} but the problem has n_problems={nb}, n_params={npar}")
    if not np.all(np.isfinite(w)):
        bad_rows = np.flatnonzero(~np.isfinite(w).all(axis=1)).tolist()
        raise SettingsError(f"w0 has non-finite entries in problems {bad_rows}")
    if validation is not None and not callable(validation):
        raise SettingsError("validation must be callable w (B, P) -> (B,) or None")
    if callback is not None and not callable(callback):
        raise SettingsError("callback must be callable (epoch, loss, active) or None")
    return w


class _Run:
    """One solve's state (every array row by row per problem) and its epoch's steps, in the
    order :func:`levenberg_marquardt` lists them."""

    def __init__(self, calls: _Calls, settings: LMSettings, w: FloatArray):
        self.calls, self.s, self.w = calls, settings, w
        B = w.shape[0]
        # the solver's own copies, updated row by row: never written into the problem's arrays,
        # which may be read-only or buffers it reuses
        self.JtJ, self.Jte, self.loss = (np.array(a, dtype=np.float64) for a in calls.normal_equations(w))
        bad = ~(np.isfinite(self.loss) & np.isfinite(self.Jte).all(1) & np.isfinite(self.JtJ).all((1, 2)))
        if bad.any():
            raise SettingsError(f"the loss or normal equations at w0 are not finite for problems "
                                f"{np.flatnonzero(bad).tolist()}; check w0, the targets and the model")
        self.mu = np.full(B, float(settings.mu))
        self.active = np.ones(B, dtype=bool)
        self.n_epochs = np.zeros(B, dtype=np.int64)
        self.reasons: list[StopReason | None] = [None] * B
        self.loss_history = [self.loss.copy()]  # one row per epoch: memory grows with epochs run, not the limit
        self.book: _Validation | None = None
        self.val_history: list[FloatArray] | None = None
        if calls.validation is not None:
            vloss = calls.validation_loss(w)
            self.book = _Validation(vloss, w, self.loss)
            self.val_history = [vloss.copy()]

    def begin_epoch(self, epoch: int, callback) -> bool:
        """The stop tests and the callback of epoch ``epoch``; whether any problem goes on."""
        interrupt.check()
        for reason, holds in _stop_tests(self.s, epoch, self.loss, self.mu, self.Jte, self.book):
            stopping = self.active & holds
            for b in np.flatnonzero(stopping):
                self.reasons[b] = reason
            self.active &= ~stopping
        if callback is not None:
            callback(epoch, self.loss.copy(), self.active.copy())
        return bool(self.active.any())

    def step(self) -> None:
        """The damping search, new normal equations where a step was accepted (only there:
        a rejected trial changes neither J nor JᵀJ, so the retries reuse them), the histories
        and the validation bookkeeping."""
        accepted = _damping_search(self.calls, self.s, self.w, self.loss, self.mu, self.JtJ, self.Jte, self.active)
        if accepted.any():
            moved = np.flatnonzero(accepted)  # only the problems whose w moved take new values
            self.JtJ[moved], self.Jte[moved], self.loss[moved] = self.calls.normal_equations(self.w, moved)
        self.n_epochs[self.active] += 1
        self.loss_history.append(np.where(self.active, self.loss, np.nan))
        if self.book is not None:
            vloss = self.calls.validation_loss(self.w)
            self.val_history.append(np.where(self.active, vloss, np.nan))  # type: ignore[union-attr]
            self.book.update(vloss, self.w, self.loss, self.active)

    def result(self) -> LMResult:
        if self.book is not None:
            w_out, loss_out = self.book.best_w, self.book.best_loss
        else:
            w_out, loss_out = self.w, self.loss.copy()
        return LMResult(
            w=w_out,
            loss=loss_out,
            n_epochs=self.n_epochs,
            stop_reason=tuple(self.reasons),  # type: ignore[arg-type]
            loss_history=np.stack(self.loss_history, axis=1),
            val_history=None if self.val_history is None else np.stack(self.val_history, axis=1),
            mu=self.mu,
        )


def levenberg_marquardt(
    problem: LeastSquaresProblem,
    w0: FloatArray,
    settings: LMSettings = LMSettings(),
    validation: Callable[[FloatArray], FloatArray] | None = None,
    callback: Callable[[int, FloatArray, BoolArray], None] | None = None,
) -> LMResult:
    """Minimise each problem's mean squared residual by Levenberg-Marquardt, as MATLAB's trainlm.

    Every problem ``b`` of the batch runs, independently of the others::

        loss, JtJ, Jte = at w
        for epoch in 0, 1, ...:
            stop if loss <= goal                      ('goal')
            stop if mu > mu_max                       ('mu_max')
            stop if ||Jte||_2 < min_grad              ('min_grad')
            stop if epoch == epochs                   ('epochs')
            stop if validation fails >= max_fail      ('max_fail', validation only)
            while mu <= mu_max:
                dw = -(JtJ + mu I)^-1 Jte             (Cholesky)
                if loss(w + dw) < loss:
                    w = w + dw; mu = max(mu * mu_dec, 1e-20); break
                mu = mu * mu_inc
            loss, JtJ, Jte = at w
            validation bookkeeping

    The tests are made in the order listed; the first that holds names the reason. An
    epoch whose search exhausts ``mu`` leaves ``w`` unchanged and counts as an epoch; the
    next epoch then stops with 'mu_max'. A trial whose damped matrix is not positive
    definite (Cholesky fails), or whose loss is NaN, is rejected like any other.

    Validation bookkeeping follows trainlm: the validation loss at ``w0`` is the first
    best; a lower validation loss becomes the new best (its weights are kept) and resets
    the failure count, a higher one adds a failure, an equal one changes neither. On
    return, each problem's ``w`` and ``loss`` are those of its best validation loss, as
    trainlm restores the best-validation network.

    Batching: in each damping trial the problems still searching solve together; problems
    that have accepted their step, or have stopped, are left alone, so a batch gives each
    problem the result it gets alone.

    Parameters
    ----------
    problem : LeastSquaresProblem
        The ``B`` problems, e.g. a :class:`~robodyn.lm.DenseProblem`.
    w0 : ndarray, shape (B, P)
        Initial parameters; not modified.
    settings : LMSettings
        Damping schedule and stopping criteria.
    validation : callable, optional
        ``validation(w (B, P)) -> (B,)`` validation loss; enables 'max_fail' stopping and
        the restoring of each problem's best-validation weights.
    callback : callable, optional
        ``callback(epoch, loss (B,), active (B,) bool)``, called once for each epoch index
        ``0, 1, ..., max(n_epochs)`` after the stopping tests (index 0: before the first
        step), with the current training loss of every problem and the mask of those that
        go on to run another epoch. The last call has ``active`` all False.

    Returns
    -------
    LMResult

    Raises
    ------
    SettingsError (a ValueError)
        If ``w0`` is not a finite (B, P) array matching the problem, if the problem
        returns arrays of the wrong shape, or if the initial loss or normal equations are
        not finite.
    robodyn.interrupt.Interrupted
        At the start of an epoch or damping trial after a stop request (the command line's
        SIGINT/SIGTERM handlers, :mod:`robodyn.interrupt`).
    """
    w = _check_inputs(problem, w0, settings, validation, callback)
    run = _Run(_Calls(problem, *w.shape, validation), settings, w)
    for epoch in range(settings.epochs + 1):
        if not run.begin_epoch(epoch, callback):
            break
        run.step()
    return run.result()
