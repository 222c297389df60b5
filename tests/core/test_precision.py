"""Precision the default path guarantees (docs/precision stated in spnkit/compiled.py).

Truth is computed independently in float64 (``math.fsum`` / the naive recursive
evaluator of :mod:`spnkit.testing`).
"""

import math

import numpy as np
import pytest
from hypothesis import given

import spnkit as sk
from spnkit.testing import naive_log_likelihood, random_evidence, random_spn

from .conftest import rng_of, seeds

#: the default path's stated bound: |log P - log P_true| <= REL * max(1, |log P_true|)
REL = 1e-6


def _check(got, truth, rel=REL):
    truth = np.asarray(truth)
    fin = np.isfinite(truth)
    assert np.array_equal(np.isfinite(got), fin)
    err = np.abs(got[fin] - truth[fin]) / np.maximum(1.0, np.abs(truth[fin]))
    assert err.max(initial=0.0) <= rel, f"max relative error {err.max():.3g}"


@given(seeds)
def test_random_networks_within_bound(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=5, depth=4)
    X = random_evidence(root, rng, 40, p_missing=0.3)
    truth = naive_log_likelihood(root, X)
    net = sk.compile(root)
    for dtype in ("float32", "float64"):
        _check(net.log_likelihood(X, dtype=dtype), truth)


def test_wide_sum_200k_children():
    rng = np.random.default_rng(0)
    n = 200_000
    probs = rng.dirichlet(np.ones(3), n)
    w = rng.uniform(0.1, 1.0, n)
    w /= w.sum()
    root = sk.Sum([sk.Categorical(0, p) for p in probs], w)
    net = sk.compile(root)
    X = np.array([[0], [1], [2], [-1]])
    truth = [math.log(math.fsum(w * probs[:, s])) for s in range(3)] + [0.0]
    _check(net.log_likelihood(X), truth)


def test_depth_800():
    rng = np.random.default_rng(1)
    node = sk.Product([sk.Categorical(0, rng.dirichlet(np.ones(3))),
                       sk.Categorical(1, rng.dirichlet(np.ones(3)))])
    X = np.array([[0, 0], [1, 2], [2, -1], [-1, -1]])
    val = np.array([float(node.children[0].probs[x0] if x0 >= 0 else 1.0)
                    * float(node.children[1].probs[x1] if x1 >= 0 else 1.0) for x0, x1 in X])
    for _ in range(800):
        a = float(rng.uniform(0.2, 0.8))
        leaf = sk.Product([sk.Categorical(0, rng.dirichlet(np.ones(3))),
                           sk.Categorical(1, rng.dirichlet(np.ones(3)))])
        lv = np.array([float(leaf.children[0].probs[x0] if x0 >= 0 else 1.0)
                       * float(leaf.children[1].probs[x1] if x1 >= 0 else 1.0) for x0, x1 in X])
        node = sk.Sum([node, leaf], [a, 1 - a])
        val = a * val + (1 - a) * lv
    net = sk.compile(node)
    assert net.depth >= 800
    _check(net.log_likelihood(X), np.log(val))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fully_missing_row_is_log_one(seed):
    rng = np.random.default_rng(seed)
    root = random_spn(rng, num_vars=8, depth=5, max_children=4)
    net = sk.compile(root)
    X = random_evidence(root, rng, 3, p_missing=1.0)
    for method in ("scaled", "log"):
        got = net.log_likelihood(X, method=method)
        assert np.abs(got).max() <= 1e-9, (method, got)


def test_dtype_is_checked():
    net = sk.compile(sk.Sum([sk.Indicator(0, 0, 2), sk.Indicator(0, 1, 2)], [0.5, 0.5]))
    with pytest.raises(ValueError, match="dtype: expected one of"):
        net.log_likelihood(np.zeros((1, 1)), dtype="float16")


def _block_net(rng, k=5):
    """DGSM-shaped blocks: k sums per region sharing one child list of (virtual)
    products of two regions' sums; the upper blocks have k*k = 25 children."""
    def region_sums(children):
        return [sk.Sum(children, rng.dirichlet(np.ones(len(children)))) for _ in range(k)]

    leaf = [region_sums([sk.Indicator(v, s, 3) for s in range(3)]) for v in range(6)]

    def cross(a, b):
        return region_sums([sk.Product([x, y]) for x in a for y in b])

    r01, r23, r45 = cross(leaf[0], leaf[1]), cross(leaf[2], leaf[3]), cross(leaf[4], leaf[5])
    top = cross(cross(r01, r23), r45)
    return sk.Sum(top, rng.dirichlet(np.ones(k)))


@pytest.mark.parametrize("seed,k", [(s, k) for s in range(4) for k in (4, 5, 6)])
def test_fully_missing_rows_exact_on_dense_blocks(seed, k):
    # float32 accumulation in blocks (wide ones in float64 partial sums): the weight
    # sums as evaluated make marginalised sums exactly 1, in batches and single rows
    rng = np.random.default_rng(seed)
    net = sk.compile(_block_net(rng, k))
    X = np.full((9, 6), -1)
    for rows in (X, X[:1]):
        assert np.abs(net.log_likelihood(rows)).max() <= 1e-9
    Xp = rng.integers(0, 3, (40, 6))
    Xp[rng.random((40, 6)) < 0.5] = -1
    truth = net.log_likelihood(Xp, dtype="float64")
    for rows in (slice(None), slice(0, 1)):
        _check(net.log_likelihood(Xp[rows]), truth[rows])


def _weight_sum_reference(w):
    """The kernel's order, written out: float32 adds edge by edge; more than 16 children
    add float32 partial sums of 16 in float64."""
    if len(w) <= 16:
        part = np.float32(0.0)
        for x in w:
            part = np.float32(part + np.float32(x))
        return part
    tot = 0.0
    for i in range(0, len(w), 16):
        part = np.float32(0.0)
        for x in w[i:i + 16]:
            part = np.float32(part + np.float32(x))
        tot += float(part)
    return np.float32(tot)


@given(seeds)
def test_weight_sums_follow_the_kernel_order(seed):
    """The stored weight sums (what a marginalised sum is compared with) are the float32
    sums in the kernel's order, bit for bit, on random networks and a wide sum."""
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=6, depth=3, max_children=20)
    kids = [sk.Product([sk.Indicator(0, a, 7), sk.Indicator(1, b, 7)])
            for a in range(7) for b in range(7)]
    w = rng.uniform(0.01, 1.0, len(kids))
    wide = sk.Sum(kids, w / w.sum())
    for net in (sk.compile(root), sk.compile(wide)):
        E = net.child_idx.shape[0]
        for i, n in enumerate(net.sum_nodes):
            w = np.asarray(net.weights[net.sum_edge_ptr[i]:net.sum_edge_ptr[i + 1]])
            assert net._wlin[E + n] == _weight_sum_reference(w)
