"""Precision the default path guarantees (docs/precision stated in spnkit/compiled.py).

Truth is computed independently in float64 (``math.fsum`` / the naive recursive
evaluator of :mod:`spnkit.testing`).
"""

import math

import numpy as np
import pytest
from hypothesis import given

import spnkit as sk
from spnkit.queries import threads_and_chunk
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


@given(seeds)
def test_fully_missing_rows_exact_on_wide_sums(seed):
    """The stored weight sums follow the kernel's order also past 16 children (float32
    partial sums added in float64), so a marginalised 49-child sum is exactly 1: a
    fully missing row gives log 1 in a batch and alone, for random weights."""
    rng = rng_of(seed)
    kids = [sk.Product([sk.Indicator(0, a, 7), sk.Indicator(1, b, 7)])
            for a in range(7) for b in range(7)]
    w = rng.uniform(0.01, 1.0, len(kids))
    net = sk.compile(sk.Sum(kids, w / w.sum()))
    X = np.full((70, 2), -1)  # more rows than one chunk
    for rows in (X, X[:1]):
        assert np.abs(net.log_likelihood(rows)).max() <= 1e-9


@pytest.mark.parametrize("threads", [2, 3])
@pytest.mark.parametrize("cap", [16, 64, 128])
def test_row_chunks_split_evenly_between_threads(monkeypatch, threads, cap):
    """Every thread gets within 16 rows of the same work, whichever way the chunks are
    dealt (contiguous or strided): 200 rows at cap 64 were 64/64/64/8 (128 vs 72)."""
    from spnkit import _numba_config

    monkeypatch.setattr(_numba_config, "num_threads", lambda: threads)
    for n in range(2, 700):
        T, B = threads_and_chunk(n, cap)
        sizes = [min(B, n - lo) for lo in range(0, n, B)]
        assert T == threads and B <= cap, (n, B)
        for deal in (lambda t, s=sizes, T=T: s[t::T],
                     lambda t, s=sizes, T=T: s[t * len(s) // T:(t + 1) * len(s) // T]):
            work = [sum(deal(t)) for t in range(T)]
            assert max(work) - min(work) <= 16, (n, B, work)
