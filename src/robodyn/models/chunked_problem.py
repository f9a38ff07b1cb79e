"""One network's least-squares training problem, evaluated chunk by chunk, for robodyn's LM.

Units: those of the residuals (scaled, dimensionless).

:class:`ChunkedProblem` holds what :class:`~.physical_networks.CoupledProblem` and
:class:`~.residual.ResidualProblem` share: the rows in chunks of ``chunk_size`` (memory
bound: one chunk's Jacobian at a time), the loss (mean squared residual plus the ridge
penalty) and the Gauss–Newton normal equations ``JᵀJ + ρI``, ``Jᵀe + ρw`` over the decayed
weights. A subclass gives :meth:`~ChunkedProblem.residuals`, :meth:`~ChunkedProblem._penalty`
and the indices of its decayed weights; ``n_problems`` is 1 (B = 1 for the batched LM).

``gram_dtype`` is the precision of the products JᵀJ (float64 by default). With float32 the
product runs at twice the rate and half the memory traffic, while Jᵀe, the loss and every
sum over chunks stay float64: the LM's step is then the Gauss–Newton step of a normal
matrix accurate to ~1e-6 of its norm (the Gauss–Newton matrix is itself an approximation
of the Hessian), and each step is still accepted or rejected on the float64 loss. A chunk
whose float32 product is not finite (entries beyond float32's range) is formed in float64.

:func:`by_chunks` is the models' chunked evaluation of a continuous interface (M(q) and
the like over many states).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import interrupt

__all__ = ["ChunkedProblem", "by_chunks"]


def by_chunks(compute: Callable[[slice], np.ndarray], count: int, chunk_size: int) -> np.ndarray:
    """``compute(slice)`` over consecutive slices of ``chunk_size`` of ``count`` samples,
    concatenated: memory stays bounded for long recordings (the (N, n, n) matrices are never
    all held); a stop request is honoured between chunks."""
    step = max(1, int(chunk_size))
    if count <= step:
        return compute(slice(0, count))
    parts = []
    for start in range(0, count, step):
        interrupt.check()  # a long prediction stops between chunks on a stop request
        parts.append(compute(slice(start, min(start + step, count))))
    return np.concatenate(parts)


class ChunkedProblem:
    """Loss and normal equations of one problem whose residuals come chunk by chunk.

    Subclasses set ``n_params``, ``parts`` (:meth:`_chunk_rows`), ``count`` (the residuals'
    number), ``ridge`` (ρ per decayed weight, in sums of squares) and ``decayed`` (the
    decayed weights' indices), and give :meth:`residuals` and :meth:`_penalty`.
    """

    n_problems = 1
    #: precision of the products JᵀJ (see the module); Jᵀe and the sums are always float64
    gram_dtype: type = np.float64

    @staticmethod
    def _chunk_rows(rows: int, chunk_size: int) -> list[slice]:
        step = max(1, int(chunk_size))
        return [slice(s, min(s + step, rows)) for s in range(0, rows, step)]

    def residuals(self, w: np.ndarray, part: slice, jacobian: bool):
        """Residuals (k, m) of the rows ``part`` and, with ``jacobian``, J (k, m, P)."""
        raise NotImplementedError

    def _penalty(self, w: np.ndarray) -> float:
        raise NotImplementedError

    def loss(self, w: np.ndarray) -> np.ndarray:
        sse = 0.0
        with np.errstate(all="ignore"):
            for part in self.parts:
                e, _ = self.residuals(w[0], part, False)
                sse += float(np.sum(e * e))
        sse += self._penalty(w[0])
        return np.array([sse / self.count if np.isfinite(sse) else np.inf])

    def normal_equations(self, w: np.ndarray):
        P = self.n_params
        jtj, jte, sse = np.zeros((P, P)), np.zeros(P), 0.0
        for part in self.parts:
            e, J = self.residuals(w[0], part, True)
            J2 = J.reshape(-1, P)
            jtj += self._gram(J2)
            jte += J2.T @ e.ravel()
            sse += float(np.sum(e * e))
            del J, J2
        if self.ridge:
            index = self.decayed
            jtj[index, index] += self.ridge
            jte[index] += self.ridge * w[0, index]
            sse += self._penalty(w[0])
        return jtj[None], jte[None], np.array([sse / self.count])

    def _gram(self, J: np.ndarray) -> np.ndarray:
        """JᵀJ (P, P) of one chunk's J (rows, P), in ``gram_dtype`` where it is finite."""
        if self.gram_dtype is not np.float64:
            low = J.astype(self.gram_dtype)
            with np.errstate(over="ignore", invalid="ignore"):
                gram = low.T @ low  # BLAS syrk: the product of an array with its own transpose
            if np.isfinite(gram).all():
                return gram
        return J.T @ J
