"""The hybrid model: the rigid-body model plus a bounded residual network on its torque.

Units: q in rad (m for a prismatic joint), q̇ in rad/s, q̈ and γ in rad/s², τ in N·m,
M in kg·m², Tp in s.

The structured-network idea of the paper on top of the physics::

    τ = M_RB(q) q̈ + bias_RB(q, q̇) + r(q, q̇)

- ``M_RB``, ``bias_RB``: a :class:`~.rigid_body.RigidBody` fitted on the data first, as it
  would be alone (its settings, its solver, its friction law); the hybrid's ``inertia`` *is*
  its M, so M stays what the rigid-body fit made it (positive definite where that fit is
  consistent), and the one-step and free-run protocols solve the same M.
- ``r``: by default one small network per joint on its own velocity (:mod:`.residual`),
  trained by robodyn's LM on ``τ_measured − τ̂_RB`` along the training data, on the
  rigid-body model's own signals (filter, discretisation, torque input). It enters the
  torque only (``bias``), never M, so it cannot make M singular or indefinite. With
  ``Dataset.effort_joints`` (or ``meta["effort_joints"]``) naming the joints whose effort is
  recorded it has one output per such joint and is 0 on the others.

Why it cannot blow up outside the training region (see :mod:`.residual`): inputs scaled
to the training range and clipped a quarter beyond it, every output bounded by
``output_bound`` × the largest training residual of its joint, a small network, weight
decay toward 0, and early stopping on data it does not fit. The output layer starts at
zero, so LM starts from the rigid-body model itself; the weights kept are those of the
best validation loss, which is the rigid-body model's (r = 0) when nothing learnt helps.

Validation for early stopping: ``fit(..., validation=...)`` where given; else the last
``val_fraction`` (default 0.2) of each training episode in time (contiguous: a held-out
stretch of the motion, not samples interleaved with the fitted ones, which would vouch
for memorisation). The rigid-body model is fitted on all of the training data.

What the residual is for: friction beyond the rigid-body model's law (Stribeck, smooth
Coulomb, drive torques), what the URDF lacks. A function of (q, q̇) has no memory: it learns
hysteresis only as far as it depends on the direction of motion. ``docs/hybrid.md`` measures it.
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np

from ..checks import check_int, check_real, finite_positive
from ..data import Dataset
from ..errors import DataError, SettingsError
from ..lm import LMSettings
from ..robots.base import Robot
from ..signals import discretisation as disc
from ..signals.filtering import filtered_signals
from .base import IdentifiedModel, check_lm_params, lm_settings_of
from .episodes import as_episodes, episode_signals
from .hybrid_files import HybridFiles
from .mlp import ACTIVATIONS, MLP
from .physical_networks import DEFAULT_EPOCHS, DEFAULT_MAX_FAIL, MAX_PARAMS, check_widths
from .residual import (INPUTS, JointResidualProblem, ResidualProblem, features, input_scaling, joint_residual,
                       residual, scaled_inputs)
from .rigid_body import RigidBody
from .training import fit_with_progress

__all__ = ["Hybrid", "effort_joints_of"]

#: Share of each training episode held out for early stopping when no validation is given.
DEFAULT_VAL_FRACTION = 0.2


def effort_joints_of(dataset: Dataset) -> np.ndarray:
    """The 0-based joints whose effort ``dataset`` records (all where it does not say)."""
    joints = getattr(dataset, "effort_joints", None)
    if joints is None:
        joints = dataset.meta.get("effort_joints")
    if joints is None:
        return np.arange(dataset.n)
    joints = np.asarray(joints)
    if (joints.ndim != 1 or joints.size == 0 or not np.issubdtype(joints.dtype, np.integer)
            or np.any(np.diff(joints) <= 0) or joints[0] < 0 or joints[-1] >= dataset.n):
        raise DataError(f"<data>: effort_joints {joints.tolist()!r} is not a sorted list of joint indices "
                        f"0..{dataset.n - 1}; fix: name the joints whose effort is recorded, once each")
    return joints.astype(np.int64)


class Hybrid(HybridFiles, IdentifiedModel):
    """Rigid-body model plus a residual network on the torque (see the module).

    Parameters
    ----------
    robot : str, dict or Robot, optional
        The robot whose kinematics the rigid-body part uses (as :class:`RigidBody`'s
        ``robot``), with that kind's default settings. Give this or ``rigid_body``.
    rigid_body : RigidBody, optional
        The rigid-body estimator (its settings: friction law, filter, discretisation, ...);
        ``fit`` fits a fresh copy of it. Give this or ``robot``.
    inputs : {"joint", "velocity", "state"}
        What the residual sees: ``"joint"`` (default), one network per joint on its own
        velocity (a friction law each, fitted by LM batched over the joints); ``"velocity"``,
        one network on every joint's q̇; ``"state"``, one network on sin q, cos q and q̇.
    hidden : tuple of int
        Hidden widths of the residual network (default one layer of 16).
    activation : {"tanh", "softplus"}
    epochs : int, optional
        LM epoch limit (default ``lm.epochs``, or 200 without ``lm``).
    seed : int
        Seed of the network's initial weights.
    lm : LMSettings, optional
        Default ``LMSettings(epochs=200, max_fail=25)``.
    weight_decay : float
        Adds ``weight_decay · mean(w²)`` to the (target-scaled) loss; pulls r toward 0.
    output_bound : float
        |r_j| < ``output_bound`` × the largest training residual of joint j (> 0).
    val_fraction : float, optional
        Without ``validation=``: the last share of each episode held out for early stopping
        (default 0.2; 0: no early stopping). Not with ``validation=``.
    stride : int
        Fit every ``stride``-th row (the signals still from consecutive samples).
    chunk_size : int
        Rows per chunk of the network's Jacobian (memory bound).
    progress : bool, optional
    n_jobs : int, optional
        Worker processes of the rigid-body fit.

    Attributes
    ----------
    rigid_body_ : RigidBody
        The fitted rigid-body part.
    weights_ : ndarray (P,)
    effort_joints_ : ndarray of int (m,)
        The joints the residual acts on.
    bound_, target_scale_ : ndarray (m,)
        Output bounds β and target scales σ, N·m.
    input_centre_, input_inverse_scale_ : ndarray (3n,)
    n_iter_, stop_reason_, loss_, val_loss_, val_loss_rigid_body_ :
        LM epochs and stop; training and best validation loss (scaled mean square; the
        last: that of the rigid-body model alone, r = 0).
    fit_time_, residual_fit_time_ : float
        Seconds of the whole fit and of the network's.
    """

    kind = "Hybrid"
    target_name: ClassVar[str] = "tau"
    target_unit: ClassVar[str] = "N·m"
    tuple_params: ClassVar[tuple[str, ...]] = ("hidden",)

    def __init__(self, *, robot: str | dict | Robot | None = None, rigid_body: RigidBody | None = None,
                 inputs: str = "joint", hidden: tuple[int, ...] = (16,), activation: str = "tanh", epochs: int | None = None,
                 seed: int = 0, lm: LMSettings | None = None, weight_decay: float = 1e-4,
                 output_bound: float = 2.0, val_fraction: float | None = None, stride: int = 1,
                 chunk_size: int = 2000, progress: bool | None = None, n_jobs: int | None = None):
        self.robot, self.rigid_body, self.inputs = robot, rigid_body, inputs  # as given (scikit-learn's rule)
        self.hidden, self.activation, self.epochs, self.seed, self.lm = hidden, activation, epochs, seed, lm
        self.weight_decay, self.output_bound, self.val_fraction = weight_decay, output_bound, val_fraction
        self.stride, self.chunk_size, self.progress, self.n_jobs = stride, chunk_size, progress, n_jobs

    # -- settings ------------------------------------------------------------------------------
    def _validate_params(self) -> None:
        if (self.robot is None) == (self.rigid_body is None):
            raise SettingsError("<settings>: a hybrid model needs the rigid-body part once: pass robot=... "
                                "or rigid_body=RigidBody(robot=..., ...), not both")
        if self.rigid_body is not None and not isinstance(self.rigid_body, RigidBody):
            raise SettingsError(f"<settings>: rigid_body must be a RigidBody, got {type(self.rigid_body).__name__}; "
                                "fix: rigid_body=rd.RigidBody(robot=...)")
        (rb := self.rigid_body_estimator())._validate_params()
        if not (isinstance(rb.effort_delay, str) and rb.effort_delay == "none") or "auto" in (rb.acceleration, rb.velocity) \
                or getattr(rb, "stick_slip", False) is not False:
            raise SettingsError("<settings>: a hybrid's rigid-body part takes effort_delay='none', no 'auto' acceleration "
                                "or velocity and no stick_slip (its γ reads the data as recorded, its friction is the "
                                "network's); fix: those, or a rigid-body model")
        if self.inputs not in INPUTS:
            raise SettingsError(f"inputs must be one of {list(INPUTS)}, got {self.inputs!r}; fix: 'joint' (each "
                                "joint's own qd), 'velocity' (all qd) or 'state' (sin q, cos q, qd)")
        check_widths("hidden", self.hidden)
        if self.activation not in ACTIVATIONS:
            raise SettingsError(f"activation must be one of {sorted(ACTIVATIONS)}, got {self.activation!r}")
        check_lm_params(self)
        decay = self.weight_decay
        check_real(decay, f"weight_decay must be a finite number >= 0, got {decay!r}; fix: 0 (none) or e.g. 1e-4", low=0)
        if not finite_positive(self.output_bound):
            raise SettingsError(f"output_bound must be a finite number > 0, got {self.output_bound!r}; fix: e.g. 2")
        fraction = self.val_fraction
        if fraction is not None:
            check_real(fraction, f"val_fraction must be None or a number in [0, 1), got {fraction!r}",
                       low=0, high=1, high_open=True)
        for name in ("stride", "chunk_size"):
            check_int(getattr(self, name), f"{name} must be a positive integer, got {getattr(self, name)!r}", low=1)

    def rigid_body_estimator(self) -> RigidBody:
        """A fresh, unfitted copy of the rigid-body estimator of the settings."""
        if self.rigid_body is not None:
            return RigidBody(**self.rigid_body.get_params(deep=False))
        return RigidBody(robot=self.robot, progress=self.progress, n_jobs=self.n_jobs)

    def lm_settings(self) -> LMSettings:
        """The LM settings ``fit`` uses (``lm``, default 200 epochs, 25 validation failures)."""
        return lm_settings_of(self, LMSettings(epochs=DEFAULT_EPOCHS, max_fail=DEFAULT_MAX_FAIL))

    # the rigid-body part's signal settings, which the protocols read off a model
    @property
    def discretisation(self) -> str:
        return self._settings_source().discretisation

    @property
    def filter(self):  # noqa: A003 - the kinds' name for it
        return self._settings_source().filter

    @property
    def coulomb_column(self) -> str:
        return self._settings_source().coulomb_column

    def _settings_source(self) -> RigidBody:
        return self.rigid_body_ if hasattr(self, "rigid_body_") else self.rigid_body_estimator()

    # -- the rows the network sees ---------------------------------------------------------------
    def _rows(self, rb: RigidBody, episodes: list[Dataset], joints: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Features (K, 3n), the residual torque τ_in − τ̂_RB (K, n) and each row's position
        in its episode (K,), k = 1 … N_e−2 of every episode, on the rigid-body signals; the
        residual of the effort ``joints`` only (K, m)."""
        q_k, qd = filtered_signals(episodes, rb.filter, rb.discretisation)[:2]
        # in N·m: the log's units (rb.predict_torque's) divided by the rigid-body part's effort gain
        target = np.concatenate([rb.torque_input(e) - rb.predict_torque(e) for e in episodes]) / rb.effort_gain_
        position = np.concatenate([np.arange(e.N - 2) / max(e.N - 3, 1) for e in episodes])
        return features(q_k, qd, self.inputs, joints), target[:, joints], position

    # -- fitting ---------------------------------------------------------------------------------
    def fit(self, dataset: Dataset | list[Dataset], validation: Dataset | list[Dataset] | None = None) -> "Hybrid":
        """Fit the rigid-body part, then the residual network on what it leaves.

        Parameters
        ----------
        dataset : Dataset or list of Dataset
            Training episodes: q (N, n) rad, τ (N, n) N·m, same n and Tp.
        validation : Dataset or list of Dataset, optional
            Held-out episodes for early stopping (instead of ``val_fraction``).

        Returns
        -------
        self
        """
        self._validate_params()
        if validation is not None and self.val_fraction is not None:
            raise SettingsError("val_fraction holds out part of the training data for early stopping, and "
                                "validation= gives other data for it; fix: give one of them")
        started = time.perf_counter()
        episodes = as_episodes(dataset)
        rb = self.rigid_body_estimator().fit(episodes if len(episodes) > 1 else episodes[0])
        joints = effort_joints_of(episodes[0])
        raw, target, position = self._rows(rb, episodes, joints)
        if validation is not None:
            vepisodes = as_episodes(validation, "validation")
            for e in vepisodes:
                rb.check_compatible(e)
            vraw, vtarget, _ = self._rows(rb, vepisodes, joints)
            fit_rows = np.arange(len(raw))
        else:
            fraction = DEFAULT_VAL_FRACTION if self.val_fraction is None else float(self.val_fraction)
            held = position >= 1.0 - fraction if fraction > 0 else np.zeros(len(raw), dtype=bool)
            fit_rows, vraw, vtarget = np.flatnonzero(~held), raw[held], target[held]
        self.input_centre_, self.input_inverse_scale_ = input_scaling(
            raw, episodes[0].n if self.inputs != "joint" else len(joints))
        self.bound_ = float(self.output_bound) * np.max(np.abs(target), axis=0)
        self.bound_[self.bound_ == 0] = 1.0  # a joint with nothing left to learn: r_j ≡ 0 from w = 0
        fit_rows = fit_rows[:: int(self.stride)]
        sigma = np.sqrt(np.mean(target[fit_rows] ** 2, axis=0))
        self.target_scale_ = np.where(sigma > 0, sigma, 1.0)
        self.effort_joints_, self.rigid_body_, self._n_joints = joints, rb, episodes[0].n
        self._fit_network(scaled_inputs(raw[fit_rows], self.input_centre_, self.input_inverse_scale_),
                          target[fit_rows], None if len(vraw) == 0 else
                          (scaled_inputs(vraw, self.input_centre_, self.input_inverse_scale_), vtarget))
        self.fit_time_ = time.perf_counter() - started
        self.n_episodes_, self.n_samples_ = len(episodes), len(fit_rows)
        self.training_data_meta_ = dict(episodes[0].meta)
        self.Tp_ = rb.Tp_
        self.n_ = rb.n_  # last: the model counts as fitted from here
        return self

    def _network(self, n: int, m: int) -> MLP:
        d, out = {"state": (3 * n, m), "velocity": (n, m), "joint": (1, 1)}[self.inputs]
        net = MLP((d, *map(int, self.hidden), out), self.activation)
        if net.n_params > MAX_PARAMS:
            raise SettingsError(f"a residual network of {net.n_params} weights exceeds {MAX_PARAMS}; "
                                "fix: use narrower hidden layers")
        return net

    def _fit_network(self, x: np.ndarray, target: np.ndarray, held: tuple[np.ndarray, np.ndarray] | None) -> None:
        """LM on the residual network from zero output weights (r = 0: the rigid-body model)."""
        settings = self.lm_settings()
        n, m = self._n_joints, target.shape[1]
        self._net = net = self._network(n, m)
        rng = np.random.default_rng(self.seed)
        joint = self.inputs == "joint"
        w0 = np.stack([net.initial_weights(rng, output_scale=0.0) for _ in range(m if joint else 1)])
        kind = JointResidualProblem if joint else ResidualProblem
        problem = kind(net, x, target, self.bound_, self.target_scale_, float(self.weight_decay), int(self.chunk_size))
        vloss = None
        if held is not None:
            vloss = kind(net, held[0], held[1], self.bound_, self.target_scale_, 0.0, int(self.chunk_size)).loss
        started = time.perf_counter()
        result = fit_with_progress(problem, w0, settings, vloss, desc=self.kind, progress=self.progress)
        self.residual_fit_time_ = time.perf_counter() - started
        self.weights_ = result.w if joint else result.w[0]
        self.n_iter_ = int(result.n_epochs.max())
        self.stop_reason_ = ",".join(sorted({str(r) for r in result.stop_reason}))
        self.loss_, self.loss_history_ = float(np.mean(result.loss)), np.nanmean(result.loss_history, axis=0)
        history = result.val_history
        self.val_loss_history_ = None if history is None else np.nanmean(history, axis=0)
        self.val_loss_ = float(np.mean(np.nanmin(history, axis=1))) if history is not None else float("nan")
        self.val_loss_rigid_body_ = float(np.mean(history[:, 0])) if history is not None else float("nan")

    # -- the continuous interface ----------------------------------------------------------------
    def _pair(self, q: Any, qd: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        states, single = self._as_states(q)
        velocities, _ = self._as_states(qd, "qd")
        if states.shape != velocities.shape:
            raise SettingsError(f"<array>: q and qd must have one shape, got {np.shape(q)} and {np.shape(qd)}")
        return states, velocities, single

    def residual_torque(self, q: Any, qd: Any) -> np.ndarray:
        """The network's torque r(q, q̇), N·m, (N, n) for q, q̇ (N, n) or (n,) for (n,); 0 on
        the joints without a recorded effort."""
        states, velocities, single = self._pair(q, qd)
        x = scaled_inputs(features(states, velocities, self.inputs, self.effort_joints_), self.input_centre_,
                          self.input_inverse_scale_)
        out = np.zeros_like(states)
        law = joint_residual if self.inputs == "joint" else residual
        out[:, self.effort_joints_] = law(self._net, self.weights_, x, self.bound_)
        return out[0] if single else out

    def inertia(self, q: Any) -> np.ndarray:
        """M(q) of the rigid-body part, (N, n, n) for q (N, n) or (n, n) for q (n,), kg·m²."""
        self._check_fitted()
        return self.rigid_body_.inertia(q)

    def bias(self, q: Any, qd: Any) -> np.ndarray:
        """The rigid-body bias (Coriolis, gravity, its friction) plus r(q, q̇), N·m, for q, q̇
        (n,) or (N, n); ``τ = M(q) q̈ + bias(q, q̇)``."""
        states, velocities, single = self._pair(q, qd)
        H = self.rigid_body_.bias(states, velocities) + self.residual_torque(states, velocities)
        return H[0] if single else H

    def friction(self, qd: Any) -> np.ndarray:
        """The rigid-body part's identified friction torque (it opposes the motion), N·m. The
        residual depends on q as well, so it is not in here: it stays in :meth:`bias`."""
        self._check_fitted()
        return self.rigid_body_.friction(qd)

    def inverse_dynamics(self, q: Any, qd: Any, qdd: Any) -> np.ndarray:
        """``M(q) q̈ + bias(q, q̇)``, N·m, (N, n) for (N, n) states or (n,) for (n,)."""
        states, velocities, single = self._pair(q, qd)
        accelerations, _ = self._as_states(qdd, "qdd")
        if accelerations.shape != states.shape:
            raise SettingsError(f"<array>: q and qdd must have one shape, got {np.shape(q)} and {np.shape(qdd)}")
        tau = np.einsum("kij,kj->ki", self.inertia(states), accelerations) + self.bias(states, velocities)
        return tau[0] if single else tau

    def condition_number(self, q: Any) -> np.ndarray:
        """2-norm condition number of M at each q, (N,)."""
        self._check_fitted()
        return self.rigid_body_.condition_number(q)

    # -- along the data ----------------------------------------------------------------------------
    def _episodes(self, dataset: Dataset) -> list[Dataset]:
        self._check_fitted()
        self.check_compatible(dataset)
        return as_episodes(dataset)

    def predict(self, dataset: Dataset) -> np.ndarray:
        """One-step predictions q(k+1) = Tp² γ(k) + 2q(k) − q(k−1) (measured q), γ(k) of the
        continuous model on the rigid-body part's signals, k = 1 … N−2 of each episode,
        (Σ N_e−2, n) rad."""
        episodes, rb = self._episodes(dataset), self.rigid_body_
        s = episode_signals(episodes, rb.discretisation, filter=rb.filter)
        step, out = int(self.chunk_size), np.empty_like(s.q)
        for a in range(0, s.K, step):
            sl = slice(a, a + step)
            out[sl] = disc.predict_gamma(self.inertia, self.bias, s.q[sl], s.q_prev[sl], s.tau[sl] / rb.effort_gain_,
                                         s.Tp, rb.discretisation)  # the log's efforts made N·m
        q_k = np.concatenate([e.q[1:-1] for e in episodes])
        q_prev = np.concatenate([e.q[:-2] for e in episodes])
        return s.Tp**2 * out + 2.0 * q_k - q_prev

    def predict_torque(self, dataset: Dataset) -> np.ndarray:
        """τ̂(k) = τ̂_RB(k) + r(q(k), q̇(k)) on the rigid-body part's signals (its
        ``predict_torque``), k = 1 … N−2 of each episode, (Σ N_e−2, n) in the log's effort units
        (the rigid-body part's effort gain × N·m)."""
        episodes, rb = self._episodes(dataset), self.rigid_body_
        q_k, qd = filtered_signals(episodes, rb.filter, rb.discretisation)[:2]
        tau = np.concatenate([rb.predict_torque(e) for e in episodes])
        return tau + self.residual_torque(q_k, qd) * rb.effort_gain_

    def torque_input(self, dataset: Dataset) -> np.ndarray:
        """The measured torque input (the rigid-body part's), (Σ N_e−2, n) in the log's effort units."""
        return np.concatenate([self.rigid_body_.torque_input(e) for e in self._episodes(dataset)])

    predict_target = predict_torque
    true_target = torque_input
