"""The paper's structured network, batched over joints, with its analytic Jacobian.

For joint i (one network per joint, all joints evaluated as one batch)::

    y_i(k) = Σ_j f_ij(x(k)) · u_j(k) + g_i(z(k))

where every ``f_ij`` and ``g_i`` is a small multilayer perceptron: hidden layer(s) of
sigmoidal neurons followed by one linear neuron (paper, eqs. 15–16). ``x`` are the
inputs of the matrix elements (q(k)), ``z`` the inputs of the bias term ([q(k), q(k−1)]).

This module knows nothing about robots or units: it maps arrays to arrays. Parameters of
all joints are one array ``w`` of shape (B, P), B = number of joints (networks), laid out
per joint as ``[f_i1 | f_i2 | … | f_in | g_i]`` and, inside each sub-network, layer by
layer ``W_1 (h_1×d), b_1 (h_1), …, W_L, b_L, c (h_L), d (1)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError
from ._kernels import one_layer_jacobian

__all__ = ["ACTIVATIONS", "Activation", "ForwardState", "NetworkInputs", "StructuredNetwork",
           "subnet_param_count"]


@dataclass(frozen=True)
class Activation:
    """A sigmoidal activation: its function, its derivative expressed through its output,
    and its active input range (where it is not saturated, for Nguyen–Widrow)."""

    name: str
    active_range: float
    #: y = tanh(input_gain · x): 1/2 for the bipolar sigmoid 2/(1 + e^-x) − 1 = tanh(x/2)
    input_gain: float = 1.0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        # the paper's eq. (15) with its lost "2" restored is tanh(x/2)
        return np.tanh(self.input_gain * x)

    def derivative_from_output(self, y: np.ndarray, coefficient=1.0) -> np.ndarray:
        """``coefficient · dy/dx = coefficient · input_gain · (1 − y²)`` from the output y
        (*G, h, N), in three passes; ``coefficient`` is a scalar or (*G, h) (the next
        layer's weights, folded in here to save a pass)."""
        d = np.multiply(y, y)
        np.subtract(1.0, d, out=d)
        d *= self.input_gain * (np.asarray(coefficient)[..., None] if np.ndim(coefficient) else coefficient)
        return d


ACTIVATIONS = {
    "bipolar": Activation("bipolar", active_range=4.0, input_gain=0.5),
    "tanh": Activation("tanh", active_range=2.0, input_gain=1.0),
}


def subnet_param_count(n_inputs: int, hidden: tuple[int, ...]) -> int:
    """Weights and biases of one sub-network with ``n_inputs`` inputs, hidden widths ``hidden``
    and one linear output neuron."""
    count, fan_in = 0, n_inputs
    for width in hidden:
        count += width * (fan_in + 1)
        fan_in = width
    return count + fan_in + 1


class _SubnetLayout:
    """Slices of one sub-network's parameters inside its flat block."""

    def __init__(self, n_inputs: int, hidden: tuple[int, ...]):
        self.n_inputs = n_inputs
        self.hidden = hidden
        self.layers: list[tuple[slice, slice, tuple[int, int]]] = []
        offset, fan_in = 0, n_inputs
        for width in hidden:
            w_slice = slice(offset, offset + width * fan_in)
            offset += width * fan_in
            b_slice = slice(offset, offset + width)
            offset += width
            self.layers.append((w_slice, b_slice, (width, fan_in)))
            fan_in = width
        self.out_w = slice(offset, offset + fan_in)
        self.out_b = slice(offset + fan_in, offset + fan_in + 1)
        self.size = offset + fan_in + 1


def _mlp_forward(theta: np.ndarray, x1: np.ndarray, layout: _SubnetLayout, act: Activation):
    """Evaluate a stack of sub-networks that share the input.

    Arrays are feature-major, samples last and contiguous, so that every elementwise pass
    runs over long rows of samples.

    theta : (*G, p) parameters (any leading group shape); x1 : (d + 1, N) shared inputs
    with a last row of ones (the bias input).
    Returns the outputs (*G, N) and the hidden activations [(*G, h_l, N)] for the Jacobian.
    """
    groups = theta.shape[:-1]
    activations = []
    a1 = x1
    for index, (w_slice, b_slice, (width, fan_in)) in enumerate(layout.layers):
        # [W | b] @ [a; 1] as one product, the activation's input gain folded into the
        # (small) weights and tanh taken in place: two passes over (*G, h, N), not four.
        weights = np.concatenate([theta[..., w_slice].reshape(groups + (width, fan_in)),
                                  theta[..., b_slice, None]], axis=-1)
        weights *= act.input_gain
        if index == 0:  # the input is shared by every group: one 2-D product for all of them
            pre = (weights.reshape(-1, fan_in + 1) @ a1).reshape(groups + (width, a1.shape[-1]))
        else:
            a1 = np.concatenate([a1, np.ones(a1.shape[:-2] + (1, a1.shape[-1]))], axis=-2)
            pre = np.matmul(weights, a1)
        a1 = np.tanh(pre, out=pre)
        activations.append(a1)
    out = np.matmul(theta[..., None, layout.out_w], a1)[..., 0, :] + theta[..., layout.out_b]
    return out, activations


def _mlp_jacobian_into(dest: np.ndarray, theta, x_t, layout, act, activations, gain=None) -> None:
    """Fill ``dest`` (*G, p, N), possibly a strided view, with gain·∂(output)/∂theta.

    Back-propagation of each sub-network's scalar output; ``gain`` (*G, N) multiplies the
    whole Jacobian (the u_j of the structured sum), folded into the deltas so that no extra
    pass over the Jacobian is needed.
    """
    groups = theta.shape[:-1]
    top = activations[-1]
    if gain is None:
        dest[..., layout.out_w, :] = top
        dest[..., layout.out_b, :] = 1.0
    else:
        np.multiply(top, gain[..., None, :], out=dest[..., layout.out_w, :])
        dest[..., layout.out_b, :] = gain[..., None, :]
    # delta: gain·∂out/∂(pre-activation) of the current layer, (*G, h_l, N)
    delta = act.derivative_from_output(top, theta[..., layout.out_w])
    if gain is not None:
        delta *= gain[..., None, :]
    for index in range(len(layout.layers) - 1, -1, -1):
        w_slice, b_slice, shape = layout.layers[index]
        below = activations[index - 1] if index > 0 else x_t
        target = dest[..., w_slice, :].reshape(dest.shape[:-2] + shape + dest.shape[-1:])
        np.multiply(delta[..., :, None, :], below[..., None, :, :], out=target)
        dest[..., b_slice, :] = delta
        if index > 0:
            weights = theta[..., w_slice].reshape(groups + shape)
            back = np.matmul(np.swapaxes(weights, -1, -2), delta)
            delta = back * act.derivative_from_output(activations[index - 1])


@dataclass(frozen=True)
class NetworkInputs:
    """A network's inputs, feature-major (samples last and contiguous), prepared once.

    x1 : (n_x + 1, N), xᵀ with a last row of ones; z1 : (n_z + 1, N) likewise; u : (n_u, N).
    """

    x1: np.ndarray
    z1: np.ndarray
    u: np.ndarray

    @classmethod
    def from_samples(cls, x: np.ndarray, z: np.ndarray, u: np.ndarray) -> "NetworkInputs":
        """From sample-major x (N, n_x), z (N, n_z), u (N, n_u)."""
        def with_ones(a: np.ndarray) -> np.ndarray:
            out = np.ones((a.shape[1] + 1, a.shape[0]))
            out[:-1] = a.T
            return out

        return cls(with_ones(np.asarray(x, dtype=float)), with_ones(np.asarray(z, dtype=float)),
                   np.ascontiguousarray(np.asarray(u, dtype=float).T))


@dataclass(frozen=True)
class ForwardState:
    """One evaluation of networks ``rows``: outputs y (b, N) and the hidden activations of
    the f sub-networks [(b, n_u, h_l, N)] and of g [(b, h_l, N)], per layer."""

    rows: np.ndarray
    y: np.ndarray
    f_acts: list
    g_acts: list

    def select(self, positions: np.ndarray) -> "ForwardState":
        """The state of the networks at ``positions`` of ``rows`` (copies)."""
        return ForwardState(self.rows[positions], self.y[positions],
                            [a[positions] for a in self.f_acts], [a[positions] for a in self.g_acts])


class StructuredNetwork:
    """``y_i = Σ_j f_ij(x) u_j + g_i(z)`` for i = 1…B, with B = n_out networks.

    Parameters
    ----------
    n_out : int
        Number of networks (joints), B.
    n_u : int
        Number of multiplied inputs u_j (n: one f_ij per j).
    n_x : int
        Inputs of each f_ij.
    n_z : int
        Inputs of each g_i.
    hidden : tuple of int
        Widths of the hidden layers of every sub-network (paper: ``(2,)``).
    activation : {"bipolar", "tanh"}
        Hidden-layer activation (paper: bipolar sigmoid).
    """

    def __init__(self, n_out: int, n_u: int, n_x: int, n_z: int,
                 hidden: tuple[int, ...] = (2,), activation: str = "bipolar"):
        if activation not in ACTIVATIONS:
            raise SettingsError(f"unknown activation {activation!r}; choose one of {sorted(ACTIVATIONS)}")
        hidden = tuple(int(h) for h in hidden)
        if not hidden or min(hidden) < 1:
            raise SettingsError(f"hidden must list at least one positive layer width, got {hidden}")
        self.n_out, self.n_u, self.n_x, self.n_z = n_out, n_u, n_x, n_z
        self.hidden = hidden
        self.activation = ACTIVATIONS[activation]
        self.f_layout = _SubnetLayout(n_x, hidden)
        self.g_layout = _SubnetLayout(n_z, hidden)
        self.f_size = self.f_layout.size
        self.n_params = n_u * self.f_size + self.g_layout.size

    # -- parameter views ------------------------------------------------------------------
    def _split(self, w: np.ndarray, rows=slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """f parameters as (b, n_u, p_f) and g parameters as (b, p_g) of networks ``rows``
        (a slice or index array)."""
        if w.shape != (self.n_out, self.n_params):
            raise SettingsError(f"weights must have shape ({self.n_out}, {self.n_params}), got {w.shape}")
        w = w[rows]
        theta_f = w[:, : self.n_u * self.f_size].reshape(w.shape[0], self.n_u, self.f_size)
        theta_g = w[:, self.n_u * self.f_size:]
        return theta_f, theta_g

    def _rows(self, rows) -> np.ndarray:
        if rows is None:
            return np.arange(self.n_out)
        rows = np.array(rows, dtype=np.intp)  # a copy: a ForwardState must not see later changes
        listed = rows.tolist() if rows.ndim == 1 else None  # a few indices: Python's min/max are quicker
        if listed is None or (listed and (min(listed) < 0 or max(listed) >= self.n_out)):
            raise SettingsError(f"rows must be indices of networks 0..{self.n_out - 1}, got {rows}")
        return rows

    # -- evaluation -----------------------------------------------------------------------
    def components(self, w: np.ndarray, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The sub-network outputs.

        Returns
        -------
        F : ndarray, shape (N, B, n_u)
            ``F[k, i, j] = f_ij(x(k))``.
        g : ndarray, shape (N, B)
            ``g[k, i] = g_i(z(k))``.
        """
        theta_f, theta_g = self._split(w)
        inputs = self.inputs(x, z, np.zeros((x.shape[0], 0)))
        f_out, _ = _mlp_forward(theta_f, inputs.x1, self.f_layout, self.activation)
        g_out, _ = _mlp_forward(theta_g, inputs.z1, self.g_layout, self.activation)
        return f_out.transpose(2, 0, 1), g_out.T

    def inputs(self, x: np.ndarray, z: np.ndarray, u: np.ndarray) -> "NetworkInputs":
        """x (N, n_x), z (N, n_z), u (N, n_u) laid out once as the kernels want them."""
        return NetworkInputs.from_samples(x, z, u)

    def evaluate(self, w: np.ndarray, inputs: "NetworkInputs", rows=None) -> "ForwardState":
        """The outputs of networks ``rows`` (default all) and the hidden activations a
        Jacobian at the same weights can reuse (:meth:`jacobian`)."""
        rows = self._rows(rows)
        theta_f, theta_g = self._split(w, rows)
        f_out, f_acts = _mlp_forward(theta_f, inputs.x1, self.f_layout, self.activation)  # (b, n_u, N)
        g_out, g_acts = _mlp_forward(theta_g, inputs.z1, self.g_layout, self.activation)  # (b, N)
        y = np.einsum("ijk,jk->ik", f_out, inputs.u)  # Σ_j f_ij u_j
        y += g_out
        return ForwardState(rows, y, f_acts, g_acts)

    def forward(self, w: np.ndarray, x: np.ndarray, z: np.ndarray, u: np.ndarray, rows=None) -> np.ndarray:
        """Network outputs y (B, N) for inputs x (N, n_x), z (N, n_z), u (N, n_u).

        ``rows`` (indices, optional) evaluates only those networks: y is (len(rows), N).
        """
        return self.evaluate(w, self.inputs(x, z, u), rows).y

    def jacobian(self, w: np.ndarray, inputs: "NetworkInputs", state: "ForwardState",
                 spare_rows: int = 0) -> np.ndarray:
        """∂y/∂w of the networks ``state.rows`` at ``w``, analytic, from the activations of
        :meth:`evaluate` at the same ``w``.

        Returns a (b, P + spare_rows, N) array, contiguous in samples (what the normal
        equations want); ``spare_rows`` extra rows after the P parameter rows are left for
        the caller to fill (the residual, so that one matrix product gives JᵀJ, Jᵀe and eᵀe
        together).
        """
        theta_f, theta_g = self._split(w, state.rows)
        n_rows, n_samples = theta_g.shape[0], inputs.u.shape[1]
        jac_t = np.empty((n_rows, self.n_params + spare_rows, n_samples))
        kernel = one_layer_jacobian() if len(self.hidden) == 1 else None
        if kernel is not None:  # compiled (numba), equal bit for bit to the NumPy code below
            c = np.ascontiguousarray
            kernel(jac_t, c(theta_f), c(theta_g), c(inputs.x1[:-1]), c(inputs.z1[:-1]), c(inputs.u),
                   c(state.f_acts[0]), c(state.g_acts[0]), float(self.activation.input_gain))
            return jac_t
        n_f = self.n_u * self.f_size
        # the f rows of each joint, seen as (b, n_u, p_f, N): a view, no copy
        f_view = jac_t[:, :n_f].reshape(n_rows, self.n_u, self.f_size, n_samples)
        _mlp_jacobian_into(f_view, theta_f, inputs.x1[:-1], self.f_layout, self.activation,
                           state.f_acts, gain=inputs.u)
        _mlp_jacobian_into(jac_t[:, n_f:self.n_params], theta_g, inputs.z1[:-1], self.g_layout,
                           self.activation, state.g_acts)
        return jac_t

    def forward_and_jacobian(self, w, x, z, u, rows=None, spare_rows: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Outputs y (B, N) and their Jacobian ∂y/∂w (B, N, P), analytic.

        The Jacobian is returned as a transposed view of the (B, P + spare_rows, N) array
        of :meth:`jacobian`: ``jac.transpose(0, 2, 1)`` is that contiguous array. ``rows``
        (indices, optional) evaluates only those networks (B becomes len(rows)).
        """
        inputs = self.inputs(x, z, u)
        state = self.evaluate(w, inputs, rows)
        return state.y, self.jacobian(w, inputs, state, spare_rows).transpose(0, 2, 1)

    # -- initialisation -------------------------------------------------------------------
    def initial_weights(self, rng: np.random.Generator) -> np.ndarray:
        """Nguyen–Widrow initialisation of every sub-network, inputs assumed in [−1, 1].

        Each hidden layer of width h with fan-in d gets random weight directions of norm
        ``0.7·h^(1/d)`` scaled by half the activation's active input range, and biases
        uniform in ±that norm (Nguyen & Widrow 1990, as MATLAB's ``initnw``). Output neurons
        get weights and bias uniform in [−1, 1] (MATLAB's ``rands`` for linear layers).
        """
        theta_f = self._init_block(rng, self.f_layout, self.n_out * self.n_u)
        theta_g = self._init_block(rng, self.g_layout, self.n_out)
        return np.concatenate([theta_f.reshape(self.n_out, -1), theta_g], axis=1)

    def _init_block(self, rng, layout: _SubnetLayout, count: int) -> np.ndarray:
        theta = np.empty((count, layout.size))
        for w_slice, b_slice, (width, fan_in) in layout.layers:
            magnitude = 0.7 * width ** (1.0 / fan_in) * self.activation.active_range / 2.0
            directions = rng.normal(size=(count, width, fan_in))
            directions /= np.linalg.norm(directions, axis=2, keepdims=True)
            theta[:, w_slice] = (magnitude * directions).reshape(count, -1)
            theta[:, b_slice] = rng.uniform(-magnitude, magnitude, size=(count, width))
        theta[:, layout.out_w] = rng.uniform(-1.0, 1.0, size=(count, layout.out_w.stop - layout.out_w.start))
        theta[:, layout.out_b] = rng.uniform(-1.0, 1.0, size=(count, 1))
        return theta

    # -- scaling ----------------------------------------------------------------------------
    def fold_scaling(self, w, *, x_offset, x_scale, z_offset, z_scale, u_scale, y_offset, y_scale) -> np.ndarray:
        """Weights of the same structure that act on unscaled inputs and give unscaled outputs.

        With ``x_s = (x − x_offset)/x_scale`` (likewise z), ``u_s = u/u_scale`` and
        ``y = y_scale·y_s + y_offset``, the trained network on scaled signals equals the
        returned network on raw signals exactly: the first layers absorb the input affine
        maps, the output neurons absorb ``y_scale/u_scale_j`` and ``y_offset`` goes into
        g's output bias. This is why scaling does not change the paper's structure.

        ``x_*`` (n_x,), ``z_*`` (n_z,), ``u_scale`` (n_u,), ``y_*`` (B,).
        """
        folded = np.array(w, dtype=float)
        theta_f, theta_g = self._split(folded)
        B, n_u = self.n_out, self.n_u
        theta_f = theta_f.reshape(B * n_u, self.f_size)
        gain_f = (np.asarray(y_scale, dtype=float)[:, None] / np.asarray(u_scale, dtype=float)[None, :]).reshape(-1)
        self._fold_block(theta_f, self.f_layout, x_offset, x_scale, gain_f, np.zeros(B * n_u))
        self._fold_block(theta_g, self.g_layout, z_offset, z_scale,
                         np.asarray(y_scale, dtype=float), np.asarray(y_offset, dtype=float))
        folded[:, : n_u * self.f_size] = theta_f.reshape(B, -1)
        folded[:, n_u * self.f_size:] = theta_g
        return folded

    @staticmethod
    def _fold_block(theta, layout, offset, scale, out_gain, out_offset) -> None:
        """In place: first layer absorbs (x − offset)/scale; output becomes gain·out + offset.

        theta (G, p); offset, scale (d,); out_gain, out_offset (G,).
        """
        w_slice, b_slice, shape = layout.layers[0]
        weights = theta[:, w_slice].reshape((theta.shape[0],) + shape) / np.asarray(scale, dtype=float)
        theta[:, b_slice] -= np.einsum("ghd,d->gh", weights, np.asarray(offset, dtype=float))
        theta[:, w_slice] = weights.reshape(theta.shape[0], -1)
        theta[:, layout.out_w] *= out_gain[:, None]
        theta[:, layout.out_b] = theta[:, layout.out_b] * out_gain[:, None] + out_offset[:, None]
