"""The compiled (numba) Jacobian kernel: equal bit for bit to the NumPy code it replaces."""

import numpy as np
import pytest

from robodyn.lm import LMSettings, levenberg_marquardt
from robodyn.models import _kernels
from robodyn.models.network import StructuredNetwork
from robodyn.models.problem import NetworkProblem
from robodyn.parallel import single_threaded_blas


def _case(rng, n_out, n_u, n_x, n_z, hidden, activation, n_samples):
    net = StructuredNetwork(n_out, n_u, n_x, n_z, hidden=hidden, activation=activation)
    w = net.initial_weights(rng) * rng.uniform(0.5, 2.0, size=(n_out, net.n_params))
    x = rng.uniform(-1, 1, (n_samples, n_x))
    z = rng.uniform(-1, 1, (n_samples, n_z))
    u = rng.normal(size=(n_samples, n_u))
    return net, w, net.inputs(x, z, u)


def _jacobian(net, w, inputs, rows, spare_rows, monkeypatch, numba_on):
    monkeypatch.setenv("ROBODYN_NUMBA", "1" if numba_on else "0")
    state = net.evaluate(w, inputs, rows)
    return net.jacobian(w, inputs, state, spare_rows=spare_rows)


@pytest.mark.parametrize(
    "n_out,n_u,n_x,n_z,hidden,activation,n_samples,rows",
    [
        (6, 6, 6, 12, (2,), "bipolar", 998, None),  # the paper's NIIM
        (3, 3, 3, 6, (3,), "tanh", 17, None),
        (4, 2, 5, 3, (1,), "bipolar", 1, [3, 0]),  # one sample, rows out of order
    ],
)
def test_compiled_jacobian_equals_numpy_bit_for_bit(monkeypatch, n_out, n_u, n_x, n_z, hidden,
                                                     activation, n_samples, rows):
    pytest.importorskip("numba")
    net, w, inputs = _case(np.random.default_rng(n_samples), n_out, n_u, n_x, n_z, hidden,
                           activation, n_samples)
    compiled = _jacobian(net, w, inputs, rows, 1, monkeypatch, numba_on=True)
    assert _kernels.one_layer_jacobian() is not None  # the compiled path really ran
    reference = _jacobian(net, w, inputs, rows, 1, monkeypatch, numba_on=False)
    P = net.n_params
    np.testing.assert_array_equal(compiled[:, :P], reference[:, :P])
    assert np.abs(reference[:, :P]).max() > 0.1  # not a comparison of zeros


def test_training_is_the_same_with_and_without_the_kernel(monkeypatch):
    pytest.importorskip("numba")
    rng = np.random.default_rng(11)
    net, w0, _ = _case(rng, 3, 3, 3, 6, (2,), "bipolar", 1)
    x, z, u = rng.uniform(-1, 1, (120, 3)), rng.uniform(-1, 1, (120, 6)), rng.normal(size=(120, 3))
    target = np.sin(x @ rng.normal(size=(3, 3))).T + (u * x).T
    results = []
    for numba_on in ("1", "0"):
        monkeypatch.setenv("ROBODYN_NUMBA", numba_on)
        problem = NetworkProblem(net, x, z, u, target, chunk_size=10**6)
        with single_threaded_blas():
            results.append(levenberg_marquardt(problem, w0, LMSettings(epochs=30)))
    compiled, reference = results
    np.testing.assert_array_equal(compiled.w, reference.w)
    np.testing.assert_array_equal(compiled.loss_history, reference.loss_history)
    assert compiled.loss_history[0, -1] < 0.5 * compiled.loss_history[0, 0]  # it trained


def test_switched_off_by_the_environment(monkeypatch):
    monkeypatch.setenv("ROBODYN_NUMBA", "0")
    assert _kernels.one_layer_jacobian() is None


def test_networks_with_more_hidden_layers_never_ask_for_the_kernel(monkeypatch):
    def refuse():
        raise AssertionError("the one-hidden-layer kernel was asked for a two-layer network")

    monkeypatch.setattr("robodyn.models.network.one_layer_jacobian", refuse)
    net, w, inputs = _case(np.random.default_rng(3), 2, 2, 2, 4, (3, 2), "bipolar", 9)
    jac = net.jacobian(w, inputs, net.evaluate(w, inputs))
    assert jac.shape == (2, net.n_params, 9) and np.isfinite(jac).all()
