"""The structured network: shapes, analytic Jacobian against finite differences, scaling fold."""

import numpy as np
import pytest

from robodyn.models.network import ACTIVATIONS, StructuredNetwork, subnet_param_count


def _inputs(rng, n_samples, n_x, n_z, n_u):
    return (rng.uniform(-1, 1, (n_samples, n_x)), rng.uniform(-1, 1, (n_samples, n_z)),
            rng.normal(size=(n_samples, n_u)))


def _fd_jacobian(net, w, x, z, u, eps=1e-6):
    jac = np.empty((net.n_out, x.shape[0], net.n_params))
    for p in range(net.n_params):
        wp, wm = w.copy(), w.copy()
        wp[:, p] += eps
        wm[:, p] -= eps
        jac[:, :, p] = (net.forward(wp, x, z, u) - net.forward(wm, x, z, u)) / (2 * eps)
    return jac


def test_paper_architecture_has_131_weights_per_joint():
    # 6 m_ij sub-networks on q(k): 2·(6+1) + 2 + 1 = 17 each; h_i on [q(k), q(k-1)]: 2·13 + 3 = 29.
    net = StructuredNetwork(6, 6, 6, 12, hidden=(2,))
    assert subnet_param_count(6, (2,)) == 17
    assert subnet_param_count(12, (2,)) == 29
    assert net.n_params == 6 * 17 + 29 == 131


@pytest.mark.parametrize("hidden,activation", [((2,), "bipolar"), ((4, 3), "bipolar"), ((3,), "tanh")])
def test_analytic_jacobian_matches_finite_differences(hidden, activation):
    rng = np.random.default_rng(1)
    net = StructuredNetwork(3, 3, 3, 6, hidden=hidden, activation=activation)
    w = net.initial_weights(rng)
    x, z, u = _inputs(rng, 17, 3, 6, 3)
    y, jac = net.forward_and_jacobian(w, x, z, u)
    np.testing.assert_allclose(y, net.forward(w, x, z, u), rtol=0, atol=1e-13)
    fd = _fd_jacobian(net, w, x, z, u)
    assert np.abs(jac - fd).max() < 1e-8 * max(1.0, np.abs(jac).max())


def test_forward_is_the_structured_sum():
    # y_i = sum_j f_ij(x) u_j + g_i(z), with f and g read from components().
    rng = np.random.default_rng(2)
    net = StructuredNetwork(2, 2, 2, 4)
    w = net.initial_weights(rng)
    x, z, u = _inputs(rng, 5, 2, 4, 2)
    F, g = net.components(w, x, z)
    expected = np.array([[F[k, i] @ u[k] + g[k, i] for k in range(5)] for i in range(2)])
    np.testing.assert_allclose(net.forward(w, x, z, u), expected, rtol=1e-14, atol=1e-14)
    # f does not depend on z, g does not depend on u
    F2, _ = net.components(w, x, z + 0.3)
    np.testing.assert_array_equal(F, F2)


def test_bipolar_sigmoid_is_the_papers_eq15():
    x = np.linspace(-6, 6, 101)
    act = ACTIVATIONS["bipolar"]
    np.testing.assert_allclose(act(x), 2.0 / (1.0 + np.exp(-x)) - 1.0, atol=1e-15)
    h = 1e-6
    np.testing.assert_allclose(act.derivative_from_output(act(x)), (act(x + h) - act(x - h)) / (2 * h), atol=1e-9)


def test_scaling_folds_into_a_network_of_the_same_structure():
    rng = np.random.default_rng(3)
    net = StructuredNetwork(3, 3, 3, 6, hidden=(2,))
    w = net.initial_weights(rng)
    q, q_prev, u = rng.normal(size=(20, 3)), rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    x_off, x_sc = rng.normal(size=3), rng.uniform(0.5, 2, 3)
    u_sc, y_off, y_sc = rng.uniform(0.5, 3, 3), rng.normal(size=3), rng.uniform(0.5, 2, 3)
    xs = (q - x_off) / x_sc
    zs = np.hstack([xs, (q_prev - x_off) / x_sc])
    y_scaled_path = y_sc[:, None] * net.forward(w, xs, zs, u / u_sc) + y_off[:, None]
    folded = net.fold_scaling(w, x_offset=x_off, x_scale=x_sc, z_offset=np.tile(x_off, 2),
                              z_scale=np.tile(x_sc, 2), u_scale=u_sc, y_offset=y_off, y_scale=y_sc)
    y_raw = net.forward(folded, q, np.hstack([q, q_prev]), u)
    np.testing.assert_allclose(y_raw, y_scaled_path, rtol=1e-12, atol=1e-12)
    assert folded.shape == w.shape


def test_nguyen_widrow_initialisation_is_seeded_and_sized():
    net = StructuredNetwork(6, 6, 6, 12)
    w1 = net.initial_weights(np.random.default_rng(7))
    w2 = net.initial_weights(np.random.default_rng(7))
    w3 = net.initial_weights(np.random.default_rng(8))
    np.testing.assert_array_equal(w1, w2)
    assert not np.array_equal(w1, w3)
    # first-layer weight rows of an f sub-network have norm 0.7·h^(1/d)·(active range / 2)
    first = w1[0, :12].reshape(2, 6)
    expected = 0.7 * 2 ** (1 / 6) * ACTIVATIONS["bipolar"].active_range / 2
    np.testing.assert_allclose(np.linalg.norm(first, axis=1), expected, rtol=1e-12)


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="activation"):
        StructuredNetwork(2, 2, 2, 4, activation="relu")
    with pytest.raises(ValueError, match="hidden"):
        StructuredNetwork(2, 2, 2, 4, hidden=())
    net = StructuredNetwork(2, 2, 2, 4)
    with pytest.raises(ValueError, match="shape"):
        net.forward(np.zeros((2, 3)), np.zeros((1, 2)), np.zeros((1, 4)), np.zeros((1, 2)))


def test_row_selection_equals_slicing_the_full_batch():
    from robodyn.models.problem import NetworkProblem

    rng = np.random.default_rng(5)
    net = StructuredNetwork(4, 4, 4, 8)
    w = net.initial_weights(rng)
    x, z, u = _inputs(rng, 23, 4, 8, 4)
    rows = np.array([3, 1])
    y_full, jac_full = net.forward_and_jacobian(w, x, z, u)
    y_rows, jac_rows = net.forward_and_jacobian(w, x, z, u, rows=rows)
    np.testing.assert_array_equal(y_rows, y_full[rows])
    np.testing.assert_array_equal(jac_rows, jac_full[rows])
    np.testing.assert_array_equal(net.forward(w, x, z, u, rows=rows), net.forward(w, x, z, u)[rows])
    problem = NetworkProblem(net, x, z, u, rng.normal(size=(4, 23)), chunk_size=10)
    full = problem.normal_equations(w)
    some = problem.normal_equations(w, rows=rows)
    for a, b in zip(full, some):
        np.testing.assert_array_equal(a[rows], b)
    np.testing.assert_array_equal(problem.loss(w, rows=rows), problem.loss(w)[rows])
    with pytest.raises(ValueError, match="rows"):
        net.forward(w, x, z, u, rows=[4])
