"""The least-squares problem of the paper's networks, built from a dataset in one place.

Units: q in rad, γ in rad/s², τ in N·m; the problem itself is on scaled, dimensionless
signals.

:func:`build_problem` is the one function that turns a dataset into what Levenberg–Marquardt
solves: the discrete signals (eqs. 2–4 and 8–10), the roles of γ and τ (multiplied input
or target, by model kind), the scaling, and the batched per-joint problem
:class:`NetworkProblem`. ``fit``, the benchmark and the LM reference test all call it.

Scaling. Training runs on scaled signals: q mapped per joint to [−1, 1] (min/max over the
training data), the multiplied input u divided per column by its largest magnitude (no
offset: an offset would break the product structure), and the target mapped per joint to
[−1, 1]. A network on scaled signals is exactly a network of the same structure on SI
signals (:meth:`StructuredNetwork.fold_scaling`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..data import Dataset
from ..signals.discretisation import DISCRETISATIONS, torque_input
from .network import ForwardState, StructuredNetwork

__all__ = ["DISCRETISATIONS", "NetworkProblem", "ProblemSetup", "Signals", "build_problem",
           "discrete_signals", "fit_scaling"]



@dataclass(frozen=True)
class Signals:
    """The discrete model's signals for k = 1 … N−2 (each (N−2, n)).

    q_k = q(k), q_prev = q(k−1), gamma = γ(k) (eq. 4), tau = the torque input of the
    discrete model (τ(k), or (τ(k−1) + τ(k))/2 with ``discretisation="zoh"``).
    """

    q_k: np.ndarray
    q_prev: np.ndarray
    gamma: np.ndarray
    tau: np.ndarray


def discrete_signals(dataset: Dataset, discretisation: str = "paper") -> Signals:
    """q(k), q(k−1), γ(k) and the torque input for k = 1 … N−2 (see :class:`Signals`).

    A dataset of several episodes (``meta["episodes"]``) gives each episode's rows,
    stacked: no γ(k) uses samples of two episodes.
    """
    parts = []
    for episode in dataset.episodes():
        q = episode.q
        parts.append((q[1:-1], q[:-2], episode.gamma(), torque_input(episode.tau, discretisation)))
    if len(parts) == 1:
        return Signals(*parts[0])
    return Signals(*(np.vstack(column) for column in zip(*parts)))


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


def fit_scaling(q_k: np.ndarray, q_prev: np.ndarray, u: np.ndarray, y: np.ndarray,
                enabled: bool = True) -> dict[str, np.ndarray]:
    """The scaling of the training signals (identity when ``enabled`` is False).

    Returns ``x_offset, x_scale`` (n,), ``z_offset, z_scale`` (2n,), ``u_scale`` (n,),
    ``y_offset, y_scale`` (n,): the keyword arguments of ``StructuredNetwork.fold_scaling``.
    """
    n = q_k.shape[1]
    if enabled:
        x_offset, x_scale = _range_scaling(np.vstack([q_k, q_prev]))
        u_scale = _magnitude_scaling(u)
        y_offset, y_scale = _range_scaling(y)
    else:
        x_offset, x_scale = np.zeros(n), np.ones(n)
        u_scale, y_offset, y_scale = np.ones(n), np.zeros(n), np.ones(n)
    return dict(x_offset=x_offset, x_scale=x_scale,
                z_offset=np.concatenate([x_offset, x_offset]), z_scale=np.concatenate([x_scale, x_scale]),
                u_scale=u_scale, y_offset=y_offset, y_scale=y_scale)


@dataclass(frozen=True)
class ProblemSetup:
    """What :func:`build_problem` gives: the network, its problem, the scaling used, and the
    scaled arrays x (N, n), z (N, 2n), u (N, n), target (n, N)."""

    network: StructuredNetwork
    problem: "NetworkProblem"
    scaling: dict[str, np.ndarray]
    arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None


def build_problem(dataset: Dataset, *, target: str, hidden: tuple[int, ...] = (2,),
                  activation: str = "bipolar", scaling: bool | dict[str, Any] = True,
                  chunk_size: int = 20000, discretisation: str = "paper",
                  keep_forward: bool = True, keep_arrays: bool = False) -> ProblemSetup:
    """The per-joint least-squares problems of the paper's networks on ``dataset``.

    Parameters
    ----------
    dataset : Dataset
    target : {"tau", "gamma"}
        ``"tau"`` for NIIM (u = γ, y = τ, eq. 5), ``"gamma"`` for IIM (u = τ, y = γ, eq. 11).
    hidden, activation
        The sub-networks' architecture.
    scaling : bool or dict
        True: fit the scaling to ``dataset``; False: none; a dict (from an earlier call):
        use that scaling (validation data are scaled as the training data).
    chunk_size : int
        Samples per chunk when JᵀJ is accumulated.
    discretisation : {"paper", "zoh"}
        The torque input (see :data:`DISCRETISATIONS`).
    keep_forward : bool
        Keep forward passes for the normal equations (off for validation problems).
    keep_arrays : bool
        Return the scaled arrays in :attr:`ProblemSetup.arrays` (for tests and benchmarks;
        off in ``fit``, so that they can be freed once the problem holds its chunks).
    """
    s = discrete_signals(dataset, discretisation)
    u, y = (s.gamma, s.tau) if target == "tau" else (s.tau, s.gamma)
    scale = scaling if isinstance(scaling, dict) else fit_scaling(s.q_k, s.q_prev, u, y, bool(scaling))

    def scaled(part: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        xs = (s.q_k[part] - scale["x_offset"]) / scale["x_scale"]
        zs = np.hstack([xs, (s.q_prev[part] - scale["x_offset"]) / scale["x_scale"]])
        return xs, zs, u[part] / scale["u_scale"]

    ys = ((y - scale["y_offset"]) / scale["y_scale"]).T
    n = dataset.n
    network = StructuredNetwork(n, n, n, 2 * n, tuple(hidden), activation)
    # scaled chunk by chunk, straight into the kernels' layout: the whole scaled x, z, u are
    # never held at once (memory stays a few times the data's for long recordings)
    step = max(1, int(chunk_size))
    chunks = [(part, network.inputs(*scaled(part)))
              for part in (slice(start, min(start + step, len(u))) for start in range(0, len(u), step))]
    problem = NetworkProblem(network, None, None, None, ys, chunk_size, keep_forward, _chunks=chunks)
    arrays = (*scaled(slice(None)), ys) if keep_arrays else None
    return ProblemSetup(network, problem, scale, arrays)


class NetworkProblem:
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
                 keep_forward: bool = True, *, _chunks=None):
        self.network = network
        self.keep_forward = keep_forward  # off for problems whose normal equations are never asked
        self.target = target  # (B, N)
        self.n_problems = network.n_out
        self.n_params = network.n_params
        self.chunk_size = max(1, int(chunk_size))
        self.n_samples = target.shape[1]
        if _chunks is None:
            chunks = [slice(start, min(start + self.chunk_size, self.n_samples))
                      for start in range(0, self.n_samples, self.chunk_size)]
            # inputs laid out for the kernels once, not at every call; x, z, u are not kept
            # (the chunks hold the same numbers: memory is what long recordings run out of)
            _chunks = [(chunk, network.inputs(x[chunk], z[chunk], u[chunk])) for chunk in chunks]
        self._chunks = _chunks
        # row -> (its weights' bytes, the ForwardState holding it, its position there, its sum of
        # squared residuals); one chunk only
        self._forward_cache: dict[int, tuple[bytes, ForwardState, int, float]] = {}

    def subset(self, rows: slice, keep_forward: bool | None = None) -> "NetworkProblem":
        """The same problem restricted to the networks ``rows`` (a contiguous slice); the
        inputs are shared, not copied."""
        count = len(range(*rows.indices(self.n_problems)))
        network = StructuredNetwork(count, self.network.n_u, self.network.n_x, self.network.n_z,
                                    self.network.hidden, self.network.activation.name)
        return NetworkProblem(network, None, None, None, self.target[rows], self.chunk_size,
                              self.keep_forward if keep_forward is None else keep_forward,
                              _chunks=self._chunks)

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
