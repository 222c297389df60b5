"""Hybrid objective log P(x, y) + lam log P(y | x): exact gradient, finite weights, training."""

import numpy as np
import pytest

from spnkit import Product, Sum
from spnkit.learn.gradient import (LOG_WEIGHT_RANGE, Adam, class_balanced_weights, fit_hybrid,
                                   hybrid_gradient, hybrid_objective, segment_softmax)

from . import naive
from .conftest import compile_net, var_sum


def _class_net(rng, n_comp=4):
    """Class variable 0 (2 states) mixed with features 1, 2 (3 states each)."""
    comps = [Product([var_sum(0, rng.dirichlet([1, 1])), var_sum(1, rng.dirichlet(np.ones(3)), 3),
                      var_sum(2, rng.dirichlet(np.ones(3)), 3)]) for _ in range(n_comp)]
    return Sum(comps, rng.dirichlet(np.ones(n_comp)))


def _brute_objective(net, X, lam, balanced):
    """The objective from the IR by naive enumeration (independent of the kernels)."""
    root = net.to_ir()
    Xm = X.copy()
    Xm[:, 0] = -1
    ll_xy, ll_x = naive.log_likelihood(root, X), naive.log_likelihood(root, Xm)
    y = X[:, 0]
    a = np.ones(len(X))
    if balanced:
        a = np.array([len(y) / (2 * np.sum(y == v)) for v in y])
    return float(np.mean(a * (ll_xy + lam * (ll_xy - ll_x))))


@pytest.mark.parametrize("lam,balanced", [(0.0, False), (2.0, True), (1.0, False)])
def test_hybrid_gradient_equals_finite_differences_edge_by_edge(rng, lam, balanced):
    net = compile_net(_class_net(rng))
    X = np.c_[rng.integers(0, 2, 12) * (np.arange(12) < 9), rng.integers(0, 3, (12, 2))]
    X = X.astype(float)  # 9 rows of class 0-or-1, 3 forced to class 0: unbalanced
    ptr = np.asarray(net.sum_edge_ptr)
    grad, obj = hybrid_gradient(net, X, 0, lam, balanced)
    # the default (float32 scaled) path: about 1e-8 relative here, guaranteed <= 1e-6
    assert obj == pytest.approx(_brute_objective(net, X, lam, balanced), rel=1e-7)
    theta0 = np.log(np.array(net.weights))
    eps = 1e-5
    for j in range(theta0.size):
        vals = []
        for sign in (1, -1):
            th = theta0.copy()
            th[j] += sign * eps
            net.set_weights(segment_softmax(th, ptr))
            vals.append(_brute_objective(net, X, lam, balanced))
        assert grad[j] == pytest.approx((vals[0] - vals[1]) / (2 * eps), abs=1e-6), j
    net.set_weights(np.exp(theta0))
    assert hybrid_objective(net, X, 0, lam, balanced) == pytest.approx(obj, rel=1e-6)


def test_class_balanced_weights_give_every_class_the_same_total():
    y = np.array([0, 0, 0, 1, 2, 2])
    a = class_balanced_weights(y)
    totals = [a[y == c].sum() for c in range(3)]
    np.testing.assert_allclose(totals, 2.0)  # 6 rows / 3 classes


def test_weights_stay_finite_with_near_zero_weights_and_extreme_data(rng):
    # near-zero weights, a class value the network gives (almost) probability 0, and
    # huge steps: the issue-12 failure was a NaN weight after discriminative gradient
    root = _class_net(rng)
    net = compile_net(Sum(list(root.children), np.array([1.0, 1e-300, 0.0, 1e-200])))
    X = np.array([[0, 2, 2], [1, 0, 0], [1, 2, 1], [0, 0, 2]], dtype=float)
    ptr = np.asarray(net.sum_edge_ptr)
    opt = Adam.for_net(net, lr=50.0)
    for _ in range(20):
        grad, _ = hybrid_gradient(net, X, 0, lam=100.0)
        opt.step(net, grad, ptr)
        w = np.array(net.weights)
        assert np.all(np.isfinite(w)) and np.all(w > 0)
        for i in range(len(ptr) - 1):
            seg = w[ptr[i]:ptr[i + 1]]
            assert seg.min() >= np.exp(-LOG_WEIGHT_RANGE) * seg.max() * (1 - 1e-9)
    bad = np.array([np.nan, -np.inf, 3.0, -np.inf, -np.inf])
    out = segment_softmax(bad, np.array([0, 3, 5]))
    assert np.all(np.isfinite(out)) and out[2] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(out[3:], 0.5)  # no finite entry: uniform


def test_hybrid_training_improves_the_conditional_likelihood_on_held_out_rows():
    rng = np.random.default_rng(3)

    def draw(n):  # y depends on feature 1 only; feature 2 is loud noise
        y = rng.integers(0, 2, n)
        f1 = np.where(rng.random(n) < 0.8, y, 1 - y)
        return np.c_[y, f1, rng.integers(0, 3, n)].astype(float)

    X, Xv = draw(400), draw(400)
    net = compile_net(_class_net(np.random.default_rng(0), n_comp=3))

    def cond(n):  # held-out mean log P(y | x) by brute force
        return _brute_objective(n, Xv, 1.0, False) - _brute_objective(n, Xv, 0.0, False)

    before = cond(net)
    hist = fit_hybrid(net, X, 0, lam=5.0, X_val=Xv, max_epochs=15, learning_rate=0.1,
                      batch_size=100, seed=0)
    assert max(hist) == pytest.approx(hybrid_objective(net, Xv, 0, 5.0), rel=1e-9)  # best kept
    assert cond(net) > before + 0.05
    # at best the Bayes conditional 0.8 log 0.8 + 0.2 log 0.2 = -0.500; chance is -0.693
    assert cond(net) > -0.6
