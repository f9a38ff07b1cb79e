"""The paper's two model forms with an inertia matrix positive definite by construction.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, M in kg·m², M̄ = M⁻¹ in 1/(kg·m²).

- :class:`PDNIIM` (the NIIM form, eq. 5): ``τ = M(q) γ + h(q, q̇)`` with
  ``M = L(q) L(q)ᵀ + D`` (:class:`~.spd.CholeskyField`): L lower triangular from a
  network of q with a softplus diagonal, D a learned positive diagonal.
- :class:`PDIIM` (the IIM form, eq. 11): ``γ = M̄(q) τ + p(q, q̇)`` with
  ``M̄ = L̄(q) L̄(q)ᵀ + D̄`` likewise, so M = M̄⁻¹ is positive definite too.

Unlike the paper's per-joint sub-networks, one network gives all entries of L (a shared
hidden layer), and one network of (q, q̇) gives the vector h (or p) of every joint; q enters
through ``features`` (``"trig"``: sin q and cos q, as suits revolute joints). The velocity
is the discretisation's (:mod:`robodyn.signals.discretisation`: the backward difference for
``"paper"``, the central one for ``"zoh"``), so the model is continuous-time:
:meth:`inertia` and :meth:`bias` are what a controller uses, and one-step prediction solves
``M γ = τ − bias`` (:func:`robodyn.signals.discretisation.predict_gamma`).

All joints are fitted together, one least-squares problem, by robodyn's
Levenberg–Marquardt with the exact Jacobian (:mod:`.physical_networks`); each joint's residual is
divided by the RMS of its target over the training data.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..defaults import DISCRETISATION, SEED, STRIDE, STRUCTURED_HIDDEN, STRUCTURED_HIDDEN_BIAS
from ..lm import LMSettings
from ..signals.filtering import NO_FILTER, FilterSettings
from .episodes import EpisodeSignals
from .mlp import MLP, joint_features
from .network_scales import INITIAL_D, INITIAL_OUTPUT_SCALE, fit_common_scales
from .physical_networks import Layout, NeuralModel
from .spd import CholeskyField, quadratic_cotangent

__all__ = ["PDIIM", "PDNIIM"]

class _CholeskyModel(NeuralModel):
    """Shared code of PDNIIM and PDIIM. Parameters
    ----------
    hidden : tuple of int
        Hidden widths of the network of L (or L̄).
    hidden_bias : tuple of int
        Hidden widths of the network of h (or p).
    activation : {"tanh", "softplus"}
    features : {"trig", "raw"}
        How q enters the networks: sin q and cos q, or q scaled to [−1, 1].
    epochs : int, optional
        LM epoch limit (default ``lm.epochs``, or 200 without ``lm``).
    seed : int
        Seed of the initial weights.
    lm : LMSettings, optional
    weight_decay : float
        Adds ``weight_decay · mean(w²)`` of the networks' weights to the loss (0: none).
    stride : int
        Fit every ``stride``-th sample of each episode (γ and q̇ still from consecutive
        samples): at 100 Hz neighbouring samples say almost the same, and an epoch costs
        in proportion to the samples fitted.
    chunk_size : int
        Samples per chunk of the Jacobian (memory bound).
    discretisation : {"paper", "zoh"}
        Default "zoh": the torque (τ(k−1) + τ(k))/2 and the central velocity, consistent
        with a torque held over each sample; with "paper" (τ(k), eq. 7) even the true
        model errs by ~1 % of the torque on the PUMA excitations (``docs/paper.md``, finding 4).
    filter : FilterSettings
        Filter of q and τ before the differences, in the fit and the predictions (default
        none; :mod:`robodyn.signals.filtering`, :mod:`.physical_networks`).
    progress : bool, optional
        A progress bar over the epochs; default only on a terminal.
    """

    network_blocks = ("factor", "bias")
    tuple_params = ("hidden", "hidden_bias")
    #: "inertia" (the network gives M) or "inverse" (it gives M̄)
    matrix_role: ClassVar[str] = "inertia"

    def __init__(self, *, hidden: tuple[int, ...] = STRUCTURED_HIDDEN, hidden_bias: tuple[int, ...] = STRUCTURED_HIDDEN_BIAS,
                 activation: str = "tanh", features: str = "trig", epochs: int | None = None,
                 seed: int = SEED, lm: LMSettings | None = None, weight_decay: float = 0.0, stride: int = STRIDE,
                 chunk_size: int = 1000,
                 discretisation: str = DISCRETISATION, filter: FilterSettings = NO_FILTER,
                 progress: bool | None = None):
        self.hidden = hidden
        self.hidden_bias = hidden_bias
        self.activation = activation
        self.features = features
        self.epochs = epochs
        self.seed = seed
        self.lm = lm
        self.weight_decay = weight_decay
        self.stride = stride
        self.chunk_size = chunk_size
        self.discretisation = discretisation
        self.filter = filter
        self.progress = progress

    # -- structure -------------------------------------------------------------------------------
    def _build(self, n: int) -> None:
        self.field_ = CholeskyField(n)
        d_x = 2 * n if self.features == "trig" else n
        self.factor_net_ = MLP((d_x, *self.hidden, self.field_.n_entries), self.activation)
        self.bias_net_ = MLP((d_x + n, *self.hidden_bias, n), self.activation)
        self.layout_ = Layout([("factor", self.factor_net_.n_params), ("diag", n),
                               ("bias", self.bias_net_.n_params)])

    def _scale_sizes(self, n: int) -> dict[str, int]:
        return {k: n for k in ("tau", "gamma", "sigma", "qd", "q_offset", "q_scale")}

    def _fit_scales(self, s: EpisodeSignals) -> dict[str, np.ndarray]:
        return fit_common_scales(s)

    def _derived(self, scales: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(σ of the factor, the bias output's scale, the residual's scale), per joint."""
        if self.matrix_role == "inertia":
            return scales["sigma"], scales["tau"], scales["tau"]
        return 1.0 / scales["sigma"], scales["tau"] / scales["sigma"] ** 2, scales["gamma"]

    def _initial_weights(self, rng: np.random.Generator) -> np.ndarray:
        w = np.zeros(self.layout_.n_params)
        factor = self.factor_net_.initial_weights(rng, INITIAL_OUTPUT_SCALE)
        last_bias = self.factor_net_.layers(factor)[-1][1]
        last_bias[self.field_.diagonal] = np.log(np.expm1(1.0))  # L̃ = I to start: M ≈ σ² (1 + D̃)
        w[self.layout_["factor"]] = factor
        w[self.layout_["diag"]] = np.log(np.expm1(INITIAL_D))
        w[self.layout_["bias"]] = self.bias_net_.initial_weights(rng, INITIAL_OUTPUT_SCALE)
        return w

    def _features(self, q: np.ndarray) -> np.ndarray:
        return joint_features(q, self.features, self.scales_["q_offset"], self.scales_["q_scale"])[0]

    # -- the two fields ----------------------------------------------------------------------
    def _matrix_parts(self, w: np.ndarray, x: np.ndarray):
        sigma = self._derived(self.scales_)[0]
        fwd = self.factor_net_.forward(w[self.layout_["factor"]], x)
        fac = self.field_.factor(fwd.y, sigma)
        D, dD = self.field_.diagonal_part(w[self.layout_["diag"]], sigma)
        return fwd, fac, D, dD

    def _bias_parts(self, w: np.ndarray, x: np.ndarray, qd: np.ndarray):
        out_scale = self._derived(self.scales_)[1]
        fwd = self.bias_net_.forward(w[self.layout_["bias"]], np.hstack([x, qd / self.scales_["qd"]]))
        return fwd, fwd.y * out_scale

    def _residual(self, w: np.ndarray, s: EpisodeSignals, jacobian: bool):
        sigma, out_scale, res_scale = self._derived(self.scales_)
        x = self._features(s.q)
        fwd_m, fac, D, dD = self._matrix_parts(w, x)
        fwd_b, b = self._bias_parts(w, x, s.qd)
        u_in, target = (s.gamma, s.tau) if self.matrix_role == "inertia" else (s.tau, s.gamma)
        M = self.field_.matrix(fac.L, D)
        r = (np.einsum("kij,kj->ki", M, u_in) + b - target) / res_scale
        if not jacobian:
            return r, None
        K, n = u_in.shape
        J = np.zeros((K, n, self.layout_.n_params))
        uL, _ = self.field_.entry_cotangents(fac, sigma, quadratic_cotangent(fac.L, u_in))
        self.factor_net_.pullback(w[self.layout_["factor"]], fwd_m, uL, out=J[:, :, self.layout_["factor"]])
        idx = np.arange(n)
        J[:, idx, self.layout_["diag"].start + idx] = u_in * dD
        self.bias_net_.pullback(w[self.layout_["bias"]], fwd_b, np.broadcast_to(np.diag(out_scale), (K, n, n)),
                                out=J[:, :, self.layout_["bias"]])
        J /= res_scale[None, :, None]
        return r, J

    # -- identified quantities -----------------------------------------------------------------
    def _field_matrix(self, q: Any) -> tuple[np.ndarray, bool]:
        states, single = self._as_states(q)

        def matrix(sl: slice) -> np.ndarray:
            _, fac, D, _ = self._matrix_parts(self.weights_, self._features(states[sl]))
            return self.field_.matrix(fac.L, D)

        return self._by_chunks(matrix, len(states)), single

    def _bias_field(self, q: Any, qd: Any) -> tuple[np.ndarray, bool]:
        states, velocities, single = self._pair(q, qd)
        return self._by_chunks(lambda sl: self._bias_parts(
            self.weights_, self._features(states[sl]), velocities[sl])[1], len(states)), single

    def discrete_bias(self, q: Any, qd: Any) -> np.ndarray:
        """The network's vector field at (q, q̇): h (N·m) for PDNIIM, p (rad/s²) for PDIIM."""
        b, single = self._bias_field(q, qd)
        return b[0] if single else b


class PDNIIM(_CholeskyModel):
    """NIIM form with M(q) = L(q)L(q)ᵀ + D positive definite by construction:
    ``τ = M(q) γ + h(q, q̇)``. Parameters: see :class:`_CholeskyModel`.

    Examples
    --------
    >>> model = PDNIIM(seed=0).fit([episode1, episode2], validation=[episode3])  # doctest: +SKIP
    >>> M = model.inertia(q)                                                       # doctest: +SKIP
    """

    kind = "PDNIIM"
    matrix_role = "inertia"
    target_name = "tau"
    target_unit = "N·m"

    def inertia(self, q: Any) -> np.ndarray:
        """M(q) = LLᵀ + D, (N, n, n) for q (N, n) or (n, n) for q (n,), kg·m²."""
        M, single = self._field_matrix(q)
        return M[0] if single else M

    def inverse_inertia(self, q: Any) -> np.ndarray:
        """M(q)⁻¹ (``np.linalg.inv``: M is positive definite, so always invertible), 1/(kg·m²)."""
        M = self.inertia(q)
        return np.linalg.inv(M)

    def bias(self, q: Any, qd: Any) -> np.ndarray:
        """H(q, q̇) = h(q, q̇), N·m; q, q̇ (n,) or (N, n)."""
        return self.discrete_bias(q, qd)


class PDIIM(_CholeskyModel):
    """IIM form with M̄(q) = L̄(q)L̄(q)ᵀ + D̄ positive definite by construction:
    ``γ = M̄(q) τ + p(q, q̇)``; M = M̄⁻¹, H = −M̄⁻¹ p. Parameters: see :class:`_CholeskyModel`.
    """

    kind = "PDIIM"
    matrix_role = "inverse"
    target_name = "gamma"
    target_unit = "rad/s²"

    def inverse_inertia(self, q: Any) -> np.ndarray:
        """M̄(q) = L̄L̄ᵀ + D̄ = M⁻¹, (N, n, n) or (n, n), 1/(kg·m²)."""
        Mbar, single = self._field_matrix(q)
        return Mbar[0] if single else Mbar

    def inertia(self, q: Any) -> np.ndarray:
        """M(q) = M̄(q)⁻¹ (positive definite), kg·m²."""
        return np.linalg.inv(self.inverse_inertia(q))

    def bias(self, q: Any, qd: Any) -> np.ndarray:
        """H(q, q̇) = −M̄(q)⁻¹ p(q, q̇), N·m."""
        return self.inertia_and_bias(q, qd)[1]

    def inertia_and_bias(self, q: Any, qd: Any) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`inertia` and :meth:`bias` together, with M̄(q) evaluated once (not three times)."""
        Mbar, single = self._field_matrix(q)
        p, _ = self._bias_field(q, qd)
        M = np.linalg.inv(Mbar)
        H = -np.linalg.solve(Mbar, p[..., None])[..., 0]
        return (M[0], H[0]) if single else (M, H)
