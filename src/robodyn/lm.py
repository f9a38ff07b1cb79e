"""Levenberg-Marquardt with the behaviour of MATLAB's ``trainlm``, batched over problems.

robodyn trains one small network per joint; the ``B`` networks are independent
least-squares problems that are solved together as one batch. Each problem keeps its own
damping ``mu``, its own stopping state and (optionally) its own validation bookkeeping;
the batch only shares the NumPy calls.

Conventions
-----------
- ``w`` has shape ``(B, P)``: one row of ``P`` parameters per problem.
- The residual is ``e = model - target`` with ``N`` samples per problem, ``J = de/dw``.
- The loss is MATLAB's ``mse`` performance: ``mean(e**2)`` over the ``N`` samples, in the
  squared units of the residual.
- ``JtJ = J^T J`` and ``Jte = J^T e`` are sums over samples (not divided by ``N``), so
  ``Jte`` is half the gradient of the sum of squared residuals.

Speed: ``JtJ`` and ``Jte`` are formed once per epoch and reused by every damping trial of
that epoch; a trial costs one batched Cholesky factorisation, two triangular solves and
one loss evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from .errors import SettingsError
__all__ = [
    "DenseProblem",
    "LMResult",
    "LMSettings",
    "LeastSquaresProblem",
    "levenberg_marquardt",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: MATLAB's trainlm never lets mu fall below this after an accepted step.
MU_FLOOR = 1e-20

STOP_REASONS = ("goal", "mu_max", "min_grad", "epochs", "max_fail")


# ----------------------------------------------------------------------------- settings


def _validate_settings(s: LMSettings) -> None:
    """The one place where LMSettings are checked; raises ValueError saying the fix."""

    def real(name: str) -> float:
        value = getattr(s, name)
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise SettingsError(f"LMSettings.{name} must be a real number, got {value!r}")
        if not math.isfinite(value):
            raise SettingsError(f"LMSettings.{name} must be finite, got {value!r}")
        return float(value)

    def integer(name: str, minimum: int) -> int:
        value = getattr(s, name)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise SettingsError(
                f"LMSettings.{name} must be an int, got {value!r}; pass e.g. {name}={minimum}"
            )
        if value < minimum:
            raise SettingsError(f"LMSettings.{name} must be >= {minimum}, got {value}")
        return int(value)

    integer("epochs", 0)
    integer("max_fail", 1)
    mu, mu_dec, mu_inc, mu_max = real("mu"), real("mu_dec"), real("mu_inc"), real("mu_max")
    min_grad, goal = real("min_grad"), real("goal")
    if mu <= 0:
        raise SettingsError(f"LMSettings.mu must be > 0 (MATLAB's default is 1e-3), got {mu!r}")
    if not 0 < mu_dec < 1:
        raise SettingsError(
            f"LMSettings.mu_dec must satisfy 0 < mu_dec < 1 (default 0.1), got {mu_dec!r}"
        )
    if not mu_inc > 1:
        raise SettingsError(f"LMSettings.mu_inc must be > 1 (default 10), got {mu_inc!r}")
    if mu_max < mu:
        raise SettingsError(
            f"LMSettings.mu_max ({mu_max!r}) must be >= the initial mu ({mu!r}); "
            "raise mu_max (default 1e10) or lower mu"
        )
    if min_grad < 0:
        raise SettingsError(f"LMSettings.min_grad must be >= 0 (0 disables it), got {min_grad!r}")
    if goal < 0:
        raise SettingsError(
            f"LMSettings.goal must be >= 0 (the loss is a mean square), got {goal!r}"
        )


@dataclass(frozen=True)
class LMSettings:
    """Settings of :func:`levenberg_marquardt`; names and defaults follow MATLAB's trainlm.

    Parameters
    ----------
    epochs : int
        Maximum number of epochs (accepted or exhausted damping searches), >= 0.
    mu : float
        Initial damping, > 0.
    mu_dec : float
        Factor applied to ``mu`` after an accepted step, in (0, 1). ``mu`` never falls
        below 1e-20.
    mu_inc : float
        Factor applied to ``mu`` after a rejected trial, > 1.
    mu_max : float
        A problem stops ('mu_max') once its ``mu`` exceeds this, >= ``mu``.
    min_grad : float
        A problem stops ('min_grad') once ``||J^T e||_2`` falls below this, >= 0.
    goal : float
        A problem stops ('goal') once its loss (mean squared residual) is <= this, >= 0.
    max_fail : int
        With validation only: a problem stops ('max_fail') after this many consecutive
        epochs whose validation loss rose above the best so far; >= 1.
    """

    epochs: int = 1000
    mu: float = 1e-3
    mu_dec: float = 0.1
    mu_inc: float = 10.0
    mu_max: float = 1e10
    min_grad: float = 1e-7
    goal: float = 0.0
    max_fail: int = 6

    def __post_init__(self) -> None:
        _validate_settings(self)


# ----------------------------------------------------------------------------- problems


@runtime_checkable
class LeastSquaresProblem(Protocol):
    """A batch of ``B`` independent nonlinear least-squares problems in ``P`` parameters.

    Row ``b`` of every array belongs to problem ``b`` alone: changing ``w[b]`` must not
    change any other row of the outputs.

    Optional: a problem that sets ``supports_rows = True`` accepts a keyword ``rows``
    (int array) in ``loss`` and ``normal_equations``, evaluates only those rows and
    returns them compactly, in that order. The solver uses it to skip problems that have
    already accepted their step or have stopped.
    """

    n_problems: int
    n_params: int

    def loss(self, w: FloatArray) -> FloatArray:
        """Mean squared residual per problem, shape (B,), for ``w`` of shape (B, P)."""
        ...

    def normal_equations(self, w: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(JtJ (B, P, P), Jte (B, P), loss (B,))`` at ``w`` (B, P).

        ``JtJ`` and ``Jte`` are sums over the samples (not divided by ``N``), with
        ``e = model - target`` and ``J = de/dw``.
        """
        ...


def _mse(e: FloatArray) -> FloatArray:
    # Shared by loss() and normal_equations() so that the accept test compares like with like.
    return np.einsum("bn,bn->b", e, e) / e.shape[1]


class DenseProblem:
    """A :class:`LeastSquaresProblem` from a residual function and a dense Jacobian.

    Parameters
    ----------
    residual_fn : callable
        ``residual_fn(w (B, P)) -> e (B, N)``, the residual ``model - target``.
    jacobian_fn : callable or None
        ``jacobian_fn(w (B, P)) -> J (B, N, P)``, ``J[b, i, j] = de[b, i] / dw[b, j]``.
        None selects forward differences (MINPACK's choice): parameter ``j`` of every
        problem is stepped by ``h = sqrt(eps) * max(1, |w_j|)`` at once, so one epoch costs
        ``P`` extra residual evaluations and the Jacobian has about 8 correct digits.
    n_problems, n_params : int or None, keyword-only
        Sizes ``B`` and ``P``; None means "whatever ``w0`` has", checked on every call.

    Notes
    -----
    ``JtJ`` is formed with one stacked ``np.matmul(J^T, J)``, which measured faster than
    ``einsum(..., optimize=True)``, per-problem ``J.T @ J`` (SYRK) and per-problem DSYRK
    for B=6, N=998, P=131.
    """

    def __init__(
        self,
        residual_fn: Callable[[FloatArray], FloatArray],
        jacobian_fn: Callable[[FloatArray], FloatArray] | None = None,
        *,
        n_problems: int | None = None,
        n_params: int | None = None,
    ) -> None:
        if not callable(residual_fn):
            raise SettingsError("DenseProblem: residual_fn must be callable w (B, P) -> e (B, N)")
        if jacobian_fn is not None and not callable(jacobian_fn):
            raise SettingsError(
                "DenseProblem: jacobian_fn must be callable w (B, P) -> J (B, N, P), or None "
                "for forward differences"
            )
        self.residual_fn = residual_fn
        self.jacobian_fn = jacobian_fn
        self.n_problems = n_problems
        self.n_params = n_params

    def _check_w(self, w: FloatArray) -> FloatArray:
        w = np.asarray(w, dtype=np.float64)
        if w.ndim != 2:
            raise SettingsError(f"DenseProblem: w must have shape (B, P), got shape {w.shape}")
        B, P = w.shape
        if (self.n_problems is not None and B != self.n_problems) or (
            self.n_params is not None and P != self.n_params
        ):
            raise SettingsError(
                f"DenseProblem: w has shape {w.shape}, expected "
                f"({self.n_problems}, {self.n_params})"
            )
        return w

    def residual(self, w: FloatArray) -> FloatArray:
        """Residual ``e`` (B, N) at ``w`` (B, P), shape-checked."""
        w = self._check_w(w)
        e = np.asarray(self.residual_fn(w), dtype=np.float64)
        if e.ndim != 2 or e.shape[0] != w.shape[0] or e.shape[1] < 1:
            raise SettingsError(
                f"DenseProblem: residual_fn returned shape {e.shape}; it must return "
                f"(B, N) = ({w.shape[0]}, N) with N >= 1 for w of shape {w.shape}"
            )
        return e

    def jacobian(self, w: FloatArray, e: FloatArray | None = None) -> FloatArray:
        """Jacobian ``J`` (B, N, P) at ``w``; ``e`` (the residual at ``w``) saves a call
        when differencing."""
        w = self._check_w(w)
        if e is None:
            e = self.residual(w)
        B, P = w.shape
        if self.jacobian_fn is None:
            return self._forward_differences(w, e)
        J = np.asarray(self.jacobian_fn(w), dtype=np.float64)
        if J.shape != (B, e.shape[1], P):
            raise SettingsError(
                f"DenseProblem: jacobian_fn returned shape {J.shape}; it must return "
                f"(B, N, P) = {(B, e.shape[1], P)}"
            )
        return J

    def _forward_differences(self, w: FloatArray, e: FloatArray) -> FloatArray:
        B, P = w.shape
        J = np.empty((B, e.shape[1], P))
        h = np.sqrt(np.finfo(np.float64).eps) * np.maximum(1.0, np.abs(w))
        for j in range(P):  # a loop over parameters, every problem stepped at once
            wp = w.copy()
            wp[:, j] += h[:, j]
            step = wp[:, j] - w[:, j]  # the step actually representable in floating point
            J[:, :, j] = (self.residual(wp) - e) / step[:, None]
        return J

    def loss(self, w: FloatArray) -> FloatArray:
        """Mean squared residual (B,) at ``w`` (B, P)."""
        return _mse(self.residual(w))

    def normal_equations(self, w: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(JtJ (B, P, P), Jte (B, P), loss (B,))`` at ``w`` (B, P); sums over samples."""
        e = self.residual(w)
        J = self.jacobian(w, e)
        Jt = J.transpose(0, 2, 1)
        JtJ = np.matmul(Jt, J)
        Jte = np.matmul(Jt, e[:, :, None])[:, :, 0]
        return JtJ, Jte, _mse(e)


# ----------------------------------------------------------------------------- result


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
    stop_reason : tuple of str, length B
        One of 'goal', 'mu_max', 'min_grad', 'epochs', 'max_fail' per problem.
    loss_history : ndarray, shape (B, epochs + 1)
        Training loss after 0, 1, ... epochs; NaN after the problem stopped.
    val_history : ndarray, shape (B, epochs + 1), or None
        Validation loss likewise; None without validation.
    mu : ndarray, shape (B,)
        Damping of each problem when it stopped.
    """

    w: FloatArray
    loss: FloatArray
    n_epochs: NDArray[np.int64]
    stop_reason: tuple[str, ...]
    loss_history: FloatArray
    val_history: FloatArray | None
    mu: FloatArray


# ----------------------------------------------------------------------------- solver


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

    Batching: in each damping trial the problems still searching solve together (one
    stacked Cholesky); problems that have accepted their step, or have stopped, are left
    alone. The loss, normal equations and validation are evaluated for all ``B`` rows in
    one call, at unchanged weights for the others, and those rows are discarded: a problem
    once stopped never changes again, and a batch gives each problem the result it gets
    alone.

    Parameters
    ----------
    problem : LeastSquaresProblem
        The ``B`` problems, e.g. a :class:`DenseProblem`.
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
        go on to run another epoch. The last call has ``active`` all False. Suited to
        driving a progress bar.

    Returns
    -------
    LMResult

    Raises
    ------
    ValueError
        If ``w0`` is not a finite (B, P) array matching the problem, if the problem
        returns arrays of the wrong shape, or if the initial loss or normal equations are
        not finite.
    """
    if not isinstance(settings, LMSettings):
        raise SettingsError(f"settings must be an LMSettings, got {type(settings).__name__}")
    w = np.array(w0, dtype=np.float64, copy=True)
    if w.ndim != 2 or w.shape[0] < 1 or w.shape[1] < 1:
        raise SettingsError(
            f"w0 must have shape (B, P) with B, P >= 1, got shape {w.shape}; "
            "for a single problem pass w0[None, :]"
        )
    B, P = w.shape
    nb, npar = getattr(problem, "n_problems", None), getattr(problem, "n_params", None)
    if (nb is not None and nb != B) or (npar is not None and npar != P):
        raise SettingsError(
            f"w0 has shape {w.shape} but the problem has n_problems={nb}, n_params={npar}"
        )
    if not np.all(np.isfinite(w)):
        bad_rows = np.flatnonzero(~np.isfinite(w).all(axis=1)).tolist()
        raise SettingsError(f"w0 has non-finite entries in problems {bad_rows}")
    if validation is not None and not callable(validation):
        raise SettingsError("validation must be callable w (B, P) -> (B,) or None")
    if callback is not None and not callable(callback):
        raise SettingsError("callback must be callable (epoch, loss, active) or None")

    s = settings
    E = s.epochs

    row_selection = bool(getattr(problem, "supports_rows", False))

    def normal_equations(
        w: FloatArray, rows: np.ndarray | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """At ``w``, for ``rows`` (default all): compact arrays of len(rows)."""
        if rows is not None and row_selection:
            out = problem.normal_equations(_readonly(w), rows=rows)
        else:
            out = problem.normal_equations(_readonly(w))
        JtJ, Jte, loss = (np.asarray(a, dtype=np.float64) for a in out)
        K = B if rows is None or not row_selection else len(rows)
        _check_outputs(
            "problem.normal_equations",
            {"JtJ": (JtJ, (K, P, P)), "Jte": (Jte, (K, P)), "loss": (loss, (K,))},
        )
        if rows is not None and not row_selection:
            return JtJ[rows], Jte[rows], loss[rows]
        return JtJ, Jte, loss

    def loss_at(w: FloatArray, rows: np.ndarray | None = None) -> FloatArray:
        """Loss at ``w`` for ``rows`` (default all), compact."""
        if rows is not None and row_selection:
            loss = np.asarray(problem.loss(_readonly(w), rows=rows), dtype=np.float64)
            _check_outputs("problem.loss", {"loss": (loss, (len(rows),))})
            return loss
        loss = np.asarray(problem.loss(_readonly(w)), dtype=np.float64)
        _check_outputs("problem.loss", {"loss": (loss, (B,))})
        return loss if rows is None else loss[rows]

    def val_at(w: FloatArray) -> FloatArray:
        assert validation is not None
        v = np.asarray(validation(_readonly(w)), dtype=np.float64)
        _check_outputs("validation", {"validation loss": (v, (B,))})
        return v

    # the solver's own copies, updated row by row: never written into the problem's arrays,
    # which may be read-only or buffers it reuses
    JtJ, Jte, loss = (np.array(a, dtype=np.float64) for a in normal_equations(w))
    bad = ~(np.isfinite(loss) & np.isfinite(Jte).all(1) & np.isfinite(JtJ).all((1, 2)))
    if bad.any():
        raise SettingsError(
            f"the loss or normal equations at w0 are not finite for problems "
            f"{np.flatnonzero(bad).tolist()}; check w0, the targets and the model"
        )

    mu = np.full(B, float(s.mu))
    active = np.ones(B, dtype=bool)
    n_epochs = np.zeros(B, dtype=np.int64)
    reasons = [""] * B
    loss_history = np.full((B, E + 1), np.nan)
    loss_history[:, 0] = loss

    val_history: FloatArray | None = None
    if validation is not None:
        vloss = val_at(w)
        val_history = np.full((B, E + 1), np.nan)
        val_history[:, 0] = vloss
        best_val = vloss.copy()
        best_w = w.copy()
        best_loss = loss.copy()
        n_fail = np.zeros(B, dtype=np.int64)

    for epoch in range(E + 1):
        grad_norm = np.sqrt(np.add.reduce(Jte * Jte, axis=1))  # np.linalg.norm's sum, fewer calls
        tests = [
            ("goal", loss <= s.goal),
            ("mu_max", mu > s.mu_max),
            ("min_grad", grad_norm < s.min_grad),
            ("epochs", epoch == E),
        ]
        if validation is not None:
            tests.append(("max_fail", n_fail >= s.max_fail))
        for reason, holds in tests:
            stopping = active & holds
            if stopping.any():
                for b in np.flatnonzero(stopping):
                    reasons[b] = reason
                active &= ~stopping
        if callback is not None:
            callback(epoch, loss.copy(), active.copy())
        if not active.any():
            break

        # Damping search: all problems still searching take a trial together.
        searching = active.copy()
        accepted = np.zeros(B, dtype=bool)
        while searching.any():
            idx = np.flatnonzero(searching)
            dw, ok = _damped_steps(JtJ, Jte, mu[idx], idx)
            better = np.zeros(idx.size, dtype=bool)
            if ok.any():
                trial_w = w.copy()
                trial_w[idx[ok]] += dw[ok]
                # Only the searching rows are evaluated (or used, for problems that
                # cannot select rows).
                trial_loss = loss_at(trial_w, idx)
                better = ok & (trial_loss < loss[idx])
                acc = idx[better]
                w[acc] = trial_w[acc]
                accepted[acc] = True
                mu[acc] = np.maximum(mu[acc] * s.mu_dec, MU_FLOOR)
            rej = idx[~better]
            mu[rej] *= s.mu_inc
            searching[idx[better]] = False
            searching[rej[mu[rej] > s.mu_max]] = False

        if accepted.any():
            # Only the problems whose w moved take new values.
            moved = np.flatnonzero(accepted)
            JtJ[moved], Jte[moved], loss[moved] = normal_equations(w, moved)

        n_epochs[active] += 1
        loss_history[active, epoch + 1] = loss[active]

        if validation is not None:
            assert val_history is not None
            vloss = val_at(w)
            val_history[active, epoch + 1] = vloss[active]
            improved = active & (vloss < best_val)
            worse = active & (vloss > best_val)
            best_val[improved] = vloss[improved]
            best_w[improved] = w[improved]
            best_loss[improved] = loss[improved]
            n_fail[improved] = 0
            n_fail[worse] += 1

    if validation is not None:
        w_out, loss_out = best_w, best_loss
    else:
        w_out, loss_out = w, loss.copy()
    return LMResult(
        w=w_out,
        loss=loss_out,
        n_epochs=n_epochs,
        stop_reason=tuple(reasons),
        loss_history=loss_history,
        val_history=val_history,
        mu=mu,
    )
