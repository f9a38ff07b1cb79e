"""The paper's two neural robot models as estimators: NIIM and IIM.

Units: q in rad, γ in rad/s², τ in N·m, Tp in s. M in kg·m² (N·m·s²/rad), M⁻¹ its inverse.

- NIIM (not inverted inertia matrix), eqs. (2)–(7): for joint i,
  ``τ_i(k) = Σ_j m_ij(q(k)) γ_j(k) + h_i(q(k), q(k−1))``; prediction by solving
  ``M_NN γ = τ − H_NN`` and ``q_NN(k+1) = Tp² γ + 2q(k) − q(k−1)``.
- IIM (inverted inertia matrix), eqs. (8)–(13): for joint i,
  ``γ_i(k) = Σ_j m̄_ij(q(k)) τ_j(k) + p_i(q(k), q(k−1))``; prediction
  ``q_NN(k+1) = Tp² γ_NN(k) + 2q(k) − q(k−1)``.

One network per joint, trained on its own loss (6) or (12) by Levenberg–Marquardt; all
joints are trained together as one batch of independent problems.

Scaling. Training runs on scaled signals: q mapped per joint to [−1, 1] (min/max over the
training data), the multiplied input u divided per column by its largest magnitude (no
offset: an offset would break the product structure), and the target mapped per joint to
[−1, 1]. A network on scaled signals is exactly a network of the same structure on SI
signals (:meth:`StructuredNetwork.fold_scaling`); the fitted model keeps the SI weights.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import time
import warnings

import numpy as np

from ..data import Dataset
from ..lm import LMResult, LMSettings, levenberg_marquardt
from ..parallel import fork_map, single_threaded_blas, split_rows
from ._kernels import one_layer_jacobian
from .network import ForwardState, StructuredNetwork

__all__ = ["NIIM", "IIM", "StructuredModel", "SingularInertiaWarning", "TP_RTOL"]

#: Relative tolerance when a dataset's Tp is compared with a model's.
TP_RTOL = 1e-6
#: Above this condition number an identified M_NN is treated as singular in prediction.
SINGULAR_CONDITION = 1e12


class SingularInertiaWarning(RuntimeWarning):
    """An identified inertia matrix was (numerically) singular at some samples."""


def _range_scaling(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offset and half-range per column mapping values to [−1, 1]; constant columns get 1."""
    lo, hi = values.min(axis=0), values.max(axis=0)
    offset = (hi + lo) / 2.0
    scale = (hi - lo) / 2.0
    scale = np.where(scale > 1e-12 * np.maximum(1.0, np.abs(offset)), scale, 1.0)
    return offset, scale


def _magnitude_scaling(values: np.ndarray) -> np.ndarray:
    peak = np.abs(values).max(axis=0)
    return np.where(peak > 0, peak, 1.0)


class _NetworkProblem:
    """The n per-joint least-squares problems, for :func:`robodyn.lm.levenberg_marquardt`.

    Residual e = y_network − y_target on scaled signals. JᵀJ and Jᵀe are accumulated over
    chunks of samples, so memory stays bounded for long recordings.

    When the samples fit in one chunk, :meth:`loss` keeps each network's forward pass, and
    :meth:`normal_equations` at the same weights reuses it instead of evaluating the
    network again (LM forms the normal equations exactly where a trial was accepted).
    """

    #: loss and normal_equations accept ``rows`` (see robodyn.lm.LeastSquaresProblem)
    supports_rows = True

    def __init__(self, network: StructuredNetwork, x, z, u, target, chunk_size: int,
                 keep_forward: bool = True):
        self.network = network
        self.keep_forward = keep_forward  # off for problems whose normal equations are never asked
        self.x, self.z, self.u, self.target = x, z, u, target  # target (B, N)
        self.n_problems = network.n_out
        self.n_params = network.n_params
        self.chunk_size = max(1, int(chunk_size))
        self.n_samples = x.shape[0]
        chunks = [slice(start, min(start + self.chunk_size, self.n_samples))
                  for start in range(0, self.n_samples, self.chunk_size)]
        # inputs laid out for the kernels once, not at every call
        self._chunks = [(chunk, network.inputs(x[chunk], z[chunk], u[chunk])) for chunk in chunks]
        # row -> (its weights' bytes, the ForwardState holding it, its position there, its sum of
        # squared residuals); one chunk only
        self._forward_cache: dict[int, tuple[bytes, ForwardState, int, float]] = {}

    def subset(self, rows: slice, keep_forward: bool | None = None) -> "_NetworkProblem":
        """The same problem restricted to the networks ``rows`` (a contiguous slice)."""
        count = len(range(*rows.indices(self.n_problems)))
        network = StructuredNetwork(count, self.network.n_u, self.network.n_x, self.network.n_z,
                                    self.network.hidden, self.network.activation.name)
        return _NetworkProblem(network, self.x, self.z, self.u, self.target[rows], self.chunk_size,
                               self.keep_forward if keep_forward is None else keep_forward)

    def _rows(self, rows) -> np.ndarray:
        return np.arange(self.n_problems) if rows is None else np.asarray(rows, dtype=np.intp)

    def loss(self, w: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        rows = self._rows(rows)
        sse = np.zeros(rows.size)
        for chunk, inputs in self._chunks:
            state = self.network.evaluate(w, inputs, rows)
            e = state.y - self.target[rows, chunk]
            e *= e
            sse += e.sum(axis=1)
        if self.keep_forward and len(self._chunks) == 1:
            # at most one state per row stays alive (the activations of the rows evaluated with it)
            for position, (row, row_sse) in enumerate(zip(rows.tolist(), sse.tolist())):
                self._forward_cache[row] = (w[row].tobytes(), state, position, row_sse)
        return sse / self.n_samples

    def _cached_forward(self, w: np.ndarray, rows: np.ndarray) -> tuple[ForwardState, np.ndarray] | None:
        """The forward state of ``rows`` at ``w`` and their sums of squared residuals (b,),
        from earlier :meth:`loss` calls; None unless every row was evaluated there at exactly
        these weights."""
        rows_listed = rows.tolist()
        if not rows_listed:
            return None
        entries = [self._forward_cache.get(row) for row in rows_listed]
        # bit for bit the same weights (their bytes): the state is what evaluate gives there
        if any(e is None or e[0] != w[row].tobytes() for e, row in zip(entries, rows_listed)):
            return None
        sse = np.array([e[3] for e in entries])
        states = {id(e[1]): e[1] for e in entries}
        if len(states) == 1:  # all accepted in the same trial
            state, positions = entries[0][1], [e[2] for e in entries]
            if positions == list(range(len(state.rows))):
                return state, sse  # evaluated for exactly these rows, in this order: as it is
            return state.select(np.array(positions)), sse
        parts = [e[1].select(np.array([e[2]])) for e in entries]
        return ForwardState(rows, np.concatenate([p.y for p in parts]),
                            [np.concatenate(layer) for layer in zip(*(p.f_acts for p in parts))],
                            [np.concatenate(layer) for layer in zip(*(p.g_acts for p in parts))]), sse

    def normal_equations(self, w: np.ndarray, rows: np.ndarray | None = None):
        rows = self._rows(rows)
        P = self.n_params
        jtj = jte = None
        sse = np.zeros(rows.size)
        for chunk, inputs in self._chunks:
            cached = self._cached_forward(w, rows) if len(self._chunks) == 1 else None
            state = self.network.evaluate(w, inputs, rows) if cached is None else cached[0]
            augmented = self.network.jacobian(w, inputs, state, spare_rows=1)  # (b, P + 1, N)
            e = augmented[:, P]
            np.subtract(state.y, self.target[rows, chunk], out=e)  # the residual, in the spare row
            # One product [J e]·[J e]ᵀ gives JᵀJ and Jᵀe; NumPy hands a product of an array with
            # its own transpose to BLAS syrk, which computes one triangle.
            gram = np.matmul(augmented, augmented.transpose(0, 2, 1))
            if jtj is None:  # the first (often the only) chunk: views, no copies
                jtj, jte = gram[:, :P, :P], gram[:, :P, P]
            else:
                jtj += gram[:, :P, :P]
                jte += gram[:, :P, P]
            if cached is None:
                # the loss summed exactly as loss() sums it, so the accept test compares like with like
                sse += np.sum(e * e, axis=1)
            else:
                sse = cached[1]  # loss() summed it at these weights: the value LM compared
            del state, cached, augmented, gram, e  # keep at most one chunk's Jacobian alive
        return jtj, jte, sse / self.n_samples


def train_problems(problem: _NetworkProblem, w0: np.ndarray, settings: LMSettings,
                   validation: _NetworkProblem | None = None, progress=None) -> LMResult:
    """Levenberg–Marquardt on every network of ``problem``, the joints split into groups
    solved in parallel processes (:func:`robodyn.parallel.fork_map`), then merged.

    Each joint's problem is independent, and its result does not depend on which group it
    is solved in: the answer is the same for any number of workers.

    Parameters
    ----------
    problem : _NetworkProblem
        B networks' training problems.
    w0 : ndarray, shape (B, P)
    settings : LMSettings
    validation : _NetworkProblem, optional
        The same networks on validation data (early stopping).
    progress : callable, optional
        ``progress(epochs (B,) int array)`` with each joint's epochs done so far, called
        from time to time in the calling process.
    """
    groups = split_rows(problem.n_problems)
    # Epochs done per joint, in memory that forked workers share with this process.
    done = np.frombuffer(multiprocessing.get_context().RawArray("q", problem.n_problems), dtype=np.int64)
    caller = os.getpid()

    def solve(rows: slice) -> LMResult:
        sub = problem.subset(rows)
        sub_val = validation.subset(rows, keep_forward=False).loss if validation is not None else None

        def callback(epoch, loss, active):
            done[rows][active] = epoch + 1
            if progress is not None and os.getpid() == caller:  # solved inline: report now
                progress(done)

        with single_threaded_blas():
            return levenberg_marquardt(sub, w0[rows], settings, validation=sub_val, callback=callback)

    def poll(_finished: int) -> None:
        if progress is not None:
            progress(done)

    if len(problem.network.hidden) == 1:
        one_layer_jacobian()  # compiled or loaded from numba's cache here, once, not in every worker
    parts = fork_map(solve, groups, poll=poll)
    return _merge_results(parts)


def _merge_results(parts: list[LMResult]) -> LMResult:
    if len(parts) == 1:
        return parts[0]
    val = None if parts[0].val_history is None else np.vstack([p.val_history for p in parts])
    return LMResult(
        w=np.vstack([p.w for p in parts]),
        loss=np.concatenate([p.loss for p in parts]),
        n_epochs=np.concatenate([p.n_epochs for p in parts]),
        stop_reason=tuple(r for p in parts for r in p.stop_reason),
        loss_history=np.vstack([p.loss_history for p in parts]),
        val_history=val,
        mu=np.concatenate([p.mu for p in parts]),
    )


class StructuredModel:
    """Common machinery of NIIM and IIM. Use :class:`NIIM` or :class:`IIM`.

    Parameters
    ----------
    hidden : tuple of int
        Hidden-layer widths of every sub-network (paper: one layer of 2 neurons).
    activation : {"bipolar", "tanh"}
        Hidden activation (paper: bipolar sigmoid, eq. 15).
    epochs : int
        Levenberg–Marquardt epoch limit (paper: 1000).
    seed : int
        Seed of the Nguyen–Widrow initialisation.
    lm : LMSettings, optional
        Other Levenberg–Marquardt settings (MATLAB trainlm defaults); its ``epochs`` is
        replaced by ``epochs`` above.
    scaling : bool
        Train on scaled signals (see the module docstring). Default True.
    chunk_size : int
        Samples per chunk when JᵀJ is accumulated (memory bound for long data).
    progress : bool, optional
        Progress bars per joint while training; default only on a terminal.
    """

    kind: str = ""
    target_name: str = ""
    target_unit: str = ""

    def __init__(self, *, hidden: tuple[int, ...] = (2,), activation: str = "bipolar",
                 epochs: int = 1000, seed: int = 0, lm: LMSettings | None = None,
                 scaling: bool = True, chunk_size: int = 20000, progress: bool | None = None):
        self.hidden = hidden
        self.activation = activation
        self.epochs = epochs
        self.seed = seed
        self.lm = lm
        self.scaling = scaling
        self.chunk_size = chunk_size
        self.progress = progress

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(hidden={tuple(self.hidden)}, activation={self.activation!r}, "
                f"epochs={self.epochs}, seed={self.seed})")

    # -- the paper's signals ------------------------------------------------------------------
    @staticmethod
    def _signals(dataset: Dataset):
        """q(k), q(k−1), γ(k), τ(k) for k = 1 … N−2."""
        q = dataset.q
        return q[1:-1], q[:-2], dataset.gamma(), dataset.tau[1:-1]

    def _roles(self, gamma, tau):
        """(u, y): the multiplied input and the target. Subclasses define them."""
        raise NotImplementedError

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, dataset: Dataset, validation: Dataset | None = None) -> "StructuredModel":
        """Train one network per joint on ``dataset``.

        Parameters
        ----------
        dataset : Dataset
            Training data, N ≥ 3 samples.
        validation : Dataset, optional
            Enables early stopping after ``lm.max_fail`` epochs without improvement of the
            validation loss; the best-validation weights are kept.

        Returns
        -------
        self
        """
        if dataset.N < 3:
            raise ValueError("training needs at least 3 samples")
        if validation is not None:
            try:
                self._check_compatible(validation, n=dataset.n, Tp=dataset.Tp)
            except ValueError as exc:
                raise ValueError(f"validation data do not match the training data: {exc}") from None
        settings = dataclasses.replace(self.lm or LMSettings(), epochs=int(self.epochs))
        n = dataset.n
        q_k, q_prev, gamma, tau = self._signals(dataset)
        u, y = self._roles(gamma, tau)

        if self.scaling:
            x_offset, x_scale = _range_scaling(np.vstack([q_k, q_prev]))
            u_scale = _magnitude_scaling(u)
            y_offset, y_scale = _range_scaling(y)
        else:
            x_offset, x_scale = np.zeros(n), np.ones(n)
            u_scale, y_offset, y_scale = np.ones(n), np.zeros(n), np.ones(n)
        scaling = dict(x_offset=x_offset, x_scale=x_scale,
                       z_offset=np.concatenate([x_offset, x_offset]),
                       z_scale=np.concatenate([x_scale, x_scale]),
                       u_scale=u_scale, y_offset=y_offset, y_scale=y_scale)

        def scaled(qk, qp, uu):
            xs = (qk - x_offset) / x_scale
            zs = np.hstack([xs, (qp - x_offset) / x_scale])
            return xs, zs, uu / u_scale

        network = StructuredNetwork(n, n, n, 2 * n, tuple(self.hidden), self.activation)
        xs, zs, us = scaled(q_k, q_prev, u)
        problem = _NetworkProblem(network, xs, zs, us, ((y - y_offset) / y_scale).T, self.chunk_size)

        vproblem = None
        if validation is not None:
            vq_k, vq_prev, vgamma, vtau = self._signals(validation)
            vu, vy = self._roles(vgamma, vtau)
            vproblem = _NetworkProblem(network, *scaled(vq_k, vq_prev, vu),
                                       ((vy - y_offset) / y_scale).T, self.chunk_size)

        w0 = network.initial_weights(np.random.default_rng(self.seed))
        started = time.perf_counter()
        with _JointProgress(n, settings.epochs, self.kind, self.progress) as progress:
            result = train_problems(problem, w0, settings, vproblem, progress=progress.update)
        elapsed = time.perf_counter() - started

        self.network_ = network
        self.weights_scaled_ = result.w
        self.weights_ = network.fold_scaling(result.w, **scaling)
        self.scaling_ = {k: np.asarray(v).tolist() for k, v in scaling.items()}
        self.n_ = n
        self.Tp_ = dataset.Tp
        self.n_iter_ = np.asarray(result.n_epochs)
        self.stop_reason_ = tuple(result.stop_reason)
        self.loss_ = np.asarray(result.loss)
        self.loss_history_ = np.asarray(result.loss_history)
        self.fit_time_ = elapsed
        self.training_data_meta_ = dict(dataset.meta)
        return self

    # -- identified quantities -----------------------------------------------------------------
    def _check_fitted(self) -> None:
        if not hasattr(self, "weights_"):
            raise ValueError(f"this {type(self).__name__} is not fitted yet: call fit(dataset) or load_model(path)")

    def _check_compatible(self, dataset: Dataset, *, n: int | None = None, Tp: float | None = None) -> None:
        n = self.n_ if n is None else n
        Tp = self.Tp_ if Tp is None else Tp
        if dataset.n != n:
            raise ValueError(f"the data have {dataset.n} joints but the model has {n}: use data of the same robot")
        if abs(dataset.Tp - Tp) > TP_RTOL * Tp:
            raise ValueError(
                f"the data's sampling time Tp = {dataset.Tp:g} s differs from the model's {Tp:g} s "
                f"(relative tolerance {TP_RTOL:g}): resample the data or train a model at this Tp"
            )

    def _components(self, q: np.ndarray, q_prev: np.ndarray):
        """F (N, n, n) and g (N, n) in SI units at q(k), q(k−1)."""
        self._check_fitted()
        q = np.atleast_2d(np.asarray(q, dtype=float))
        q_prev = np.atleast_2d(np.asarray(q_prev, dtype=float))
        if q.shape[1] != self.n_ or q_prev.shape != q.shape:
            raise ValueError(f"q and q_prev must have shape (N, {self.n_}), got {q.shape} and {q_prev.shape}")
        return self.network_.components(self.weights_, q, np.hstack([q, q_prev]))

    def _matrix(self, q: np.ndarray) -> np.ndarray:
        """The identified matrix field F(q) (N, n, n): M_NN for NIIM, M̄_NN for IIM."""
        q2 = np.atleast_2d(np.asarray(q, dtype=float))
        F, _ = self._components(q2, q2)
        return F if np.ndim(q) == 2 else F[0]

    def bias(self, q: np.ndarray, q_prev: np.ndarray) -> np.ndarray:
        """The identified vector field: H_NN(k) (N·m) for NIIM, P_NN(k) (rad/s²) for IIM.

        Parameters
        ----------
        q, q_prev : ndarray, shape (N, n) or (n,)
            q(k) and q(k−1), rad.
        """
        _, g = self._components(q, q_prev)
        return g if np.ndim(q) == 2 else g[0]

    def condition_number(self, q: np.ndarray) -> np.ndarray:
        """2-norm condition number of the identified matrix at each q, (N,)."""
        return np.linalg.cond(self._matrix(np.atleast_2d(q)))

    # -- prediction --------------------------------------------------------------------------------
    def predict_gamma(self, dataset: Dataset) -> np.ndarray:
        """γ_NN(k) for k = 1 … N−2, (N−2, n) rad/s²."""
        raise NotImplementedError

    def predict(self, dataset: Dataset) -> np.ndarray:
        """One-step predictions q_NN(k+1) for k = 1 … N−2, (N−2, n) rad (eqs. 7 and 13)."""
        self._check_fitted()
        self._check_compatible(dataset)
        q = dataset.q
        return dataset.Tp**2 * self.predict_gamma(dataset) + 2.0 * q[1:-1] - q[:-2]

    def predict_target(self, dataset: Dataset) -> np.ndarray:
        """The network's own output on ``dataset`` (what it was trained on), (N−2, n):
        τ_NN (N·m) for NIIM, γ_NN (rad/s²) for IIM."""
        self._check_fitted()
        self._check_compatible(dataset)
        q_k, q_prev, gamma, tau = self._signals(dataset)
        u, _ = self._roles(gamma, tau)
        F, g = self._components(q_k, q_prev)
        return np.einsum("kij,kj->ki", F, u) + g

    def true_target(self, dataset: Dataset) -> np.ndarray:
        """The measured counterpart of :meth:`predict_target`, (N−2, n)."""
        _, _, gamma, tau = self._signals(dataset)
        return self._roles(gamma, tau)[1]

    # -- files ------------------------------------------------------------------------------------
    def save(self, path) -> None:
        """Write the fitted model to ``path`` (.npz), atomically; see :func:`load_model`."""
        from .files import save_model

        save_model(self, path)

    def _summary(self) -> dict:
        return {
            "loss_scaled": self.loss_.tolist(),
            "n_epochs": self.n_iter_.tolist(),
            "stop_reason": list(self.stop_reason_),
            "fit_time_s": self.fit_time_,
            "seed": self.seed,
            "training_data": self.training_data_meta_,
        }


class NIIM(StructuredModel):
    """Neural robot model with not inverted inertia matrix (paper, eqs. 2–7).

    Learns ``τ_i = Σ_j m_ij(q(k)) γ_j(k) + h_i(q(k), q(k−1))`` per joint, which yields
    ``M_NN(q)`` (:meth:`inertia`) and ``H_NN`` (:meth:`bias`). Parameters: see
    :class:`StructuredModel`.

    Examples
    --------
    >>> model = NIIM(seed=0).fit(train)         # doctest: +SKIP
    >>> q_next = model.predict(test)            # doctest: +SKIP
    """

    kind = "NIIM"
    target_name = "tau"
    target_unit = "N·m"

    def _roles(self, gamma, tau):
        return gamma, tau

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """Identified M_NN(q), (N, n, n) for q (N, n) or (n, n) for q (n,)."""
        return self._matrix(q)

    def inverse_inertia(self, q: np.ndarray) -> np.ndarray:
        """M_NN(q)⁻¹ (pseudo-inverse where singular)."""
        return np.linalg.pinv(self._matrix(q))

    def predict_gamma(self, dataset: Dataset) -> np.ndarray:
        """γ_NN solving ``M_NN(k) γ = τ(k) − H_NN(k)`` per sample.

        Where ``M_NN`` is singular (condition number above 1e12) the minimum-norm
        least-squares solution is used and a :class:`SingularInertiaWarning` is issued.
        """
        q_k, q_prev, _, tau = self._signals(dataset)
        M, H = self._components(q_k, q_prev)
        rhs = tau - H
        cond = np.linalg.cond(M)
        singular = ~np.isfinite(cond) | (cond > SINGULAR_CONDITION)
        gamma = np.empty_like(rhs)
        regular = ~singular
        if regular.any():
            gamma[regular] = np.linalg.solve(M[regular], rhs[regular][..., None])[..., 0]
        if singular.any():
            warnings.warn(
                f"identified M_NN is singular (condition number > {SINGULAR_CONDITION:g}) at "
                f"{int(singular.sum())} of {len(cond)} samples; least-squares solutions used there",
                SingularInertiaWarning, stacklevel=3)
            gamma[singular] = np.einsum("kij,kj->ki", np.linalg.pinv(M[singular]), rhs[singular])
        return gamma


class IIM(StructuredModel):
    """Neural robot model with inverted inertia matrix (paper, eqs. 8–13).

    Learns ``γ_i = Σ_j m̄_ij(q(k)) τ_j(k) + p_i(q(k), q(k−1))`` per joint, which yields
    ``M̄_NN = M_NN⁻¹`` (:meth:`inverse_inertia`) and ``P_NN`` (:meth:`bias`).
    Parameters: see :class:`StructuredModel`.
    """

    kind = "IIM"
    target_name = "gamma"
    target_unit = "rad/s²"

    def _roles(self, gamma, tau):
        return tau, gamma

    def inverse_inertia(self, q: np.ndarray) -> np.ndarray:
        """Identified M̄_NN(q) = M_NN⁻¹, (N, n, n) for q (N, n)."""
        return self._matrix(q)

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """M̄_NN(q)⁻¹ (pseudo-inverse where singular)."""
        return np.linalg.pinv(self._matrix(q))

    def predict_gamma(self, dataset: Dataset) -> np.ndarray:
        q_k, q_prev, _, tau = self._signals(dataset)
        Mbar, P = self._components(q_k, q_prev)
        return np.einsum("kij,kj->ki", Mbar, tau) + P


MODEL_KINDS = {"NIIM": NIIM, "IIM": IIM}


class _JointProgress:
    """One progress bar per joint during training (only on a terminal by default)."""

    def __init__(self, n: int, epochs: int, label: str, enabled: bool | None):
        self.n, self.epochs, self.label, self.enabled = n, epochs, label, enabled
        self.bars: list = []

    def __enter__(self):
        from ..progress import progress_bar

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
