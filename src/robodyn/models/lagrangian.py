"""A Lagrangian neural model: inertia, Coriolis and gravity consistent with each other.

Units: q in rad, q̇ in rad/s, q̈ and γ in rad/s², τ in N·m, M in kg·m², V in J,
viscous friction in N·m·s/rad, Coulomb friction in N·m, the Coulomb velocity in rad/s.

In the spirit of Lutter et al., *Deep Lagrangian Networks* (ICLR 2019): the networks give
the two functions a Lagrangian ``ℒ = ½ q̇ᵀ M(q) q̇ − V(q)`` is made of, and the equation
of motion follows from them by calculus, not by fitting::

    τ = M(q) q̈ + C(q, q̇) q̇ + G(q) + f(q̇)

- ``M = L(q) L(q)ᵀ + D`` (:class:`~.spd.CholeskyField`): L lower triangular from a network
  of q with a softplus diagonal, D a learned positive diagonal (a rotor's reflected
  inertia has this form): positive definite for every q and weight.
- ``C(q, q̇) q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q`` from the exact q-derivatives of the network
  (:func:`~.spd.coriolis_torque`); C from the Christoffel symbols of M
  (:meth:`Lagrangian.coriolis`), so Ṁ − 2C is skew-symmetric and, without torque and
  friction, the energy ½ q̇ᵀMq̇ + V is conserved.
- ``G = ∂V/∂q`` from a network V(q) of the potential energy.
- ``f(q̇) = f_v q̇ + f_c tanh(q̇ / v_c)`` per joint (``friction_law=``; f_v, f_c ≥ 0 through
  softplus): the torque that overcomes friction, :meth:`Lagrangian.friction` (the sign
  convention of :mod:`robodyn.dynamics`, as a robot's); ``bias = C q̇ + G + f``.

Training (``target=``): on torque, the inverse dynamics residual ``τ̂ − τ`` with q̈ = γ; or
on acceleration, the forward dynamics residual ``M⁻¹(τ − C q̇ − G − f) − γ``. Its Jacobian
is ``−M⁻¹`` times the inverse-dynamics Jacobian at q̈ = q̈̂, so both share one exact
Jacobian (M⁻¹ is formed once per sample: M is n × n and positive definite, and one
batched product ``M⁻¹ J`` was measured far faster than K·P triangular solves): the
derivatives of L, ∂L/∂q and ∂V/∂q with respect to every weight, from
:meth:`MLP.pullback <robodyn.models.mlp.MLP.pullback>`.

The Jacobian is analytic NumPy. Measured against JAX 0.10 on CPU (one thread, the PUMA's
1020 weights, 1000 samples, values equal to 2e-14): ``vmap(jacrev)`` of the same residual
took 0.27 s, ``vmap(jacfwd)`` 51 s, this code 0.09–0.16 s; so robodyn needs no AD library.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..defaults import (DISCRETISATION, LAGRANGIAN_FRICTION_LAW, LAGRANGIAN_TARGET, SEED, STRIDE,
                        STRUCTURED_HIDDEN, STRUCTURED_HIDDEN_BIAS)
from ..checks import check_real
from ..errors import SettingsError
from ..lm import LMSettings
from ..signals.filtering import NO_FILTER, FilterSettings
from .episodes import EpisodeSignals
from .mlp import MLP, joint_features
from .network_scales import INITIAL_D, INITIAL_OUTPUT_SCALE, fit_common_scales
from .physical_networks import Layout, NeuralModel
from .spd import (CholeskyField, christoffel_matrix, coriolis_cotangents, coriolis_torque, inertia_derivative,
                  quadratic_cotangent, softplus)

__all__ = ["FRICTION", "Lagrangian", "TARGETS"]

#: friction models by name -> (viscous, Coulomb)
FRICTION = {"none": (False, False), "viscous": (True, False), "coulomb": (False, True),
            "viscous+coulomb": (True, True)}
#: what the fit compares: the torque (inverse dynamics) or the acceleration (forward)
TARGETS = ("torque", "acceleration")
#: Initial friction coefficients, relative to their scales.
INITIAL_FRICTION = 0.01


class Lagrangian(NeuralModel):
    """Lagrangian model (see the module): M = LLᵀ + D, G = ∂V/∂q, C from the Christoffel
    symbols of M, optional friction.

    Parameters
    ----------
    hidden : tuple of int
        Hidden widths of the network of L(q).
    hidden_potential : tuple of int
        Hidden widths of the network of V(q).
    activation : {"tanh", "softplus"}
    features : {"trig", "raw"}
        How q enters the networks: sin q and cos q (revolute joints), or q scaled to [−1, 1].
    friction_law : {"none", "viscous", "coulomb", "viscous+coulomb"}
        The friction terms f(q̇) of each joint.
    coulomb_velocity : float
        v_c of the smooth Coulomb law tanh(q̇ / v_c), rad/s.
    target : {"torque", "acceleration"}
        Fit the inverse dynamics (τ) or the forward dynamics (γ).
    epochs : int, optional
        LM epoch limit (default ``lm.epochs``, or 200 without ``lm``).
    seed : int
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
    """

    kind = "Lagrangian"
    network_blocks = ("factor", "potential")
    tuple_params = ("hidden", "hidden_potential")

    def __init__(self, *, hidden: tuple[int, ...] = STRUCTURED_HIDDEN,
                 hidden_potential: tuple[int, ...] = STRUCTURED_HIDDEN_BIAS,
                 activation: str = "tanh", features: str = "trig", friction_law: str = LAGRANGIAN_FRICTION_LAW,
                 coulomb_velocity: float = 0.01, target: str = LAGRANGIAN_TARGET, epochs: int | None = None,
                 seed: int = SEED, lm: LMSettings | None = None, weight_decay: float = 0.0, stride: int = STRIDE,
                 chunk_size: int = 1000,
                 discretisation: str = DISCRETISATION, filter: FilterSettings = NO_FILTER,
                 progress: bool | None = None):
        self.hidden = hidden
        self.hidden_potential = hidden_potential
        self.activation = activation
        self.features = features
        self.friction_law = friction_law
        self.coulomb_velocity = coulomb_velocity
        self.target = target
        self.epochs = epochs
        self.seed = seed
        self.lm = lm
        self.weight_decay = weight_decay
        self.stride = stride
        self.chunk_size = chunk_size
        self.discretisation = discretisation
        self.filter = filter
        self.progress = progress

    @property
    def target_name(self) -> str:  # type: ignore[override]
        return "tau" if self.target == "torque" else "gamma"

    @property
    def target_unit(self) -> str:  # type: ignore[override]
        return "N·m" if self.target == "torque" else "rad/s²"

    def _validate_params(self) -> None:
        super()._validate_params()
        if self.friction_law not in FRICTION:
            raise SettingsError(f"friction_law must be one of {list(FRICTION)}, got {self.friction_law!r}")
        if self.target not in TARGETS:
            raise SettingsError(f"target must be one of {list(TARGETS)}, got {self.target!r}; fix: 'torque' "
                                "(inverse dynamics) or 'acceleration' (forward dynamics)")
        v = self.coulomb_velocity
        check_real(v, f"coulomb_velocity must be a finite number > 0 in rad/s, got {v!r}; "
                   "fix: e.g. coulomb_velocity=0.01", low=0, low_open=True)

    # -- structure -----------------------------------------------------------------------------
    def _build(self, n: int) -> None:
        self.field_ = CholeskyField(n)
        d_x = 2 * n if self.features == "trig" else n
        self.factor_net_ = MLP((d_x, *self.hidden, self.field_.n_entries), self.activation)
        self.potential_net_ = MLP((d_x, *self.hidden_potential, 1), self.activation)
        viscous, coulomb = FRICTION[self.friction_law]
        self.layout_ = Layout([("factor", self.factor_net_.n_params), ("diag", n),
                               ("potential", self.potential_net_.n_params),
                               ("viscous", n * viscous), ("coulomb", n * coulomb)])

    def _scale_sizes(self, n: int) -> dict[str, int]:
        return {**{k: n for k in ("tau", "gamma", "sigma", "qd", "q_offset", "q_scale")}, "potential": 1}

    def _fit_scales(self, s: EpisodeSignals) -> dict[str, np.ndarray]:
        scales = fit_common_scales(s)
        scales["potential"] = np.array([scales["tau"].max()])
        return scales

    def _initial_weights(self, rng: np.random.Generator) -> np.ndarray:
        w = np.zeros(self.layout_.n_params)
        factor = self.factor_net_.initial_weights(rng, INITIAL_OUTPUT_SCALE)
        self.factor_net_.layers(factor)[-1][1][self.field_.diagonal] = np.log(np.expm1(1.0))
        w[self.layout_["factor"]] = factor
        w[self.layout_["diag"]] = np.log(np.expm1(INITIAL_D))
        w[self.layout_["potential"]] = self.potential_net_.initial_weights(rng, INITIAL_OUTPUT_SCALE)
        w[self.layout_["viscous"]] = np.log(np.expm1(INITIAL_FRICTION))
        w[self.layout_["coulomb"]] = np.log(np.expm1(INITIAL_FRICTION))
        return w

    # -- the terms of the equation of motion --------------------------------------------------------
    def _terms(self, w: np.ndarray, q: np.ndarray, qd: np.ndarray) -> dict[str, Any]:
        """Every term at (q, q̇) (N, n), with what the Jacobian needs."""
        sc = self.scales_
        x, dx = joint_features(q, self.features, sc["q_offset"], sc["q_scale"])
        fwd_L = self.factor_net_.forward(w[self.layout_["factor"]], x, dx)
        fac = self.field_.factor(fwd_L.y, sc["sigma"], fwd_L.dy)
        D, dD = self.field_.diagonal_part(w[self.layout_["diag"]], sc["sigma"])
        fwd_V = self.potential_net_.forward(w[self.layout_["potential"]], x, dx)
        G = sc["potential"][0] * fwd_V.dy[:, :, 0]
        c = coriolis_torque(fac.L, fac.dL, qd)
        f = np.zeros_like(qd)
        viscous, coulomb = FRICTION[self.friction_law]
        slopes: dict[str, np.ndarray] = {}
        if viscous:
            fv, dfv = softplus(w[self.layout_["viscous"]])[:2]
            unit = sc["tau"] / sc["qd"]
            f += fv * unit * qd
            slopes["viscous"] = dfv * unit * qd
        if coulomb:
            fc, dfc = softplus(w[self.layout_["coulomb"]])[:2]
            shape = np.tanh(qd / self.coulomb_velocity)
            f += fc * sc["tau"] * shape
            slopes["coulomb"] = dfc * sc["tau"] * shape
        return dict(fwd_L=fwd_L, fac=fac, D=D, dD=dD, fwd_V=fwd_V, G=G, c=c, f=f, slopes=slopes)

    def _residual(self, w: np.ndarray, s: EpisodeSignals, jacobian: bool):
        t = self._terms(w, s.q, s.qd)
        M = self.field_.matrix(t["fac"].L, t["D"])
        h = t["c"] + t["G"] + t["f"]
        forward = self.target == "acceleration"
        if forward:
            # M is positive definite and small (n × n): its inverse serves the residual and
            # the Jacobian alike (−M⁻¹ J: one batched product, far faster than K·P solves)
            M_inv = np.linalg.inv(M)
            a = np.einsum("kij,kj->ki", M_inv, s.tau - h)
            r = (a - s.gamma) / self.scales_["gamma"]
        else:
            a = s.gamma
            r = (np.einsum("kij,kj->ki", M, a) + h - s.tau) / self.scales_["tau"]
        if not jacobian:
            return r, None
        J = self._inverse_dynamics_jacobian(w, t, s.qd, a)
        if forward:
            J = np.matmul(M_inv / -self.scales_["gamma"][None, :, None], J)
        else:
            J /= self.scales_["tau"][None, :, None]
        return r, J

    def _inverse_dynamics_jacobian(self, w: np.ndarray, t: dict[str, Any], qd: np.ndarray,
                                   a: np.ndarray) -> np.ndarray:
        """∂(M a + C q̇ + G + f)/∂w at fixed a, (K, n, P)."""
        sc, lay, fac = self.scales_, self.layout_, t["fac"]
        K, n = qd.shape
        J = np.zeros((K, n, lay.n_params))
        GL, GdL = coriolis_cotangents(fac.L, fac.dL, qd)
        GL += quadratic_cotangent(fac.L, a)
        uL, vL = self.field_.entry_cotangents(fac, sc["sigma"], GL, GdL)
        self.factor_net_.pullback(w[lay["factor"]], t["fwd_L"], uL, vL, out=J[:, :, lay["factor"]])
        idx = np.arange(n)
        J[:, idx, lay["diag"].start + idx] = a * t["dD"]
        vV = np.broadcast_to((sc["potential"][0] * np.eye(n))[:, :, None], (K, n, n, 1))
        self.potential_net_.pullback(w[lay["potential"]], t["fwd_V"], None, vV, out=J[:, :, lay["potential"]])
        for name, slope in t["slopes"].items():
            J[:, idx, lay[name].start + idx] = slope
        return J

    # -- identified quantities ------------------------------------------------------------------
    def _at(self, q: Any, qd: Any | None, compute) -> np.ndarray:
        states, single = self._as_states(q)
        if qd is None:
            velocities = np.zeros_like(states)
        else:
            states, velocities, single = self._pair(q, qd)
        out = self._by_chunks(lambda sl: compute(self._terms(self.weights_, states[sl], velocities[sl]),
                                                 velocities[sl]), len(states))
        return out[0] if single else out

    def inertia(self, q: Any) -> np.ndarray:
        """M(q) = LLᵀ + D, (N, n, n) for q (N, n) or (n, n) for q (n,), kg·m²."""
        return self._at(q, None, lambda t, _: self.field_.matrix(t["fac"].L, t["D"]))

    def inverse_inertia(self, q: Any) -> np.ndarray:
        """M(q)⁻¹, 1/(kg·m²)."""
        return np.linalg.inv(self.inertia(q))

    def inertia_derivative(self, q: Any) -> np.ndarray:
        """∂M/∂q_k, (N, n, n, n) indexed [sample, k, i, j] (or (n, n, n)), kg·m²/rad."""
        return self._at(q, None, lambda t, _: inertia_derivative(t["fac"].L, t["fac"].dL))

    def coriolis(self, q: Any, qd: Any) -> np.ndarray:
        """C(q, q̇) from the Christoffel symbols of M, (N, n, n) or (n, n); ``C q̇`` in N·m."""
        return self._at(q, qd, lambda t, v: christoffel_matrix(inertia_derivative(t["fac"].L, t["fac"].dL), v))

    def gravity(self, q: Any) -> np.ndarray:
        """G(q) = ∂V/∂q, (N, n) or (n,), N·m."""
        return self._at(q, None, lambda t, _: t["G"])

    def potential_energy(self, q: Any) -> np.ndarray:
        """V(q), (N,) or scalar, J (up to a constant, as any potential)."""
        def potential(t, _):
            return self.scales_["potential"][0] * t["fwd_V"].y[:, 0]
        return self._at(q, None, potential)

    def kinetic_energy(self, q: Any, qd: Any) -> np.ndarray:
        """½ q̇ᵀ M(q) q̇, (N,) or scalar, J."""
        return self._at(q, qd, lambda t, v: 0.5 * np.einsum(
            "ki,kij,kj->k", v, self.field_.matrix(t["fac"].L, t["D"]), v))

    def friction(self, qd: Any) -> np.ndarray:
        """The torque friction adds, f(q̇) (``f · q̇ ≥ 0``), (N, n) or (n,), N·m (a robot's sign)."""
        return self._at(np.zeros_like(np.asarray(qd, dtype=float)), qd, lambda t, _: t["f"])

    def bias(self, q: Any, qd: Any) -> np.ndarray:
        """bias(q, q̇) = C(q, q̇) q̇ + G(q) + f(q̇), N·m (friction included: τ = M q̈ + bias)."""
        return self._at(q, qd, lambda t, _: t["c"] + t["G"] + t["f"])

    def inertia_and_bias(self, q: Any, qd: Any) -> tuple[np.ndarray, np.ndarray]:
        """M(q) and bias(q, q̇) from one evaluation of the networks (what a plant needs at each
        step): equal to :meth:`inertia` and :meth:`bias`, at half their cost."""
        states, velocities, single = self._pair(q, qd)
        n = states.shape[1]

        def both(sl: slice) -> np.ndarray:
            t = self._terms(self.weights_, states[sl], velocities[sl])
            M = self.field_.matrix(t["fac"].L, t["D"])
            return np.concatenate([M.reshape(len(M), n * n), t["c"] + t["G"] + t["f"]], axis=1)

        out = self._by_chunks(both, len(states))
        M, h = out[:, : n * n].reshape(-1, n, n), out[:, n * n:]
        return (M[0], h[0]) if single else (M, h)

    def forward_dynamics(self, q: Any, qd: Any, tau: Any) -> np.ndarray:
        """q̈ = M⁻¹ (τ − H(q, q̇)), (N, n) or (n,) rad/s² (M is positive definite: always solvable)."""
        states, velocities, single = self._pair(q, qd)
        torques = np.atleast_2d(np.asarray(tau, dtype=float))
        out = self._by_chunks(lambda sl: self._forward(states[sl], velocities[sl], torques[sl]), len(states))
        return out[0] if single else out

    def _forward(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        t = self._terms(self.weights_, q, qd)
        M = self.field_.matrix(t["fac"].L, t["D"])
        return np.linalg.solve(M, (tau - t["c"] - t["G"] - t["f"])[..., None])[..., 0]
