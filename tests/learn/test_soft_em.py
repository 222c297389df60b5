"""Soft EM: exact expected counts, monotone likelihood, recovery of a known mixture."""

import numpy as np
import pytest

from spnkit import Categorical, Gaussian, Product, Sum
from spnkit.learn import e_step, fit
from spnkit.testing import random_evidence, random_spn

from . import naive
from .conftest import compile_net, shared_dag, var_sum


def test_expected_counts_equal_finite_differences(rng):
    root = shared_dag(rng)
    X = np.column_stack([rng.integers(0, 2, 8), rng.integers(0, 2, 8), rng.integers(0, 3, 8)])
    X = X.astype(float)
    X[2, 0] = -1
    net = compile_net(root)
    stats = e_step(net, X)
    fd = naive.expected_counts_fd(root, X)
    # compare as the M step sees them: the updated distribution
    ref = naive.with_params(root, {k: v for k, v in fd.items()})
    m = compile_net(root)
    from spnkit.learn import m_step

    m_step(m, stats, smoothing=0.0)
    S = X[:5]
    np.testing.assert_allclose(m.log_likelihood(S), naive.log_likelihood(ref, S), atol=1e-6)
    assert stats.n == len(X)
    assert stats.loglik == pytest.approx(float(naive.log_likelihood(root, X).sum()), rel=1e-6,
                                         abs=1e-6 * len(X))  # 1e-6 absolute per row


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_soft_em_never_decreases_likelihood(seed):
    rng = np.random.default_rng(seed)
    root = random_spn(rng, num_vars=4, leaf_kinds=("indicator", "categorical", "bernoulli",
                                                   "gaussian"), depth=3)
    X = random_evidence(root, rng, 60, p_missing=0.2)
    net = compile_net(root)
    h = fit(net, X, "soft_em", max_iter=8, tol=0.0, smoothing=0.0, learn_leaves=True,
            var_floor=1e-3)
    assert np.all(np.diff(h) >= -1e-9), list(h)
    assert h[-1] > h[0]


def _two_component_data(rng, n):
    w = np.array([0.3, 0.7])
    p1 = np.array([[0.9, 0.1, 0.8, 0.2], [0.1, 0.9, 0.2, 0.8]])  # P(X_v = 1 | component)
    z = rng.random(n) < w[1]
    X = (rng.random((n, 4)) < p1[z.astype(int)]).astype(float)
    return X, w, p1


def test_soft_em_recovers_known_mixture_weights(rng):
    X, w, p1 = _two_component_data(rng, 3000)
    comps = [Product([var_sum(v, rng.dirichlet([5, 5])) for v in range(4)]) for _ in range(2)]
    net = compile_net(Sum(comps, [0.5, 0.5]))
    fit(net, X, "soft_em", max_iter=300, tol=1e-8, smoothing=0.0)
    W = net.weights
    # layout independent check: the learnt distribution matches the truth on all states
    from spnkit.testing import joint_states

    S = joint_states(naive_truth := _truth_root(w, p1))
    np.testing.assert_allclose(np.exp(net.log_likelihood(S)),
                               np.exp(naive.log_likelihood(naive_truth, S)), atol=0.01)
    assert W.min() >= 0


def _truth_root(w, p1):
    comps = [Product([var_sum(v, [1 - p1[c, v], p1[c, v]]) for v in range(4)])
             for c in range(2)]
    return Sum(comps, w)


def test_soft_em_learns_categorical_and_gaussian_leaves(rng):
    n = 4000
    z = rng.random(n) < 0.6
    x0 = np.where(z, rng.normal(3.0, 0.5, n), rng.normal(-2.0, 1.0, n))
    probs = np.array([[0.7, 0.2, 0.1], [0.1, 0.1, 0.8]])
    u = rng.random(n)[:, None]
    x1 = (u > np.cumsum(probs[z.astype(int)], axis=1)).sum(axis=1).astype(float)
    X = np.column_stack([x0, x1])
    comps = [Product([Gaussian(0, m, 2.0), Categorical(1, [1 / 3] * 3)]) for m in (-1.0, 1.0)]
    net = compile_net(Sum(comps, [0.5, 0.5]))
    fit(net, X, "soft_em", max_iter=200, tol=1e-9, smoothing=0.0, learn_leaves=True)
    ir = net.to_ir()
    got = sorted(((c.children[0].mean, c.children[0].std, tuple(c.children[1].probs), w)
                  for c, w in zip(ir.children, ir.weights)))
    (m_a, s_a, p_a, w_a), (m_b, s_b, p_b, w_b) = got
    assert w_a + w_b == pytest.approx(1.0)
    assert m_a == pytest.approx(-2.0, abs=0.1) and s_a == pytest.approx(1.0, abs=0.1)
    assert m_b == pytest.approx(3.0, abs=0.1) and s_b == pytest.approx(0.5, abs=0.05)
    np.testing.assert_allclose(p_a, probs[0], atol=0.04)
    np.testing.assert_allclose(p_b, probs[1], atol=0.04)
    assert w_b == pytest.approx(0.6, abs=0.03)
