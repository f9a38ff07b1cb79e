"""The paper's two neural robot models as estimators: NIIM and IIM.

Units: q in rad, γ in rad/s², τ in N·m, Tp in s. M in kg·m² (N·m·s²/rad), M⁻¹ its inverse.

- NIIM (not inverted inertia matrix), eqs. (2)–(7): for joint i,
  ``τ_i(k) = Σ_j m_ij(q(k)) γ_j(k) + h_i(q(k), q(k−1))``; prediction by solving
  ``M_NN γ = τ − H_NN`` and ``q_NN(k+1) = Tp² γ + 2q(k) − q(k−1)``.
- IIM (inverted inertia matrix), eqs. (8)–(13): for joint i,
  ``γ_i(k) = Σ_j m̄_ij(q(k)) τ_j(k) + p_i(q(k), q(k−1))``; prediction
  ``q_NN(k+1) = Tp² γ_NN(k) + 2q(k) − q(k−1)``.

One network per joint, trained on its own loss (6) or (12) by Levenberg–Marquardt; all
joints are trained together as one batch of independent problems (:mod:`.training`), on the
problem :func:`.problem.build_problem` makes.

Two forms of the identified model:

- discrete, as trained: :meth:`StructuredModel.discrete_bias` ``(q(k), q(k−1))``: H_NN(k)
  for NIIM (N·m), P_NN(k) for IIM (rad/s²);
- continuous, for controllers: :meth:`~StructuredModel.inertia` and
  :meth:`~StructuredModel.bias` ``(q, q̇)`` = H(q, q̇), with q(k−1) = q − Tp·q̇ (the backward
  difference the discrete model is trained on); for IIM, H = −M̄⁻¹ P.
"""

from __future__ import annotations

import time
import warnings
from typing import Any, ClassVar

import numpy as np

from ..data import Dataset, join_episodes
from ..defaults import PAPER_DISCRETISATION, PAPER_EPOCHS, PAPER_HIDDEN, SEED
from ..errors import SettingsError
from ..lm import LMSettings
from .base import IdentifiedModel, check_dataset, check_lm_params, is_int, lm_settings_of
from .chunked_problem import by_chunks
from .episodes import as_episodes
from .network import ACTIVATIONS, StructuredNetwork
from .paper_network_files import StructuredFiles
from .problem import DISCRETISATIONS, build_problem, discrete_signals
from .training import JointProgress, train_problems

__all__ = ["NIIM", "IIM", "StructuredModel", "SingularInertiaWarning", "MAX_TRAINING_BYTES"]

#: Above this condition number an identified M_NN is treated as singular in prediction.
SINGULAR_CONDITION = 1e12
#: Training refuses settings whose arrays (JᵀJ, one chunk's Jacobian) would exceed this, bytes.
MAX_TRAINING_BYTES = 8 * 2**30
#: The widest hidden layer accepted.
MAX_HIDDEN_WIDTH = 1000


class SingularInertiaWarning(RuntimeWarning):
    """An identified inertia matrix was (numerically) singular at some samples."""


def _one_dataset(data, what: str = "dataset") -> Dataset:
    """A Dataset, or a list of them joined with their boundaries kept."""
    if isinstance(data, (list, tuple)):
        return join_episodes(as_episodes(data, what))
    return check_dataset(data, what)


class StructuredModel(StructuredFiles, IdentifiedModel):
    """Common machinery of NIIM and IIM. Use :class:`NIIM` or :class:`IIM`; files in and out:
    :class:`~.paper_network_files.StructuredFiles`.

    Parameters
    ----------
    hidden : tuple of int
        Hidden-layer widths of every sub-network (paper: one layer of 2 neurons).
    activation : {"bipolar", "tanh"}
        Hidden activation (paper: bipolar sigmoid, eq. 15).
    epochs : int, optional
        Levenberg–Marquardt epoch limit; default ``lm.epochs`` (1000, the paper's). Give it
        here or in ``lm``, not in both with different values.
    seed : int
        Seed of the Nguyen–Widrow initialisation.
    lm : LMSettings, optional
        Levenberg–Marquardt settings (default: MATLAB trainlm's).
    scaling : bool
        Train on scaled signals (see :mod:`.problem`). Default True.
    chunk_size : int
        Samples per chunk when JᵀJ is accumulated (memory bound for long data).
    discretisation : {"paper", "zoh"}
        The torque input of the discrete model: τ(k) as eqs. (7)/(13) print it (the default,
        which Table 2's reproduction depends on: :mod:`robodyn.defaults`), or
        (τ(k−1) + τ(k))/2, consistent with a torque held over each sampling period.
    progress : bool, optional
        Progress bars per joint while training; default only on a terminal.
    n_jobs : int, optional
        Worker processes for the joints (scikit-learn's convention: None is one process,
        -1 all cores). The result is the same for any value.
    """

    target_name: ClassVar[str] = ""
    target_unit: ClassVar[str] = ""
    tuple_params = ("hidden",)

    def __init__(self, *, hidden: tuple[int, ...] = PAPER_HIDDEN, activation: str = "bipolar",
                 epochs: int | None = None, seed: int = SEED, lm: LMSettings | None = None,
                 scaling: bool = True, chunk_size: int = 20000, discretisation: str = PAPER_DISCRETISATION,
                 progress: bool | None = None, n_jobs: int | None = None):
        self.hidden = hidden
        self.activation = activation
        self.epochs = epochs
        self.seed = seed
        self.lm = lm
        self.scaling = scaling
        self.chunk_size = chunk_size
        self.discretisation = discretisation
        self.progress = progress
        self.n_jobs = n_jobs

    # -- settings ------------------------------------------------------------------------------
    def _validate_params(self) -> None:
        hidden = self.hidden
        if (not isinstance(hidden, (tuple, list)) or not hidden
                or not all(is_int(h) and 1 <= h <= MAX_HIDDEN_WIDTH for h in hidden)):
            raise SettingsError(f"hidden must be a non-empty tuple of layer widths 1..{MAX_HIDDEN_WIDTH}, "
                                f"got {hidden!r}; fix: e.g. hidden=(2,) (the paper's)")
        if self.activation not in ACTIVATIONS:
            raise SettingsError(f"activation must be one of {sorted(ACTIVATIONS)}, got {self.activation!r}")
        check_lm_params(self)
        if not isinstance(self.scaling, (bool, np.bool_)):
            raise SettingsError(f"scaling must be True or False, got {self.scaling!r}")
        if not is_int(self.chunk_size) or self.chunk_size < 1:
            raise SettingsError(f"chunk_size must be a positive integer, got {self.chunk_size!r}")
        if self.discretisation not in DISCRETISATIONS:
            raise SettingsError(f"discretisation must be one of {list(DISCRETISATIONS)}, "
                                f"got {self.discretisation!r}")

    def lm_settings(self) -> LMSettings:
        """The Levenberg–Marquardt settings ``fit`` uses: ``lm`` with ``epochs`` where given."""
        self._validate_params()
        return lm_settings_of(self, LMSettings(epochs=PAPER_EPOCHS))

    def _check_size(self, n: int, n_samples: int) -> StructuredNetwork:
        """The network for n joints, after checking that training it fits in memory."""
        network = StructuredNetwork(n, n, n, 2 * n, tuple(int(h) for h in self.hidden), self.activation)
        P, chunk = network.n_params, min(int(self.chunk_size), max(1, n_samples))
        needed = 8 * n * (2 * P * P + 2 * (P + 1) * chunk)  # JᵀJ and its copy, a chunk's [J e] twice
        if needed > MAX_TRAINING_BYTES:
            raise SettingsError(
                f"training {n} networks of {P} weights with hidden={tuple(self.hidden)} would need about "
                f"{needed / 2**30:.1f} GiB (limit {MAX_TRAINING_BYTES / 2**30:.0f} GiB); "
                "fix: use narrower hidden layers or a smaller chunk_size")
        return network

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, dataset: Dataset, validation: Dataset | None = None) -> "StructuredModel":
        """Train one network per joint on ``dataset``.

        Parameters
        ----------
        dataset : Dataset or list of Dataset
            Training data, N ≥ 3 samples; several episodes (a list, or a dataset joining
            them) give each its own q̇ and γ, never across a seam.
        validation : Dataset or list of Dataset, optional
            Enables early stopping after ``lm.max_fail`` epochs without improvement of the
            validation loss; the best-validation weights are kept.

        Returns
        -------
        self
        """
        dataset = _one_dataset(dataset)
        settings = self.lm_settings()
        if validation is not None:
            validation = _one_dataset(validation, "validation")
            try:
                self.check_compatible(validation, n=dataset.n, Tp=dataset.Tp)
            except ValueError as exc:
                raise type(exc)(f"validation data do not match the training data: {exc}") from None
        network = self._check_size(dataset.n, dataset.N - 2)
        options = dict(target=self.target_name, hidden=tuple(self.hidden), activation=self.activation,
                       chunk_size=self.chunk_size, discretisation=self.discretisation)
        setup = build_problem(dataset, scaling=bool(self.scaling), **options)
        vproblem = None
        if validation is not None:
            vproblem = build_problem(validation, scaling=setup.scaling, keep_forward=False, **options).problem

        w0 = network.initial_weights(np.random.default_rng(self.seed))
        started = time.perf_counter()
        with JointProgress(dataset.n, settings.epochs, self.kind, self.progress) as progress:
            result = train_problems(setup.problem, w0, settings, vproblem, progress=progress.update,
                                    n_jobs=self.n_jobs)
        self.network_ = network
        self.weights_scaled_ = result.w
        self.weights_ = network.fold_scaling(result.w, **setup.scaling)
        self.scaling_ = {k: np.asarray(v).tolist() for k, v in setup.scaling.items()}
        self.n_ = dataset.n
        self.Tp_ = dataset.Tp
        self.n_iter_ = np.asarray(result.n_epochs)
        self.stop_reason_ = tuple(result.stop_reason)
        self.loss_ = np.asarray(result.loss)
        self.loss_history_ = np.asarray(result.loss_history)
        self.fit_time_ = time.perf_counter() - started
        self.training_data_meta_ = dict(dataset.meta)
        return self

    # -- identified quantities -----------------------------------------------------------------
    def _components(self, q: np.ndarray, q_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F (N, n, n) and g (N, n) in SI units at q(k), q(k−1), both (N, n)."""
        return self.network_.components(self.weights_, q, np.hstack([q, q_prev]))

    def _matrix(self, q: Any) -> np.ndarray:
        """The identified matrix field F(q): M_NN for NIIM, M̄_NN for IIM."""
        states, single = self._as_states(q)
        F, _ = self._components(states, states)
        return F[0] if single else F

    def discrete_bias(self, q: Any, q_prev: Any) -> np.ndarray:
        """The discrete model's vector field at q(k), q(k−1) (each (n,) or (N, n), rad):
        H_NN(k) in N·m for NIIM, P_NN(k) in rad/s² for IIM."""
        states, single = self._as_states(q)
        previous, single_prev = self._as_states(q_prev, "q_prev")
        if previous.shape != states.shape:
            raise SettingsError(f"q and q_prev must have the same shape, got {np.shape(q)} and {np.shape(q_prev)}")
        _, g = self._components(states, previous)
        return g[0] if single else g

    def inertia_and_bias(self, q: Any, qd: Any) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`inertia` and :meth:`bias` from one pass of the networks (a plant's step)."""
        states, single = self._as_states(q)
        velocities, _ = self._as_states(qd, "qd")
        M, H = self._components(states, states - self.Tp_ * velocities)
        if self.kind == "IIM":  # M = M̄⁻¹ (pseudo-inverse where singular), H = −M̄⁻¹ P
            M = np.linalg.pinv(M)
            H = -np.einsum("kij,kj->ki", M, H)
        return (M[0], H[0]) if single else (M, H)

    def condition_number(self, q: Any) -> np.ndarray:
        """2-norm condition number of the identified matrix at each q, (N,)."""
        states, _ = self._as_states(q)
        return self._by_chunks(lambda sl: np.linalg.cond(self._matrix(states[sl])), len(states))

    def _by_chunks(self, compute, count: int) -> np.ndarray:
        """``compute(slice)`` over chunks of ``chunk_size`` samples (:func:`.chunked_problem.by_chunks`)."""
        return by_chunks(compute, count, self.chunk_size)

    # -- prediction --------------------------------------------------------------------------------
    def _signals(self, dataset: Dataset):
        return discrete_signals(dataset, self.discretisation)

    def predict_gamma(self, dataset: Dataset) -> np.ndarray:
        """γ_NN(k) for k = 1 … N−2, (N−2, n) rad/s²."""
        raise NotImplementedError

    def predict(self, dataset: Dataset) -> np.ndarray:
        """One-step predictions q_NN(k+1) for k = 1 … N−2, (N−2, n) rad (eqs. 7 and 13); for a
        dataset of several episodes, k = 1 … N_e−2 of each, stacked (Σ N_e−2 rows)."""
        self._check_fitted()
        self.check_compatible(dataset)
        gamma = self.predict_gamma(dataset)
        episodes = dataset.episodes()
        current = np.concatenate([e.q[1:-1] for e in episodes])
        previous = np.concatenate([e.q[:-2] for e in episodes])
        return dataset.Tp**2 * gamma + 2.0 * current - previous

    def _roles(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(u, y): the multiplied input and the target of the networks."""
        return (s.gamma, s.tau) if self.target_name == "tau" else (s.tau, s.gamma)

    def predict_target(self, dataset: Dataset) -> np.ndarray:
        """The network's own output on ``dataset`` (what it was trained on), (N−2, n):
        τ_NN (N·m) for NIIM, γ_NN (rad/s²) for IIM."""
        self._check_fitted()
        self.check_compatible(dataset)
        s = self._signals(dataset)
        u, _ = self._roles(s)

        def output(sl: slice) -> np.ndarray:
            F, g = self._components(s.q_k[sl], s.q_prev[sl])
            return np.einsum("kij,kj->ki", F, u[sl]) + g

        return self._by_chunks(output, len(u))

    def predict_torque(self, dataset: Dataset) -> np.ndarray:
        """τ̂(k): the torque the discrete model says produced the measured motion, (N−2, n)
        N·m; NIIM its output M_NN γ + H_NN, IIM M̄_NN⁻¹ (γ − P_NN). Compare with the torque
        input of the model's discretisation (τ(k) or (τ(k−1) + τ(k))/2)."""
        self._check_fitted()
        self.check_compatible(dataset)
        if self.target_name == "tau":
            return self.predict_target(dataset)
        s = self._signals(dataset)

        def torque(sl: slice) -> np.ndarray:
            Mbar, P = self._components(s.q_k[sl], s.q_prev[sl])
            return np.linalg.solve(Mbar, (s.gamma[sl] - P)[..., None])[..., 0]

        return self._by_chunks(torque, len(s.tau))

    def true_target(self, dataset: Dataset) -> np.ndarray:
        """The measured counterpart of :meth:`predict_target`, (N−2, n)."""
        return self._roles(self._signals(check_dataset(dataset)))[1]


class NIIM(StructuredModel):
    """Neural robot model with not inverted inertia matrix (paper, eqs. 2–7).

    Learns ``τ_i = Σ_j m_ij(q(k)) γ_j(k) + h_i(q(k), q(k−1))`` per joint, which yields
    ``M_NN(q)`` (:meth:`inertia`) and ``H_NN`` (:meth:`discrete_bias`, and :meth:`bias`
    in continuous form). Parameters: see :class:`StructuredModel`.

    Examples
    --------
    >>> model = NIIM(seed=0).fit(train)         # doctest: +SKIP
    >>> q_next = model.predict(test)            # doctest: +SKIP
    """

    kind = "NIIM"
    target_name = "tau"
    target_unit = "N·m"

    def inertia(self, q: Any) -> np.ndarray:
        """Identified M_NN(q), (N, n, n) for q (N, n) or (n, n) for q (n,), kg·m²."""
        return self._matrix(q)

    def bias(self, q: Any, qd: Any) -> np.ndarray:
        """Continuous-time H(q, q̇) = H_NN(q, q − Tp·q̇), N·m; q, q̇ (n,) or (N, n)."""
        return self.inertia_and_bias(q, qd)[1]

    def predict_gamma(self, dataset: Dataset) -> np.ndarray:
        """γ_NN solving ``M_NN(k) γ = τ(k) − H_NN(k)`` per sample.

        Where ``M_NN`` is singular (condition number above 1e12) the minimum-norm
        least-squares solution is used and a :class:`SingularInertiaWarning` is issued.
        """
        s = self._signals(dataset)
        singular = np.zeros(len(s.tau), dtype=bool)

        def solve(sl: slice) -> np.ndarray:
            gamma, singular[sl] = self._solve_gamma(s.q_k[sl], s.q_prev[sl], s.tau[sl])
            return gamma

        gamma = self._by_chunks(solve, len(s.tau))
        if singular.any():
            warnings.warn(
                f"identified M_NN is singular (condition number > {SINGULAR_CONDITION:g}) at "
                f"{int(singular.sum())} of {len(singular)} samples; least-squares solutions used there",
                SingularInertiaWarning, stacklevel=3)
        return gamma

    def _solve_gamma(self, q_k, q_prev, tau) -> tuple[np.ndarray, np.ndarray]:
        """γ solving M_NN γ = τ − H_NN on one chunk, and where M_NN was singular."""
        M, H = self._components(q_k, q_prev)
        rhs = tau - H
        cond = np.linalg.cond(M)
        singular = ~np.isfinite(cond) | (cond > SINGULAR_CONDITION)
        gamma = np.empty_like(rhs)
        regular = ~singular
        if regular.any():
            gamma[regular] = np.linalg.solve(M[regular], rhs[regular][..., None])[..., 0]
        if singular.any():
            gamma[singular] = np.einsum("kij,kj->ki", np.linalg.pinv(M[singular]), rhs[singular])
        return gamma, singular


class IIM(StructuredModel):
    """Neural robot model with inverted inertia matrix (paper, eqs. 8–13).

    Learns ``γ_i = Σ_j m̄_ij(q(k)) τ_j(k) + p_i(q(k), q(k−1))`` per joint, which yields
    ``M̄_NN = M_NN⁻¹`` (:meth:`inverse_inertia`) and ``P_NN`` (:meth:`discrete_bias`);
    in continuous form ``M = M̄⁻¹`` and ``H = −M̄⁻¹ P``. Parameters: see
    :class:`StructuredModel`.
    """

    kind = "IIM"
    target_name = "gamma"
    target_unit = "rad/s²"

    def inverse_inertia(self, q: Any) -> np.ndarray:
        """Identified M̄_NN(q) = M_NN⁻¹, (N, n, n) for q (N, n) or (n, n) for q (n,)."""
        return self._matrix(q)

    def inertia(self, q: Any) -> np.ndarray:
        """M̄_NN(q)⁻¹ (pseudo-inverse where singular), kg·m²."""
        return np.linalg.pinv(self._matrix(q))

    def bias(self, q: Any, qd: Any) -> np.ndarray:
        """Continuous-time H(q, q̇) = −M̄(q)⁻¹ P_NN(q, q − Tp·q̇), N·m; q, q̇ (n,) or (N, n)."""
        return self.inertia_and_bias(q, qd)[1]

    def predict_gamma(self, dataset: Dataset) -> np.ndarray:
        s = self._signals(dataset)

        def gamma(sl: slice) -> np.ndarray:
            Mbar, P = self._components(s.q_k[sl], s.q_prev[sl])
            return np.einsum("kij,kj->ki", Mbar, s.tau[sl]) + P

        return self._by_chunks(gamma, len(s.tau))
