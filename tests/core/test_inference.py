"""Log-likelihood against brute-force enumeration (spnkit.testing), both kernel paths."""

import math

import numpy as np
import pytest
from hypothesis import given
from scipy import integrate

import spnkit as sk
from spnkit.testing import (
    joint_states,
    naive_log_likelihood,
    naive_marginal,
    naive_value,
    random_evidence,
    random_spn,
)

from .conftest import rng_of, seeds

CATEGORICAL = ("indicator", "categorical", "bernoulli")


@given(seeds)
def test_log_likelihood_matches_brute_force_mixed_leaves(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(1, 6)))
    net = sk.compile(root)
    X = random_evidence(root, rng, 12, p_missing=0.3)
    ref = naive_log_likelihood(root, X)
    for method in ("scaled", "log"):
        got = net.log_likelihood(X, method=method)
        tol = 1e-4 if method == "scaled" else 1e-9
        np.testing.assert_allclose(got, ref, rtol=tol, atol=tol)


@given(seeds)
def test_probabilities_over_all_joint_states_sum_to_one(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(1, 5)), leaf_kinds=CATEGORICAL)
    net = sk.compile(root)
    S = joint_states(root, net.num_vars)
    S = np.nan_to_num(S, nan=0).astype(np.int64)
    total = np.exp(net.log_likelihood(S)).sum()
    assert total == pytest.approx(1.0, abs=1e-5)


@given(seeds)
def test_marginal_equals_sum_over_completions(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(2, 5)))
    net = sk.compile(root)
    X = random_evidence(root, rng, 6, p_missing=0.5)
    # real variables observed: the enumeration covers categorical completions only
    real = net.var_kinds == 2
    X[:, real] = np.nan_to_num(X[:, real], nan=0.3)
    ref = np.log([naive_marginal(root, x) for x in X])
    np.testing.assert_allclose(net.log_likelihood(X), ref, rtol=1e-4, atol=1e-4)


def test_gaussian_marginal_equals_numeric_integral():
    rng = np.random.default_rng(3)
    g = [sk.Gaussian(0, float(m), float(s)) for m, s in [(-1, 0.5), (2, 1.5)]]
    c = [sk.Categorical(1, [0.2, 0.8]), sk.Categorical(1, [0.7, 0.3])]
    root = sk.Sum([sk.Product([g[0], c[0]]), sk.Product([g[1], c[1]])], [0.4, 0.6])
    net = sk.compile(root)
    for state in (0, 1):
        val, _ = integrate.quad(lambda t, s=state: naive_value(root, [t, s]), -20, 20, limit=200)
        got = net.log_likelihood(np.array([[np.nan, state]]))[0]
        assert got == pytest.approx(math.log(val), abs=1e-6)
    x = rng.normal(size=(5, 1))
    X = np.hstack([x, np.zeros((5, 1))])
    np.testing.assert_allclose(net.log_likelihood(X), naive_log_likelihood(root, X), atol=1e-5)


def test_integer_and_float_input_agree():
    root = random_spn(np.random.default_rng(0), 4, leaf_kinds=CATEGORICAL)
    net = sk.compile(root)
    X = random_evidence(root, np.random.default_rng(1), 10).astype(np.int64)
    np.testing.assert_array_equal(net.log_likelihood(X), net.log_likelihood(X.astype(float)))


def test_zero_probability_evidence_gives_minus_inf():
    root = sk.Sum([sk.Indicator(0, 0), sk.Indicator(0, 1)], [1.0, 0.0])
    net = sk.compile(root)
    ll = net.log_likelihood(np.array([[0], [1], [-1]]))
    assert ll[0] == pytest.approx(0.0, abs=1e-6)
    assert ll[1] == -np.inf
    assert ll[2] == pytest.approx(0.0, abs=1e-6)


def _deep_chain(depth: int, rng):
    """node_k = Sum_i w_i (node_{k-1} x L_ik(x_k)); P(x) = prod_k sum_i w_ik L_ik(x_k)."""
    node = sk.Sum([sk.Indicator(0, 0), sk.Indicator(0, 1)], [0.3, 0.7])
    factors = [np.array([0.3, 0.7])]
    for k in range(1, depth):
        w = rng.dirichlet([1, 1])
        p = rng.uniform(0.01, 0.2, 2)
        leaves = [sk.Categorical(k, [1 - p[0], p[0]]), sk.Categorical(k, [p[1], 1 - p[1]])]
        node = sk.Sum([sk.Product([node, leaves[0]]), sk.Product([node, leaves[1]])], w)
        factors.append(w[0] * np.array([1 - p[0], p[0]]) + w[1] * np.array([p[1], 1 - p[1]]))
    return node, factors


def test_deep_network_gives_finite_exact_log_likelihood():
    rng = np.random.default_rng(7)
    root, factors = _deep_chain(400, rng)  # 800 layers
    net = sk.compile(root)
    assert net.depth >= 799
    X = rng.integers(0, 2, (8, 400))
    ref = np.array([sum(math.log(f[x]) for f, x in zip(factors, row)) for row in X])
    assert np.all(ref < -300)  # far below float32's range (and exp(ref) ~ 1e-140)
    for method in ("scaled", "log"):
        got = net.log_likelihood(X, method=method)
        assert np.all(np.isfinite(got))
        np.testing.assert_allclose(got, ref, rtol=1e-5)


def test_large_batch_is_chunked_and_matches_reference():
    rng = np.random.default_rng(2)
    root = random_spn(rng, 5, leaf_kinds=CATEGORICAL)
    net = sk.compile(root)
    X = random_evidence(root, rng, 3000)
    got = net.log_likelihood(X)
    ref = net.log_likelihood(X, method="log")
    np.testing.assert_allclose(got, ref, atol=1e-4)
    np.testing.assert_allclose(got[:20], naive_log_likelihood(root, X[:20]), atol=1e-4)


def test_posterior_of_class_variable_matches_bayes_rule():
    rng = np.random.default_rng(5)
    root = random_spn(rng, 4, leaf_kinds=CATEGORICAL)
    net = sk.compile(root)
    X = random_evidence(root, rng, 5, p_missing=0.2)
    var = 0
    K = int(net.num_states[var])
    P = net.posterior(X, var)
    for i, x in enumerate(X):
        joint = []
        for k in range(K):
            z = x.copy()
            z[var] = k
            joint.append(naive_marginal(root, z))
        np.testing.assert_allclose(P[i], np.array(joint) / sum(joint), atol=1e-5)
