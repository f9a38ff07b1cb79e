"""The dense network's derivatives against central finite differences.

Units: none (dimensionless network inputs and outputs); joint features from q in rad.
"""

from __future__ import annotations

import numpy as np
import pytest

from robodyn.errors import SettingsError
from robodyn.models.mlp import MLP, joint_features

#: central differences of smooth functions at h = 1e-6 are good to about 1e-9 here
H = 1e-6
TOL = 1e-7


def _network(activation: str, sizes=(4, 6, 5, 3), seed=0):
    rng = np.random.default_rng(seed)
    net = MLP(sizes, activation)
    w = net.initial_weights(rng, output_scale=1.0) + 0.2 * rng.standard_normal(net.n_params)
    return net, w, rng


def _central(f, x, h=H):
    """∂f/∂x by central differences, stacked on a last axis: f (…), x (N, d) -> (…, d)."""
    columns = []
    for j in range(x.shape[1]):
        e = np.zeros_like(x)
        e[:, j] = h
        columns.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(columns, axis=-1)


@pytest.mark.parametrize("activation", ["tanh", "softplus"])
def test_input_jacobian_and_hessian_match_central_differences(activation):
    net, w, rng = _network(activation)
    x = rng.standard_normal((9, net.n_in))
    J = net.input_jacobian(w, x)
    assert J.shape == (9, 3, 4)
    np.testing.assert_allclose(J, _central(lambda z: net.forward(w, z).y, x), atol=TOL)
    Hs = net.input_hessian(w, x)
    assert Hs.shape == (9, 3, 4, 4)
    np.testing.assert_allclose(Hs, _central(lambda z: net.input_jacobian(w, z), x), atol=TOL)
    np.testing.assert_allclose(Hs, Hs.transpose(0, 1, 3, 2), atol=1e-12)  # a Hessian is symmetric


def test_forward_tangents_are_the_jacobian_applied_to_the_seeds():
    net, w, rng = _network("tanh")
    x = rng.standard_normal((5, net.n_in))
    seeds = rng.standard_normal((5, 2, net.n_in))
    dy = net.forward(w, x, seeds).dy
    np.testing.assert_allclose(dy, np.einsum("nmi,nki->nkm", net.input_jacobian(w, x), seeds), atol=1e-12)


@pytest.mark.parametrize("which", ["u", "v", "both"])
@pytest.mark.parametrize("activation", ["tanh", "softplus"])
def test_weight_jacobian_of_outputs_and_tangents_matches_central_differences(activation, which):
    """The pullback is the exact gradient of s_r = u_r·y + Σ_k v_rk·ẏ_k (mixed second
    derivatives ∂²y/∂x∂w included)."""
    net, w, rng = _network(activation)
    N, R, d = 6, 3, 2
    x = rng.standard_normal((N, net.n_in))
    seeds = rng.standard_normal((N, d, net.n_in))
    u = rng.standard_normal((N, R, net.n_out)) if which != "v" else None
    v = rng.standard_normal((N, R, d, net.n_out)) if which != "u" else None

    def s(weights):
        fwd = net.forward(weights, x, seeds)
        total = np.zeros((N, R))
        if u is not None:
            total += np.einsum("nrm,nm->nr", u, fwd.y)
        if v is not None:
            total += np.einsum("nrdm,ndm->nr", v, fwd.dy)
        return total

    G = net.pullback(w, net.forward(w, x, seeds if v is not None else None), u, v)
    assert G.shape == (N, R, net.n_params)
    numeric = np.stack([(s(w + H * e) - s(w - H * e)) / (2 * H) for e in np.eye(net.n_params)], axis=-1)
    np.testing.assert_allclose(G, numeric, atol=1e-6 * max(1.0, np.abs(G).max()))


def test_pullback_writes_into_a_view_of_a_wider_jacobian():
    net, w, rng = _network("tanh", sizes=(3, 4, 2))
    x = rng.standard_normal((4, 3))
    u = rng.standard_normal((4, 2, 2))
    wide = np.zeros((4, 2, net.n_params + 5))
    net.pullback(w, net.forward(w, x), u, out=wide[:, :, 3:3 + net.n_params])
    np.testing.assert_array_equal(wide[:, :, 3:3 + net.n_params], net.pullback(w, net.forward(w, x), u))
    assert not wide[:, :, :3].any() and not wide[:, :, 3 + net.n_params:].any()


@pytest.mark.parametrize("kind", ["trig", "raw"])
def test_joint_feature_derivatives_match_central_differences(kind):
    rng = np.random.default_rng(3)
    q = rng.uniform(-3, 3, (7, 3))
    offset, scale = np.array([0.1, -0.2, 0.3]), np.array([1.5, 2.0, 0.7])
    x, dx = joint_features(q, kind, offset, scale)
    assert x.shape == (7, 6 if kind == "trig" else 3)
    numeric = _central(lambda z: joint_features(z, kind, offset, scale)[0], q)  # (N, d_x, n)
    np.testing.assert_allclose(dx, numeric.transpose(0, 2, 1), atol=TOL)


def test_weights_are_seeded_and_the_layout_is_per_layer():
    net = MLP((3, 4, 2))
    assert net.n_params == 3 * 4 + 4 + 4 * 2 + 2
    a = net.initial_weights(np.random.default_rng(1))
    np.testing.assert_array_equal(a, net.initial_weights(np.random.default_rng(1)))
    (W1, b1), (W2, b2) = net.layers(a)
    assert W1.shape == (4, 3) and b1.shape == (4,) and W2.shape == (2, 4) and not b2.any()


@pytest.mark.parametrize("sizes, activation, word", [((3,), "tanh", "sizes"), ((3, 0, 1), "tanh", "sizes"),
                                                     ((3, 2), "relu", "activation")])
def test_bad_networks_are_refused_by_name(sizes, activation, word):
    with pytest.raises(SettingsError, match=word):
        MLP(sizes, activation)
