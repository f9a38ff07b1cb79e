"""The structured networks' normal matrix in float32: JᵀJ to float32's accuracy, Jᵀe, the
loss and every sum over chunks in float64, and float64 where float32 would overflow.

Units: the residuals are scaled (dimensionless).
"""

from __future__ import annotations

import numpy as np
import pytest
from planar_episodes import episodes

import robodyn as rd
from robodyn.models.chunked_problem import ChunkedProblem
from robodyn.models.episodes import episode_signals
from robodyn.models.lagrangian import Lagrangian
from robodyn.models.physical_networks import CoupledProblem


@pytest.fixture(scope="module")
def fitted():
    """A Lagrangian model with random weights and its signals (two short planar episodes)."""
    data = episodes(rd.robots.planar2(), 2, 11, T=0.4)
    model = Lagrangian(epochs=0, hidden=(6,), hidden_potential=(5,)).fit(data)
    model.weights_ = model.weights_ + 0.5 * np.random.default_rng(3).standard_normal(model.weights_.size)
    return model, episode_signals(data, model.discretisation)


def _whole_jacobian(model, signals):
    r, J = model._residual(model.weights_, signals, True)
    return r.ravel(), J.reshape(r.size, -1)


def test_coupled_problem_forms_jtj_in_float32_and_the_rest_in_float64(fitted):
    model, signals = fitted
    assert CoupledProblem.gram_dtype is np.float32 and ChunkedProblem.gram_dtype is np.float64
    problem = CoupledProblem(model, signals, chunk_size=7)  # several chunks
    JtJ, Jte, loss = problem.normal_equations(model.weights_[None])
    r, J = _whole_jacobian(model, signals)
    exact = J.T @ J
    error = np.abs(JtJ[0] - exact).max() / np.abs(exact).max()
    # float32 products: well within 1e-5 of the norm, and not float64's own rounding
    assert 1e-10 < error < 1e-5
    np.testing.assert_allclose(JtJ[0], JtJ[0].T, rtol=0, atol=1e-6 * np.abs(exact).max())
    np.testing.assert_allclose(Jte[0], J.T @ r, rtol=1e-12, atol=1e-12 * np.abs(J.T @ r).max())
    np.testing.assert_allclose(loss, np.mean(r * r), rtol=1e-12)


def test_float64_problem_gives_the_float64_product(fitted):
    model, signals = fitted
    problem = CoupledProblem(model, signals, chunk_size=10**6)
    problem.gram_dtype = np.float64
    JtJ = problem.normal_equations(model.weights_[None])[0][0]
    _, J = _whole_jacobian(model, signals)
    np.testing.assert_allclose(JtJ, J.T @ J, rtol=1e-13, atol=1e-13 * np.abs(JtJ).max())


def test_a_chunk_beyond_float32s_range_is_formed_in_float64():
    problem = ChunkedProblem()
    problem.gram_dtype = np.float32
    J = np.array([[1e25, 1.0], [2.0, 3e24]])  # squares of 1e50 overflow float32 (3.4e38)
    gram = problem._gram(J)
    assert gram.dtype == np.float64 and np.isfinite(gram).all()
    np.testing.assert_allclose(gram, J.T @ J, rtol=1e-15)
    small = np.array([[1.0, 2.0], [3.0, 4.0]])
    assert problem._gram(small).dtype == np.float32
