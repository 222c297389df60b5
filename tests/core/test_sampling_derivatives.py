"""Sampling frequencies (chi-square), derivatives and EM statistics vs brute force."""

import numpy as np
import pytest
from hypothesis import given
from scipy import stats

import spnkit as sk
from spnkit.structure.nodes import Product, Sum, topological_order
from spnkit.testing import (
    joint_states,
    naive_edge_posteriors,
    naive_marginal,
    naive_value,
    random_evidence,
    random_spn,
)

from .conftest import rng_of, seeds

CATEGORICAL = ("indicator", "categorical", "bernoulli")


def _chi2_pvalue(samples, states, probs):
    index = {tuple(s): i for i, s in enumerate(states)}
    counts = np.zeros(len(states))
    for row in samples:
        counts[index[tuple(row)]] += 1
    keep = probs * len(samples) >= 5
    obs = np.append(counts[keep], counts[~keep].sum())
    exp = np.append(probs[keep], probs[~keep].sum()) * len(samples)
    if exp[-1] == 0:
        obs, exp = obs[:-1], exp[:-1]
    return stats.chisquare(obs, exp).pvalue


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_unconditional_sample_frequencies_match_distribution(seed):
    rng = np.random.default_rng(seed)
    root = random_spn(rng, 3, leaf_kinds=CATEGORICAL)
    net = sk.compile(root)
    S = joint_states(root, net.num_vars).astype(np.int64)
    probs = np.array([naive_value(root, s) for s in S])
    samples = net.sample(6000, seed=123)
    assert samples.shape == (6000, net.num_vars)
    assert _chi2_pvalue(samples, S, probs) > 1e-3


def test_conditional_sample_frequencies_match_posterior():
    rng = np.random.default_rng(4)
    root = random_spn(rng, 3, leaf_kinds=CATEGORICAL)
    net = sk.compile(root)
    ev = np.array([1, -1, -1])
    S = joint_states(root, 3).astype(np.int64)
    S = S[S[:, 0] == 1]
    probs = np.array([naive_value(root, s) for s in S])
    probs /= probs.sum()
    samples = net.sample(5000, evidence=ev, seed=7)
    assert np.all(samples[:, 0] == 1)
    assert _chi2_pvalue(samples, S, probs) > 1e-3


def test_sampling_is_reproducible_with_seed_and_gaussian_moments():
    root = sk.Sum([sk.Gaussian(0, -2.0, 0.5), sk.Gaussian(0, 3.0, 1.0)], [0.3, 0.7])
    net = sk.compile(root)
    a = net.sample(20000, seed=5)
    np.testing.assert_array_equal(a, net.sample(20000, seed=5))
    assert not np.array_equal(a, net.sample(20000, seed=6))
    mean = 0.3 * -2 + 0.7 * 3
    var = 0.3 * (0.25 + 4) + 0.7 * (1 + 9) - mean**2
    assert a.mean() == pytest.approx(mean, abs=0.05)
    assert a.var() == pytest.approx(var, rel=0.05)


def test_sampling_impossible_evidence_raises():
    root = sk.Sum([sk.Indicator(0, 0), sk.Indicator(0, 1)], [1.0, 0.0])
    net = sk.compile(root)
    with pytest.raises(ValueError, match="probability 0"):
        net.sample(3, evidence=np.array([1]))


@given(seeds)
def test_log_derivatives_match_exact_node_differences(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(1, 4)))
    net = sk.compile(root)
    X = random_evidence(root, rng, 3, p_missing=0.3)
    L = net.log_derivatives(X)
    inner = [n for n in topological_order(root) if isinstance(n, (Sum, Product))]
    for i, x in enumerate(X):
        s = naive_value(root, x)
        for node in inner:
            # the root is affine in each node value: dS/dS_n = S(n := 1) - S(n := 0)
            d = naive_value(root, x, override={node: 1.0}) - naive_value(
                root, x, override={node: 0.0}
            )
            got = np.exp(L[i, net.index_of(node.name)])
            assert got == pytest.approx(d / s, rel=1e-6, abs=1e-12)
    # selected columns only (any order, repeats): the same values, on both paths
    sel = rng.integers(0, net.num_nodes, size=5)
    for method in ("scaled", "log"):
        full = L if method == "scaled" else net.log_derivatives(X, method="log")
        np.testing.assert_array_equal(net.log_derivatives(X, method=method, nodes=sel),
                                      full[:, sel])


def test_log_derivatives_of_bad_nodes_are_rejected():
    net = sk.compile(random_spn(rng_of(0), num_vars=2))
    X = np.zeros((1, 2))
    with pytest.raises(ValueError, match="out of range"):
        net.log_derivatives(X, nodes=[net.num_nodes])
    with pytest.raises(ValueError, match="1-D sequence"):
        net.log_derivatives(X, nodes=[[0]])


def test_log_derivatives_match_finite_differences_of_weights():
    rng = np.random.default_rng(11)
    root = random_spn(rng, 3, leaf_kinds=CATEGORICAL)
    net = sk.compile(root)
    x = random_evidence(root, rng, 1, p_missing=0.3)[0]
    L = net.log_derivatives(x[None, :])[0]
    s = naive_value(root, x)
    eps = 1e-6
    for node in topological_order(root):
        if not isinstance(node, Sum):
            continue
        for j, c in enumerate(node.children):
            w = node.weights.copy()
            w[j] += eps
            fd = (np.log(naive_value(root, x, weights={node: w})) - np.log(s)) / eps
            # d log S / d w_j = d log S / d S_node * S_child
            pred = np.exp(L[net.index_of(node.name)]) * naive_value(c, x)
            assert pred == pytest.approx(fd, rel=1e-4, abs=1e-6)


@given(seeds)
def test_expected_counts_match_brute_force_posteriors(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(1, 4)))
    net = sk.compile(root)
    X = random_evidence(root, rng, 4, p_missing=0.4)
    counts, total = net.expected_counts(X)
    ref = np.zeros_like(counts)
    for x in X:
        for (node, i), p in naive_edge_posteriors(root, x).items():
            s = int(net.layout.sum_pos[net.index_of(node.name)])
            ref[net.sum_edge_ptr[s] + i] += p
    np.testing.assert_allclose(counts, ref, rtol=1e-6, atol=1e-9)
    # the float32 path's bound is 1e-6 relative on each P(x), i.e. 1e-6 absolute on each
    # log P(x): a relative test of the log total fails when the total is near 0 (seen:
    # -0.01648, off by 1.8e-8)
    assert total == pytest.approx(sum(np.log(naive_marginal(root, x)) for x in X), rel=1e-6,
                                  abs=1e-6 * len(X))


def test_soft_leaf_stats_are_posterior_weighted():
    # x0 ~ mixture of two Gaussians; responsibilities are the component posteriors
    g0, g1 = sk.Gaussian(0, -1.0, 1.0), sk.Gaussian(0, 2.0, 1.0)
    net = sk.compile(sk.Sum([g0, g1], [0.5, 0.5]))
    X = np.array([[-1.0], [2.0], [np.nan]])
    st, total = net.leaf_stats(X, soft=True)
    mom = st["gaussian"]["moments"]
    d0 = stats.norm.pdf(X[:2, 0], -1, 1)
    d1 = stats.norm.pdf(X[:2, 0], 2, 1)
    r0 = d0 / (d0 + d1)
    j0 = int(np.flatnonzero(net.leaf_types["gaussian"]["params"]["mean"] == -1.0)[0])
    assert mom[j0, 0] == pytest.approx(r0.sum())  # missing row contributes nothing
    assert mom[j0, 1] == pytest.approx((r0 * X[:2, 0]).sum())
    assert mom[:, 0].sum() == pytest.approx(2.0)
    assert np.isfinite(total)
