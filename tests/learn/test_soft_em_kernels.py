"""Soft-EM statistics through the shared kernels (spnkit.kernels.flow) vs brute force.

The counts ``e_step`` hands to the M step are those of the network's scaled
backward pass; they are checked against enumeration (``naive_edge_posteriors``)
on small random networks, with the float64 log-space fallback disabled so the
scaled pass itself is what is tested.
"""

import numpy as np
import pytest

import spnkit as sk
from spnkit import queries
from spnkit.learn import e_step
from spnkit.testing import naive_edge_posteriors, naive_marginal, random_evidence, random_spn

LEAVES = ("indicator", "categorical", "bernoulli", "gaussian")


@pytest.fixture
def no_fallback(monkeypatch):
    """Fail if any row is redone on the log-space backward pass."""

    def refuse(L, p, ws, Xc, *a):
        raise AssertionError(f"{Xc.shape[0]} rows fell back to the log-space pass")

    monkeypatch.setattr(queries, "_log_backward_call", refuse)


def _brute_counts(root, net, X):
    ref = np.zeros(net.weights.size)
    for x in X:
        for (node, i), p in naive_edge_posteriors(root, x).items():
            s = int(np.flatnonzero(net.sum_nodes == net.index_of(node.name))[0])
            ref[net.sum_edge_ptr[s] + i] += p
    return ref


@pytest.mark.parametrize("seed", range(8))
def test_soft_em_counts_match_enumeration(seed, no_fallback):
    rng = np.random.default_rng(seed)
    root = random_spn(rng, num_vars=int(rng.integers(2, 5)), leaf_kinds=LEAVES, depth=3)
    net = sk.compile(root)
    X = random_evidence(root, rng, 6, p_missing=0.4)
    stats = e_step(net, X)
    np.testing.assert_allclose(stats.edge_counts, _brute_counts(root, net, X), rtol=1e-5,
                               atol=1e-7)
    truth = sum(np.log(naive_marginal(root, x)) for x in X)
    assert stats.loglik == pytest.approx(truth, rel=1e-6)
    # the M step sees exactly the network's own statistics
    counts, _ = net.expected_counts(X)
    np.testing.assert_array_equal(stats.edge_counts, counts)


@pytest.mark.parametrize("seed", range(4))
def test_scaled_backward_matches_log_space_pass(seed):
    rng = np.random.default_rng(100 + seed)
    root = random_spn(rng, num_vars=4, leaf_kinds=LEAVES, depth=4)
    net = sk.compile(root)
    X = random_evidence(root, rng, 40, p_missing=0.3)
    c1, l1, r1 = net.soft_em_statistics(X, leaves=True)
    c2, l2, r2 = net.soft_em_statistics(X, leaves=True, method="log")
    np.testing.assert_allclose(c1, c2, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(l1, l2, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(r1, r2, rtol=1e-5, atol=1e-6)
    d1 = net.log_derivatives(X)
    d2 = net.log_derivatives(X, method="log")
    np.testing.assert_array_equal(np.isfinite(d1), np.isfinite(d2))
    fin = np.isfinite(d2)
    np.testing.assert_allclose(d1[fin], d2[fin], rtol=1e-5, atol=1e-5)


def test_zero_rows_and_zero_nodes():
    # an observed state of probability 0, and a node of value 0 with a non-zero derivative
    def var1(w, name):
        return sk.Sum([sk.Indicator(1, 0, 2), sk.Indicator(1, 1, 2)], w, name=name)

    a = sk.Product([sk.Indicator(0, 0, 2), var1([1.0, 0.0], "s1")], name="p1")
    b = sk.Product([sk.Indicator(0, 1, 2), var1([0.5, 0.5], "s2")], name="p2")
    root = sk.Sum([a, b], [0.25, 0.75], name="s0")
    net = sk.compile(root)
    X = np.array([[0, 1], [1, 1], [-1, -1], [0, -1]], dtype=float)
    counts, ll, _ = net.soft_em_statistics(X)
    c2, l2, _ = net.soft_em_statistics(X, method="log")
    assert ll[0] == -np.inf
    np.testing.assert_allclose(ll[1:], l2[1:], atol=1e-7)
    np.testing.assert_allclose(counts, c2, atol=1e-7)
    np.testing.assert_allclose(counts, _brute_counts(root, net, X[1:]), atol=1e-7)
    d1, d2 = net.log_derivatives(X[1:]), net.log_derivatives(X[1:], method="log")
    np.testing.assert_allclose(d1, d2, atol=1e-6)
