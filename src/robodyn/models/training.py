"""Training orchestration: Levenberg–Marquardt on every joint's network, shares in parallel.

Each joint's problem is independent, and its result does not depend on which share it is
solved in: the answer is the same, bit for bit, for any number of worker processes.
"""

from __future__ import annotations

import numpy as np

from ..lm import LMResult, LMSettings, levenberg_marquardt
from ..parallel import ProgressBoard, effective_n_jobs, parallel_map, single_threaded_blas, split_rows
from ..progress import progress_bar
from ._kernels import one_layer_jacobian
from .problem import NetworkProblem

__all__ = ["JointProgress", "fit_with_progress", "train_problems"]


def fit_with_progress(problem, w0: np.ndarray, settings: LMSettings, validation=None, *, desc: str,
                      progress: bool | None = None) -> LMResult:
    """Levenberg–Marquardt on ``problem`` in this process, BLAS on one thread, with a bar over
    its epochs (``progress``: None, only on a terminal). One BLAS thread: the matrices are small
    enough that threads buy little, and on a shared machine an oversubscribed BLAS was measured
    10–1000× slower (P = 200–800)."""
    disable = None if progress is None else not progress
    with single_threaded_blas(), progress_bar(total=settings.epochs, desc=desc, unit="epoch",
                                              leave=False, disable=disable) as bar:
        def callback(epoch, loss, active):
            if epoch > bar.n:
                bar.update(epoch - bar.n)
        return levenberg_marquardt(problem, w0, settings, validation=validation, callback=callback)


def train_problems(problem: NetworkProblem, w0: np.ndarray, settings: LMSettings,
                   validation: NetworkProblem | None = None, progress=None,
                   n_jobs: int | None = None) -> LMResult:
    """Levenberg–Marquardt on every network of ``problem``, the joints split into shares
    solved on up to ``n_jobs`` processes (:func:`robodyn.parallel.parallel_map`), merged.

    Parameters
    ----------
    problem : NetworkProblem
        B networks' training problems.
    w0 : ndarray, shape (B, P)
    settings : LMSettings
    validation : NetworkProblem, optional
        The same networks on validation data (early stopping).
    progress : callable, optional
        ``progress(epochs (B,) int array)`` with each joint's epochs done so far, called
        from time to time in the calling process.
    n_jobs : int, optional
        Processes (scikit-learn's convention; None: this process only).
    """
    shares = split_rows(problem.n_problems, effective_n_jobs(n_jobs))
    if len(problem.network.hidden) == 1:
        one_layer_jacobian()  # compiled, or loaded from numba's cache, before the work starts
    with ProgressBoard(problem.n_problems) as board:
        inline = len(shares) == 1

        def solve(rows: slice) -> LMResult:
            sub = problem.subset(rows)
            sub_val = validation.subset(rows, keep_forward=False).loss if validation is not None else None
            done = np.zeros(sub.n_problems, dtype=np.int64)

            def callback(epoch, loss, active):
                done[active] = epoch + 1
                board.write(rows, done)
                if inline and progress is not None:
                    progress(board.read())

            with single_threaded_blas():
                return levenberg_marquardt(sub, w0[rows], settings, validation=sub_val, callback=callback)

        poll = (lambda _finished: progress(board.read())) if progress is not None else None
        parts = parallel_map(solve, shares, n_jobs=len(shares), poll=None if inline else poll)
    return merge_results(parts)


def merge_results(parts: list[LMResult]) -> LMResult:
    """One LMResult from the results of consecutive shares of problems."""
    if len(parts) == 1:
        return parts[0]
    width = max(p.loss_history.shape[1] for p in parts)

    def padded(a: np.ndarray) -> np.ndarray:
        out = np.full((a.shape[0], width), np.nan)
        out[:, : a.shape[1]] = a
        return out

    val = None if parts[0].val_history is None else np.vstack([padded(p.val_history) for p in parts])
    return LMResult(
        w=np.vstack([p.w for p in parts]),
        loss=np.concatenate([p.loss for p in parts]),
        n_epochs=np.concatenate([p.n_epochs for p in parts]),
        stop_reason=tuple(r for p in parts for r in p.stop_reason),
        loss_history=np.vstack([padded(p.loss_history) for p in parts]),
        val_history=val,
        mu=np.concatenate([p.mu for p in parts]),
    )


class JointProgress:
    """One progress bar per joint during training (only on a terminal by default)."""

    def __init__(self, n: int, epochs: int, label: str, enabled: bool | None):
        self.n, self.epochs, self.label, self.enabled = n, epochs, label, enabled
        self.bars: list = []

    def __enter__(self):
        disable = None if self.enabled is None else not self.enabled
        self.bars = [progress_bar(total=self.epochs, desc=f"{self.label} joint {i + 1}", position=i,
                                  unit="epoch", leave=False, disable=disable) for i in range(self.n)]
        return self

    def update(self, epochs: np.ndarray) -> None:
        """Move each joint's bar to its epochs done."""
        for bar, done in zip(self.bars, epochs):
            if done > bar.n:
                bar.update(int(done) - bar.n)

    def __exit__(self, *exc):
        for bar in reversed(self.bars):  # bottom first, so the cursor ends where it began
            bar.close()
        return False
