"""Dense networks with exact derivatives, for models whose physics needs them.

Units: none. A network maps dimensionless inputs (joint features, :func:`joint_features`)
to dimensionless outputs; the models scale them into SI units.

:class:`MLP` is a dense multilayer perceptron ``y = W_L σ(… σ(W_1 x + b_1) …) + b_L``
(linear output layer) that gives, besides ``y``:

- input tangents: for seeds ``ẋ_k`` (directions k = 1 … d in input space) the output
  derivatives ``ẏ_k = (∂y/∂x) ẋ_k``, by forward propagation (:meth:`MLP.forward`); with
  ``ẋ_k = ∂x/∂q_k`` these are ``∂y/∂q_k``, the derivatives a Lagrangian model needs for
  its Coriolis terms and its gravity ``∂V/∂q``;
- the input Jacobian and Hessian (:meth:`MLP.input_jacobian`, :meth:`MLP.input_hessian`);
- weight Jacobians by a pullback (:meth:`MLP.pullback`): for per-sample cotangents
  ``u_r`` on y and ``v_rk`` on the tangents ẏ_k (r = 1 … R rows per sample), the gradient
  of ``s_r = u_r·y + Σ_k v_rk·ẏ_k`` with respect to every weight, (N, R, P). This is the
  exact Jacobian of any residual that depends on y and on its input derivatives (it
  needs the mixed second derivatives ∂²y/∂x∂w, obtained here by propagating the
  tangents back with σ''), for all R rows of a sample in one vectorised pass.

The recursion, for a hidden layer ``z = W h + b``, ``h⁺ = σ(z)``, tangents
``ż_k = W ḣ_k``, ``ḣ⁺_k = σ'(z) ż_k``: given ``ζ = ∂s/∂z`` and ``ζ̇_k = ∂s/∂ż_k``,
``∂s/∂W = ζ hᵀ + Σ_k ζ̇_k ḣ_kᵀ``, ``∂s/∂b = ζ``, and one layer down ``∂s/∂h = Wᵀζ``,
``∂s/∂ḣ_k = Wᵀζ̇_k``, ``∂s/∂z⁻ = σ'(z⁻) ∂s/∂h + σ''(z⁻) Σ_k ż⁻_k ∂s/∂ḣ_k``,
``∂s/∂ż⁻_k = σ'(z⁻) ∂s/∂ḣ_k``. ``tests/test_mlp.py`` checks every derivative against
central finite differences.

Weights are one flat vector: per layer ``W`` (out, in) row-major, then ``b`` (out,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError

__all__ = ["ACTIVATIONS", "FEATURES", "MLP", "MLPForward", "joint_features"]


def _tanh(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = np.tanh(z)
    d1 = 1.0 - a * a
    return a, d1, -2.0 * a * d1


def _softplus(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = np.logaddexp(0.0, z)
    d1 = 0.5 * (1.0 + np.tanh(0.5 * z))  # the logistic function, without overflow
    return a, d1, d1 * (1.0 - d1)


#: hidden activations by name -> σ(z), σ'(z), σ''(z)
ACTIVATIONS = {"tanh": _tanh, "softplus": _softplus}
#: joint feature maps (see :func:`joint_features`)
FEATURES = ("trig", "raw")


def joint_features(q: np.ndarray, kind: str, offset: np.ndarray | None = None,
                   scale: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Network inputs from joint positions and their derivatives.

    Parameters
    ----------
    q : ndarray, shape (N, n)
        Joint positions, rad.
    kind : {"trig", "raw"}
        ``"trig"``: ``x = [sin q, cos q]`` (2n), periodic in every joint, as a revolute
        joint is; ``"raw"``: ``x = (q − offset) / scale`` (n).

    Returns
    -------
    x : ndarray, shape (N, d_x)
    dx : ndarray, shape (N, n, d_x)
        ``dx[:, k] = ∂x/∂q_k``: the tangent seeds that make :meth:`MLP.forward` give ∂y/∂q.
    """
    N, n = q.shape
    if kind == "trig":
        s, c = np.sin(q), np.cos(q)
        dx = np.zeros((N, n, 2 * n))
        k = np.arange(n)
        dx[:, k, k] = c
        dx[:, k, n + k] = -s
        return np.hstack([s, c]), dx
    x = (q - offset) / scale
    return x, np.broadcast_to(np.diag(1.0 / scale), (N, n, n))


@dataclass
class MLPForward:
    """A forward pass: output ``y`` (N, m), output tangents ``dy`` (N, d, m) or None, and
    what :meth:`MLP.pullback` needs (layer inputs, their tangents, σ' and σ'')."""

    y: np.ndarray
    dy: np.ndarray | None
    inputs: list[np.ndarray]
    tangents: list[np.ndarray | None]
    slopes: list[np.ndarray]
    curvatures: list[np.ndarray]
    pre_tangents: list[np.ndarray | None]


class MLP:
    """A dense network ``sizes[0] → sizes[1] → … → sizes[-1]``, hidden layers ``activation``,
    linear output layer.

    Parameters
    ----------
    sizes : tuple of int
        Input width, hidden widths, output width (at least input and output).
    activation : {"tanh", "softplus"}
    """

    def __init__(self, sizes: tuple[int, ...], activation: str = "tanh"):
        sizes = tuple(int(s) for s in sizes)
        if len(sizes) < 2 or min(sizes) < 1:
            raise SettingsError(f"an MLP needs an input and an output width >= 1, got sizes={sizes}")
        if activation not in ACTIVATIONS:
            raise SettingsError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
        self.sizes = sizes
        self.activation = activation
        self._sigma = ACTIVATIONS[activation]
        self._slices: list[tuple[slice, slice]] = []
        start = 0
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            w_end = start + fan_in * fan_out
            self._slices.append((slice(start, w_end), slice(w_end, w_end + fan_out)))
            start = w_end + fan_out
        self.n_params = start

    @property
    def n_in(self) -> int:
        return self.sizes[0]

    @property
    def n_out(self) -> int:
        return self.sizes[-1]

    def layers(self, w: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """``(W (out, in), b (out,))`` per layer, views of ``w`` (P,)."""
        return [(w[ws].reshape(fo, fi), w[bs])
                for (ws, bs), fi, fo in zip(self._slices, self.sizes[:-1], self.sizes[1:])]

    def initial_weights(self, rng: np.random.Generator, output_scale: float = 1.0) -> np.ndarray:
        """Random weights: hidden layers LeCun-normal (std 1/√fan_in) with biases uniform in
        ±1 (the units' centres spread over the inputs' range); the output layer's weights
        LeCun-normal times ``output_scale``, its biases zero."""
        w = np.empty(self.n_params)
        last = len(self._slices) - 1
        for index, ((ws, bs), fi, fo) in enumerate(zip(self._slices, self.sizes[:-1], self.sizes[1:])):
            scale = output_scale if index == last else 1.0
            w[ws] = rng.standard_normal(fi * fo) * scale / np.sqrt(fi)
            w[bs] = 0.0 if index == last else rng.uniform(-1.0, 1.0, fo)
        return w

    # -- forward ---------------------------------------------------------------------------
    def forward(self, w: np.ndarray, x: np.ndarray, dx: np.ndarray | None = None) -> MLPForward:
        """Outputs at ``x`` (N, n_in) and, with seeds ``dx`` (N, d, n_in), the output tangents
        ``dy`` (N, d, m), ``dy[:, k] = (∂y/∂x) dx[:, k]``."""
        h, dh = x, dx
        inputs, tangents, slopes, curvatures, pre_tangents = [], [], [], [], []
        layers = self.layers(w)
        for index, (W, b) in enumerate(layers):
            inputs.append(h)
            tangents.append(dh)
            z = h @ W.T + b
            dz = None if dh is None else dh @ W.T
            if index == len(layers) - 1:
                return MLPForward(z, dz, inputs, tangents, slopes, curvatures, pre_tangents)
            h, d1, d2 = self._sigma(z)
            slopes.append(d1)
            curvatures.append(d2)
            pre_tangents.append(dz)
            dh = None if dz is None else dz * d1[:, None, :]
        raise AssertionError("unreachable")

    def input_jacobian(self, w: np.ndarray, x: np.ndarray) -> np.ndarray:
        """∂y/∂x, (N, m, n_in)."""
        seeds = np.broadcast_to(np.eye(self.n_in), (len(x), self.n_in, self.n_in))
        return self.forward(w, x, seeds).dy.transpose(0, 2, 1)

    def input_hessian(self, w: np.ndarray, x: np.ndarray) -> np.ndarray:
        """∂²y/∂x², (N, m, n_in, n_in), by second-order forward propagation:
        ``z̈_jk = W ḧ_jk``, ``ḧ⁺_jk = σ''(z) ż_j ż_k + σ'(z) z̈_jk``."""
        N, d = len(x), self.n_in
        h, dh, ddh = x, np.broadcast_to(np.eye(d), (N, d, d)), np.zeros((N, d, d, d))
        layers = self.layers(w)
        for index, (W, b) in enumerate(layers):
            z, dz, ddz = h @ W.T + b, dh @ W.T, ddh @ W.T
            if index == len(layers) - 1:
                return ddz.transpose(0, 3, 1, 2)
            h, d1, d2 = self._sigma(z)
            ddh = d2[:, None, None, :] * dz[:, :, None, :] * dz[:, None, :, :] + d1[:, None, None, :] * ddz
            dh = d1[:, None, :] * dz
        raise AssertionError("unreachable")

    # -- weight Jacobians ------------------------------------------------------------------------
    def pullback(self, w: np.ndarray, fwd: MLPForward, u: np.ndarray | None,
                 v: np.ndarray | None = None, out: np.ndarray | None = None) -> np.ndarray:
        """∂s_r/∂w for ``s_r = u_r·y + Σ_k v_rk·dy_k`` at the forward pass ``fwd``.

        Parameters
        ----------
        u : ndarray, shape (N, R, m), or None (zero)
            Cotangents on the outputs.
        v : ndarray, shape (N, R, d, m), or None (zero)
            Cotangents on the output tangents (``fwd`` must then hold tangents).
        out : ndarray, shape (N, R, P), optional
            Written in place (may be a view into a wider Jacobian, columns contiguous).

        Returns
        -------
        ndarray, shape (N, R, P)

        Notes
        -----
        Value and tangent cotangents travel stacked, ``A = [ζ; ζ̇_1 … ζ̇_d]`` (N, R, 1+d, ·),
        against the stacked layer inputs ``[h; ḣ_1 … ḣ_d]`` (N, 1+d, ·): each layer's weight
        gradient is then one batched product written straight into ``out`` (measured 15×
        faster than forming the outer products and the tangent sum apart).
        """
        if u is None and v is None:
            raise SettingsError("pullback needs u or v")
        N, R = (u if u is not None else v).shape[:2]
        m = self.n_out
        if v is None:
            A = u[:, :, None, :]
        else:
            A = np.empty((N, R, 1 + v.shape[2], m))
            A[:, :, 0] = 0.0 if u is None else u
            A[:, :, 1:] = v
        if out is None:
            out = np.empty((N, R, self.n_params))
        layers = self.layers(w)
        for index in range(len(layers) - 1, -1, -1):
            W, _ = layers[index]
            fo, fi = W.shape
            ws, bs = self._slices[index]
            h, dh = fwd.inputs[index], fwd.tangents[index]
            if v is None:
                stacked = h[:, None, :]
            else:
                stacked = np.empty((N, 1 + dh.shape[1], fi))
                stacked[:, 0] = h
                stacked[:, 1:] = dh
            block = out[:, :, ws].reshape(N, R, fo, fi)  # a view: the split axis is contiguous
            np.matmul(A.transpose(0, 1, 3, 2), stacked[:, None], out=block)
            out[:, :, bs] = A[:, :, 0]
            if index == 0:
                break
            d1, d2 = fwd.slopes[index - 1], fwd.curvatures[index - 1]
            G = A @ W  # (N, R, 1+d, fi): ∂s/∂h and ∂s/∂ḣ_k
            A = G * d1[:, None, None, :]
            if v is not None:
                A[:, :, 0] += d2[:, None, :] * np.einsum("nrdi,ndi->nri", G[:, :, 1:], fwd.pre_tangents[index - 1])
        return out
