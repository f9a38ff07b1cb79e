"""The problems Levenberg–Marquardt solves: the protocol, and a dense reference problem."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..errors import SettingsError

__all__ = ["DenseProblem", "FloatArray", "LeastSquaresProblem", "mse"]

FloatArray = NDArray[np.float64]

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


def mse(e: FloatArray) -> FloatArray:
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
        return mse(self.residual(w))

    def normal_equations(self, w: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(JtJ (B, P, P), Jte (B, P), loss (B,))`` at ``w`` (B, P); sums over samples."""
        e = self.residual(w)
        J = self.jacobian(w, e)
        Jt = J.transpose(0, 2, 1)
        JtJ = np.matmul(Jt, J)
        Jte = np.matmul(Jt, e[:, :, None])[:, :, 0]
        return JtJ, Jte, mse(e)
