"""The residual network of the hybrid model: bounded, on scaled inputs, fitted by LM.

Units: q in rad (m for a prismatic joint), q̇ in rad/s, the residual torque in N·m.

The network maps the state to the torque the rigid-body model leaves unexplained::

    x = clip((f(q, q̇) − c) / h, −L, L),   f = [sin q, cos q, q̇] or q̇ (``inputs``)
    r_j(q, q̇) = β_j tanh(y_j(x)),         y = MLP(x)              (m outputs)

- ``c``, ``h``: centre and half-width of each feature over the training data (q̇ centred on
  0, so the network sees the sign of the motion as it is); a feature the data do not move
  is 0. Clipping at ``L`` = :data:`INPUT_CLIP` holds every input within 25 % beyond the
  training range, so outside it the network repeats what it learnt at the edge instead of
  extrapolating its tanh units.
- ``β_j``: ``output_bound`` times the largest residual of joint j in the training data.
  Whatever the weights and the state, ``|r_j| < β_j``: the residual cannot blow up.
- ``inputs="joint"`` (the hybrid's default): one such network per joint b, on its own q̇_b
  only, 1 input and 1 output (:class:`JointResidualProblem`: LM batched over the joints).
- sin and cos make a revolute joint's features periodic; for a prismatic joint's small
  range (metres) they are smooth and, once scaled, as good as q itself.

:class:`ResidualProblem` is the least-squares problem of :func:`robodyn.lm.levenberg_marquardt`
(B = 1): residuals ``(r_j − t_j)/σ_j`` (σ_j the RMS of joint j's target, so each joint counts
alike) plus weight decay ``decay · mean(w²)`` (MATLAB ``msereg``-like: it pulls every weight,
and so the residual, toward 0). Its Jacobian is exact:
``∂r_j/∂w = β_j (1 − tanh² y_j) ∂y_j/∂w`` from :meth:`MLP.pullback <robodyn.models.mlp.MLP.pullback>`.
"""

from __future__ import annotations

import numpy as np

from .chunked_problem import ChunkedProblem
from .mlp import MLP

__all__ = ["INPUTS", "INPUT_CLIP", "JointResidualProblem", "ResidualProblem", "features", "input_scaling",
           "joint_residual", "residual"]

#: Scaled inputs are clipped to ±this (1: the training range; 1.25: a quarter beyond it).
INPUT_CLIP = 1.25
#: Half-widths below this count as a feature the data do not move.
_STILL = 1e-9


#: what the network sees: each joint its own velocity (one small network per joint, a
#: friction law), all joints' velocities, or the whole state (one network for all joints)
INPUTS = ("joint", "velocity", "state")


def features(q: np.ndarray, qd: np.ndarray, inputs: str = "state", joints: np.ndarray | None = None) -> np.ndarray:
    """``[sin q, cos q, q̇]`` (N, 3n) for ``"state"``, ``q̇`` (N, n) for ``"velocity"``, the
    velocities of ``joints`` (N, m) for ``"joint"``, from q, q̇ (N, n)."""
    if inputs == "state":
        return np.hstack([np.sin(q), np.cos(q), qd])
    return np.array(qd if inputs == "velocity" else qd[:, joints], dtype=float)


def joint_residual(net: MLP, w: np.ndarray, x: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """One network per joint: ``r_b = β_b tanh(MLP(w_b, x_b))``, (N, m) N·m, for the weights
    w (m, P), scaled inputs x (N, m) (joint b's own velocity in column b), bounds β (m,)."""
    return np.column_stack([bound[b] * np.tanh(net.forward(w[b], x[:, b:b + 1]).y[:, 0])
                            for b in range(len(bound))])


def input_scaling(raw: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Centre ``c`` and inverse half-width ``1/h`` (d,) of the features ``raw`` (N, d):
    the midpoint and half the range over the samples; q̇ (the last n) centred on 0, its
    half-width max |q̇|; 0 as the inverse half-width of a feature that does not move."""
    low, high = raw.min(axis=0), raw.max(axis=0)
    centre, half = 0.5 * (low + high), 0.5 * (high - low)
    centre[-n:] = 0.0
    half[-n:] = np.abs(raw[:, -n:]).max(axis=0)
    inverse = np.where(half > _STILL, 1.0 / np.maximum(half, _STILL), 0.0)
    return centre, inverse


def scaled_inputs(raw: np.ndarray, centre: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    """The network's inputs ``clip((raw − c)/h, −L, L)``, (N, d)."""
    return np.clip((raw - centre) * inverse, -INPUT_CLIP, INPUT_CLIP)


def residual(net: MLP, w: np.ndarray, x: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """``β ⊙ tanh(MLP(w, x))``, (N, m) N·m, for scaled inputs x (N, d) and bounds β (m,)."""
    return bound * np.tanh(net.forward(w, x).y)


class ResidualProblem(ChunkedProblem):
    """The residual network's fit as one least-squares problem (B = 1) for robodyn's LM.

    Parameters
    ----------
    net : MLP
        d inputs, m outputs.
    x : ndarray, shape (K, d)
        Scaled inputs.
    target : ndarray, shape (K, m)
        The torque the rigid-body model leaves, N·m.
    bound, sigma : ndarray, shape (m,)
        Output bounds β and the joints' target scales σ, N·m.
    decay : float
        Weight decay: adds ``decay · mean(w²)`` to the loss (0: none).
    chunk_size : int
        Samples per chunk of the Jacobian (memory bound: chunk·m·P floats).
    """

    def __init__(self, net: MLP, x: np.ndarray, target: np.ndarray, bound: np.ndarray, sigma: np.ndarray,
                 decay: float = 0.0, chunk_size: int = 2000):
        self.net, self.x, self.target = net, x, target
        self.bound, self.sigma = bound, sigma
        self.n_params = net.n_params
        self.parts = self._chunk_rows(len(x), chunk_size)
        self.count = len(x) * target.shape[1]
        self.decayed = np.arange(self.n_params)
        self.ridge = float(decay) * self.count / self.n_params  # per weight, in sums of squares

    def residuals(self, w: np.ndarray, part: slice, jacobian: bool):
        """Scaled residuals (k, m) of the rows ``part`` and, with ``jacobian``, J (k, m, P)."""
        fwd = self.net.forward(w, self.x[part])
        t = np.tanh(fwd.y)
        e = (self.bound * t - self.target[part]) / self.sigma
        if not jacobian:
            return e, None
        k, m = e.shape
        u = np.zeros((k, m, m))
        u[:, np.arange(m), np.arange(m)] = (self.bound / self.sigma) * (1.0 - t * t)
        return e, self.net.pullback(w, fwd, u)

    def _penalty(self, w: np.ndarray) -> float:
        return self.ridge * float(w @ w)


class JointResidualProblem:
    """One network per joint, ``r_b(q̇_b)``: B = m independent problems for robodyn's batched
    LM (each joint its own damping, stop and early stopping), same loss as
    :class:`ResidualProblem` per joint.

    Parameters are those of :class:`ResidualProblem`, with ``net`` of 1 input and 1 output
    and ``x`` (K, m) holding joint b's scaled velocity in column b.
    """

    def __init__(self, net: MLP, x: np.ndarray, target: np.ndarray, bound: np.ndarray, sigma: np.ndarray,
                 decay: float = 0.0, chunk_size: int = 2000):
        self.problems = [ResidualProblem(net, x[:, b:b + 1], target[:, b:b + 1], bound[b:b + 1], sigma[b:b + 1],
                                         decay, chunk_size) for b in range(target.shape[1])]
        self.n_problems, self.n_params = len(self.problems), net.n_params

    def loss(self, w: np.ndarray) -> np.ndarray:
        return np.concatenate([p.loss(w[b:b + 1]) for b, p in enumerate(self.problems)])

    def normal_equations(self, w: np.ndarray):
        parts = [p.normal_equations(w[b:b + 1]) for b, p in enumerate(self.problems)]
        return tuple(np.concatenate(a) for a in zip(*parts))
