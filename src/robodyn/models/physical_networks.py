"""What the physically structured neural models share: settings, one coupled fit, files.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s, M in kg·m².

The models of :mod:`.cholesky` (PDNIIM, PDIIM) and :mod:`.lagrangian` (Lagrangian) are one
set of networks for all joints together, so their fit is one least-squares problem
(B = 1) for :func:`robodyn.lm.levenberg_marquardt`: :class:`CoupledProblem` forms
JᵀJ and Jᵀe chunk by chunk over the samples (memory is bounded by ``chunk_size``, not by
the data's length), from the exact residual Jacobian each kind computes
(``_residual(w, signals, jacobian=True)``: residuals (K, n) and J (K, n, P)).

Every residual row is divided by its joint's scale (the RMS of its target over the
training data), so that each joint counts alike whatever its torque range.

``fit`` takes one Dataset or a list of episodes (:mod:`.episodes`: no γ straddles two),
and ``validation=`` likewise, for early stopping after ``lm.max_fail`` epochs without a
better validation loss (the best-validation weights are kept). Prediction is the
continuous model's, one step, through :func:`robodyn.signals.discretisation.predict_gamma`.

``filter=`` (:class:`~robodyn.signals.filtering.FilterSettings`, default none) filters every
episode's q and τ before the differences, in the fit and in the model's own predictions
(γ̂ from the filtered q(k), q̇(k), τ; the one-step q(k+1) adds the measured 2q(k) − q(k−1)).
The filter is zero-phase, so a filtered "prediction" uses later samples of q and τ: it
scores the identified dynamics, not a causal predictor. The filter is kept in model files.
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np

from ..checks import check_int, check_real, finite_positive, is_int
from ..data import Dataset
from ..defaults import STRUCTURED_EPOCHS, STRUCTURED_MAX_FAIL
from ..errors import ModelFileError, SettingsError
from ..io.meta import get
from ..lm import LMSettings
from ..signals import discretisation as disc
from .base import IdentifiedModel, check_dataset, check_lm_params, lm_settings_of
from .chunked_problem import ChunkedProblem, by_chunks
from .episodes import EpisodeSignals, as_episodes, episode_signals
from .filter_param import FilterParam
from .mlp import ACTIVATIONS, FEATURES
from .training import fit_with_progress

__all__ = ["CoupledProblem", "DEFAULT_EPOCHS", "DEFAULT_MAX_FAIL", "Layout", "NeuralModel", "MAX_TRAINING_BYTES"]

#: Epoch limit when neither ``epochs`` nor ``lm`` says (:mod:`robodyn.defaults`).
DEFAULT_EPOCHS = STRUCTURED_EPOCHS
#: Validation failures in a row before early stopping when ``lm`` is not given.
DEFAULT_MAX_FAIL = STRUCTURED_MAX_FAIL
#: The widest hidden layer accepted.
MAX_WIDTH = 512
#: The most weights of one model (JᵀJ is P × P).
MAX_PARAMS = 8000
#: Training refuses settings whose arrays (JᵀJ and one chunk's Jacobian) exceed this, bytes.
MAX_TRAINING_BYTES = 4 * 2**30


def check_widths(name: str, value: Any) -> None:
    """SettingsError unless ``value`` is a non-empty tuple of widths 1 … MAX_WIDTH."""
    if (not isinstance(value, (tuple, list)) or not value
            or not all(is_int(h) and 1 <= h <= MAX_WIDTH for h in value)):
        raise SettingsError(f"{name} must be a non-empty tuple of layer widths 1..{MAX_WIDTH}, got {value!r}; "
                            f"fix: e.g. {name}=(32,)")


class Layout:
    """Named blocks of the flat weight vector, in order."""

    def __init__(self, blocks: list[tuple[str, int]]):
        self.slices: dict[str, slice] = {}
        start = 0
        for name, size in blocks:
            self.slices[name] = slice(start, start + int(size))
            start += int(size)
        self.n_params = start

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]


class CoupledProblem(ChunkedProblem):
    """All joints' residuals as one least-squares problem (B = 1) for robodyn's LM.

    ``loss`` is the mean squared scaled residual over K samples × n joints; JᵀJ and Jᵀe are
    sums over chunks of ``chunk_size`` samples (one chunk's Jacobian alive at a time).

    With ``decay`` > 0 the loss adds ``decay · mean(w_net²)`` over the networks' weights
    (``mask``): Tikhonov rows ``√(decay·K·n/P_net) w_net`` in the least-squares problem, so
    JᵀJ gains ``decay·K·n/P_net`` on those diagonal entries (weight decay, as MATLAB's
    ``msereg`` performance).

    JᵀJ is formed in float32 (:mod:`.chunked_problem`): it is most of an epoch's work. On
    the README's Lagrangian case (52 episodes, stride 4, P = 1032, seeds 0–2) that took the
    fit from 75–101 s to 49–68 s of CPU, with the held-out skill and torque error equal to
    about 1 % of their values (``benchmarks/README.md``).
    """

    gram_dtype = np.float32

    def __init__(self, model: "NeuralModel", signals: EpisodeSignals, chunk_size: int,
                 decay: float = 0.0, mask: np.ndarray | None = None):
        self.model = model
        self.signals = signals
        self.n_params = model.layout_.n_params
        self.parts = self._chunk_rows(signals.K, chunk_size)
        self.count = signals.K * signals.n
        self.mask = np.ones(self.n_params, dtype=bool) if mask is None else mask
        self.decayed = np.flatnonzero(self.mask)
        self.ridge = float(decay) * self.count / max(1, int(self.mask.sum()))  # per decayed weight

    def residuals(self, w: np.ndarray, part: slice, jacobian: bool):
        return self.model._residual(w, self.signals.rows(part), jacobian)

    def _penalty(self, w: np.ndarray) -> float:
        return self.ridge * float(np.sum(w[self.mask] ** 2)) if self.ridge else 0.0


class NeuralModel(FilterParam, IdentifiedModel):
    """Common machinery of :class:`~.cholesky.PDNIIM`, :class:`~.cholesky.PDIIM` and
    :class:`~.lagrangian.Lagrangian`; see those for the settings."""

    tuple_params: ClassVar[tuple[str, ...]] = ("hidden",)
    #: the layout blocks that are network weights (the ones weight decay acts on)
    network_blocks: ClassVar[tuple[str, ...]] = ()
    target_name: ClassVar[str] = "tau"
    target_unit: ClassVar[str] = "N·m"

    # -- settings ------------------------------------------------------------------------------
    def _validate_params(self) -> None:
        for name in self.tuple_params:
            check_widths(name, getattr(self, name))
        if self.activation not in ACTIVATIONS:
            raise SettingsError(f"activation must be one of {sorted(ACTIVATIONS)}, got {self.activation!r}")
        if self.features not in FEATURES:
            raise SettingsError(f"features must be one of {list(FEATURES)}, got {self.features!r}; "
                                "fix: 'trig' (sin q, cos q: revolute joints) or 'raw' (scaled q)")
        check_lm_params(self)
        decay = self.weight_decay
        check_real(decay, f"weight_decay must be a finite number >= 0, got {decay!r}; fix: 0 (none) or e.g. 1e-6", low=0)
        check_int(self.stride, f"stride must be a positive integer, got {self.stride!r}; fix: stride=1 fits every sample",
                  low=1)
        check_int(self.chunk_size, f"chunk_size must be a positive integer, got {self.chunk_size!r}", low=1)
        disc.check_discretisation(self.discretisation)
        self._check_filter()

    def lm_settings(self) -> LMSettings:
        """The LM settings ``fit`` uses: ``lm`` (default ``LMSettings(epochs=200, max_fail=25)``),
        with ``epochs`` where given."""
        self._validate_params()
        return lm_settings_of(self, LMSettings(epochs=DEFAULT_EPOCHS, max_fail=DEFAULT_MAX_FAIL))

    # -- what a kind provides -------------------------------------------------------------------
    def _build(self, n: int) -> None:
        """Set ``layout_`` and the networks for n joints."""
        raise NotImplementedError

    def _fit_scales(self, s: EpisodeSignals) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _initial_weights(self, rng: np.random.Generator) -> np.ndarray:
        raise NotImplementedError

    def _residual(self, w: np.ndarray, s: EpisodeSignals, jacobian: bool):
        """Scaled residuals (K, n) and, with ``jacobian``, their Jacobian (K, n, P)."""
        raise NotImplementedError

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, dataset, validation=None) -> "NeuralModel":
        """Fit all networks together on one Dataset or a list of episodes.

        Parameters
        ----------
        dataset : Dataset or list of Dataset
            Training episodes (same n and Tp); γ and q̇ are formed within each.
        validation : Dataset or list of Dataset, optional
            Held-out episodes: early stopping after ``lm.max_fail`` epochs whose validation
            loss is above the best so far; the best-validation weights are kept.

        Returns
        -------
        self
        """
        settings = self.lm_settings()
        episodes = as_episodes(dataset)
        signals = episode_signals(episodes, self.discretisation, filter=self.filter).every(int(self.stride))
        vsignals = None
        if validation is not None:
            vsignals = episode_signals(as_episodes(validation, "validation"), self.discretisation,
                                       n=signals.n, Tp=signals.Tp, what="validation", filter=self.filter)
        self._build(signals.n)
        self._check_size(signals.n, signals.K)
        self.scales_ = self._fit_scales(signals)
        w0 = self._initial_weights(np.random.default_rng(self.seed))
        mask = np.zeros(self.layout_.n_params, dtype=bool)
        for name in self.network_blocks:
            mask[self.layout_[name]] = True
        problem = CoupledProblem(self, signals, self.chunk_size, float(self.weight_decay), mask)
        vloss = None if vsignals is None else CoupledProblem(self, vsignals, self.chunk_size).loss
        started = time.perf_counter()
        result = fit_with_progress(problem, w0[None], settings, vloss, desc=self.kind, progress=self.progress)
        self.weights_ = result.w[0]
        self.n_iter_ = int(result.n_epochs[0])
        self.stop_reason_ = str(result.stop_reason[0])
        self.loss_ = float(result.loss[0])
        self.loss_history_ = result.loss_history[0]
        self.val_loss_history_ = None if result.val_history is None else result.val_history[0]
        self.fit_time_ = time.perf_counter() - started
        self.n_episodes_ = len(episodes)
        self.n_samples_ = signals.K
        self.training_data_meta_ = dict(episodes[0].meta)
        self.Tp_ = signals.Tp
        self.n_ = signals.n  # last: the model counts as fitted from here
        return self

    def _check_size(self, n: int, n_samples: int) -> None:
        P = self.layout_.n_params
        chunk = min(int(self.chunk_size), max(1, n_samples))
        needed = 8 * (3 * P * P + 3 * chunk * n * P + 3 * chunk * n**4)
        if P > MAX_PARAMS or needed > MAX_TRAINING_BYTES:
            raise SettingsError(
                f"a {self.kind} model of {P} weights (limit {MAX_PARAMS}) would need about "
                f"{needed / 2**30:.1f} GiB to train (limit {MAX_TRAINING_BYTES / 2**30:.0f} GiB); "
                "fix: use narrower hidden layers or a smaller chunk_size")

    # -- the continuous interface, by chunks -----------------------------------------------------
    def _by_chunks(self, compute, count: int) -> np.ndarray:
        return by_chunks(compute, count, self.chunk_size)

    def _pair(self, q: Any, qd: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        states, single = self._as_states(q)
        velocities, single_qd = self._as_states(qd, "qd")
        if states.shape != velocities.shape:
            raise SettingsError(f"q and qd must have the same shape, got {np.shape(q)} and {np.shape(qd)}")
        return states, velocities, single

    def condition_number(self, q: Any) -> np.ndarray:
        """2-norm condition number of the identified M at each q, (N,)."""
        states, _ = self._as_states(q)
        return self._by_chunks(lambda sl: np.linalg.cond(self.inertia(states[sl])), len(states))

    # -- prediction ----------------------------------------------------------------------------
    def _signals(self, dataset: Dataset) -> EpisodeSignals:
        """The model's signals along ``dataset`` (each episode on its own, filtered as set)."""
        self._check_fitted()
        dataset = check_dataset(dataset)
        self.check_compatible(dataset)
        return episode_signals(as_episodes(dataset), self.discretisation, filter=self.filter)

    def predict_gamma(self, dataset: Dataset) -> np.ndarray:
        """γ(k) of the continuous model for k = 1 … N−2 of each episode, (Σ N_e−2, n) rad/s²
        (:func:`robodyn.signals.discretisation.predict_gamma` on the model's signals)."""
        s = self._signals(dataset)
        return self._by_chunks(lambda sl: disc.predict_gamma(
            self.inertia, self.bias, s.q[sl], s.q_prev[sl], s.tau[sl], s.Tp, self.discretisation), s.K)

    def predict(self, dataset: Dataset) -> np.ndarray:
        """One-step predictions q(k+1) = Tp² γ(k) + 2q(k) − q(k−1) (measured q), k = 1 … N−2 of
        each episode, (Σ N_e−2, n) rad."""
        gamma, Tp = self.predict_gamma(dataset), dataset.Tp
        episodes = as_episodes(dataset)
        if len(episodes) == 1:
            return Tp**2 * gamma + 2.0 * dataset.q[1:-1] - dataset.q[:-2]
        rows = np.cumsum([e.N - 2 for e in episodes])[:-1]
        return np.concatenate([Tp**2 * g + 2.0 * e.q[1:-1] - e.q[:-2]
                               for g, e in zip(np.split(gamma, rows), episodes, strict=True)])

    def predict_torque(self, dataset: Dataset) -> np.ndarray:
        """Inverse dynamics along the data, τ̂(k) = M(q(k)) γ(k) + bias(q(k), q̇(k)),
        (N−2, n) N·m, with q̇ and the torque of the model's discretisation."""
        s = self._signals(dataset)

        def torque(sl: slice) -> np.ndarray:
            return np.einsum("kij,kj->ki", self.inertia(s.q[sl]), s.gamma[sl]) + self.bias(s.q[sl], s.qd[sl])

        return self._by_chunks(torque, s.K)

    def predict_target(self, dataset: Dataset) -> np.ndarray:
        """The fitted quantity along the data: τ̂ (N·m) or γ̂ (rad/s²), (N−2, n)."""
        return self.predict_torque(dataset) if self.target_name == "tau" else self.predict_gamma(dataset)

    def true_target(self, dataset: Dataset) -> np.ndarray:
        """The measured counterpart of :meth:`predict_target`, (N−2, n)."""
        s = self._signals(dataset)
        return s.tau if self.target_name == "tau" else s.gamma

    # -- files ----------------------------------------------------------------------------------
    def to_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {"weights": self.weights_, **{f"scale_{k}": v for k, v in self.scales_.items()}}
        state = {
            "architecture": {"n_params": int(self.layout_.n_params),
                             "blocks": {k: [s.start, s.stop] for k, s in self.layout_.slices.items()}},
            "training": {"loss_scaled": self.loss_, "n_epochs": self.n_iter_, "stop_reason": self.stop_reason_,
                         "fit_time_s": self.fit_time_, "episodes": self.n_episodes_,
                         "samples": self.n_samples_, "training_data": self.training_data_meta_},
        }
        return arrays, state

    @classmethod
    def from_state(cls, params, arrays, state, *, n, Tp, source):
        model = cls(**cls.decode_filter(params, source))
        model._build(n)
        P = model.layout_.n_params
        weights = arrays.get("weights")
        if weights is None or weights.shape != (P,) or not np.all(np.isfinite(weights)):
            shape = None if weights is None else weights.shape
            raise ModelFileError(f"{source}: array 'weights' is missing, not finite or of shape {shape} "
                                 f"(expected ({P},) for these settings); fix: the file is damaged, retrain")
        scales = {}
        for name, size in model._scale_sizes(n).items():
            value = arrays.get(f"scale_{name}")
            if value is None or value.shape != (size,) or not np.all(np.isfinite(value)):
                raise ModelFileError(f"{source}: array 'scale_{name}' is missing or not ({size},) finite "
                                     "numbers; fix: the file is damaged, retrain the model")
            scales[name] = value
        training = get(state, "training", dict, default={}, source=source, error=ModelFileError)
        model.weights_ = weights
        model.scales_ = scales
        epochs = training.get("n_epochs")
        model.n_iter_ = int(epochs) if is_int(epochs) else 0
        model.stop_reason_ = str(training.get("stop_reason", "unknown"))[:20]
        loss = training.get("loss_scaled")
        model.loss_ = float(loss) if finite_positive(loss) or loss == 0 else float("nan")
        model.loss_history_ = model.val_loss_history_ = None
        fit_time = training.get("fit_time_s")
        model.fit_time_ = float(fit_time) if finite_positive(fit_time) else float("nan")
        episodes, samples = training.get("episodes"), training.get("samples")
        model.n_episodes_ = int(episodes) if is_int(episodes) else 0
        model.n_samples_ = int(samples) if is_int(samples) else 0
        meta = training.get("training_data", {})
        model.training_data_meta_ = meta if isinstance(meta, dict) else {}
        model.Tp_ = Tp
        model.n_ = n
        return model

    def _scale_sizes(self, n: int) -> dict[str, int]:
        """The scale arrays of this kind and their sizes, for n joints."""
        raise NotImplementedError
