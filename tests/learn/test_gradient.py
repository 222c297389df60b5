"""Gradient training: exact gradients, generative and discriminative improvement."""

import math

import numpy as np
import pytest

from spnkit import Product, Sum
from spnkit.learn import fit, log_weight_gradient

from . import naive
from .conftest import compile_net, tiny_mixture, var_sum


def test_gradient_equals_finite_differences_of_softmax_parameters(rng):
    root = tiny_mixture(rng, n_comp=3, n_vars=2)
    X = rng.integers(0, 2, (10, 2)).astype(float)
    net = compile_net(root)
    grad, ll = log_weight_gradient(net, X)
    assert ll == pytest.approx(float(naive.log_likelihood(root, X).sum()), rel=1e-6,
                              abs=1e-6 * len(X))  # 1e-6 absolute per row's log P
    # finite differences on theta = log w, renormalised, over the IR
    sums = naive.sum_nodes(root)
    fd_sorted = []
    eps = 1e-6
    for s in sums:
        for c in range(len(s.children)):
            vals = []
            for sign in (1, -1):
                th = np.log(s.weights).copy()
                th[c] += sign * eps
                w = np.exp(th) / np.exp(th).sum()
                r = naive.with_params(root, {id(s): w})
                vals.append(float(np.mean(naive.log_likelihood(r, X))))
            fd_sorted.append((vals[0] - vals[1]) / (2 * eps))
    np.testing.assert_allclose(np.sort(grad), np.sort(fd_sorted), atol=1e-6)


def test_generative_gradient_improves_likelihood(rng):
    root = tiny_mixture(rng, n_comp=3, n_vars=4)
    X = (rng.random((300, 4)) < [0.9, 0.2, 0.7, 0.5]).astype(float)
    net = compile_net(root)
    h = fit(net, X, "gradient", max_iter=10, tol=0.0, learning_rate=0.1, batch_size=50, seed=0)
    assert h[-1] > h[0] + 0.05
    assert h[-1] == pytest.approx(float(np.mean(naive.log_likelihood(net.to_ir(), X))), rel=1e-6,
                                 abs=1e-6)


def _class_net(rng):
    """Class variable 0 (2 states) mixed with features 1, 2 (a class-conditional model)."""
    comps = []
    for _ in range(4):
        comps.append(Product([var_sum(0, rng.dirichlet([1, 1])),
                              var_sum(1, rng.dirichlet([1, 1])),
                              var_sum(2, rng.dirichlet([1, 1]))]))
    return Sum(comps, rng.dirichlet(np.ones(4)))


def _cond_ll(root, X):
    Xm = X.copy()
    Xm[:, 0] = -1
    return float(np.mean(naive.log_likelihood(root, X) - naive.log_likelihood(root, Xm)))


def test_discriminative_gradient_improves_conditional_likelihood(rng):
    n = 300
    f = (rng.random((n, 2)) < 0.5).astype(float)
    y = ((f[:, 0] + f[:, 1]) >= 1).astype(float)
    y = np.where(rng.random(n) < 0.1, 1 - y, y)
    X = np.column_stack([y, f])
    root = _class_net(rng)
    net = compile_net(root)
    h = fit(net, X, "gradient", objective="discriminative", class_var=0, max_iter=15, tol=0.0,
            learning_rate=0.1, batch_size=50, seed=1)
    assert h[0] == pytest.approx(_cond_ll(root, X), rel=1e-6, abs=2e-6)
    assert h[-1] == pytest.approx(_cond_ll(net.to_ir(), X), rel=1e-6, abs=2e-6)
    assert h[-1] > h[0] + 0.05
    assert h[-1] > math.log(0.5) + 0.05  # better than chance
