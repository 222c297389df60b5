"""The one-row upward pass (``kernels.row``) and its block plan (``layout.row_plan``).

Every query of a single row runs the row pass; batches run the batch pass. Truth:
the naive float64 evaluator of :mod:`spnkit.testing` and brute force; the batch pass
is a second, independent implementation.
"""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings

import spnkit as sk
from spnkit.compiled import SCALED_CHUNK, UPWARD_CHUNK
from spnkit.testing import naive_log_likelihood, naive_mpe, random_evidence, random_spn

from .conftest import rng_of, seeds
from .test_precision import _check


def _w(rng, k):
    return rng.dirichlet(np.ones(k))


def _leaves(rng, v, k, leaf):
    if leaf == "indicator":
        inds = [sk.Indicator(v, s, 3) for s in range(3)]
        return [sk.Sum(inds, _w(rng, 3)) for _ in range(k)]
    if leaf == "categorical":
        return [sk.Categorical(v, _w(rng, 3)) for _ in range(k)]
    return [sk.Gaussian(v, float(rng.normal()), float(rng.uniform(0.5, 2.0))) for _ in range(k)]


def _view(rng, vs, k, leaf):
    """k sums over every product of the two halves' k sums (the DGSM view shape)."""
    if len(vs) == 1:
        return _leaves(rng, vs[0], k, leaf)
    perm = list(rng.permutation(vs))
    half = len(perm) // 2
    left = _view(rng, sorted(perm[:half]), k, leaf)
    right = _view(rng, sorted(perm[half:]), k, leaf)
    prods = [sk.Product([a, b]) for a in left for b in right]
    return [sk.Sum(prods, _w(rng, len(prods))) for _ in range(k)]


def cross_net(rng, num_vars=8, k=3, decompositions=2, leaf="indicator"):
    """Views over cross products, then per decomposition the products of 4 parts' sums
    (every combination), and a root over all of them (one scale group per
    decomposition: the root's children carry different scales)."""
    prods = []
    for _ in range(decompositions):
        parts = np.array_split(rng.permutation(num_vars), 4)
        sums = [_view(rng, sorted(map(int, p)), k, leaf) for p in parts]
        prods += [sk.Product(list(c)) for c in itertools.product(*sums)]
    return sk.Sum(prods, _w(rng, len(prods)))


def _segments(net):
    """(factor count, scale-factor group, lengths) of every planned segment."""
    plan = net.layout.row_plan
    out = []
    for n in np.flatnonzero(plan[:net.num_nodes] >= 0):
        o = int(plan[n])
        nseg = int(plan[o])
        o += 1
        for _ in range(nseg):
            h, F = int(plan[o]), int(plan[o + 1])
            out.append((F, h, [int(plan[o + 3 + 2 * f]) for f in range(F)]))
            o += 2 + 2 * F
    return out


def _rows(X):
    return [X[i:i + 1] for i in range(X.shape[0])]


def test_plan_covers_the_cross_product_blocks():
    net = sk.compile(cross_net(np.random.default_rng(0)))
    segs = _segments(net)
    # leaf sums over 3 indicator rows, views over 3 x 3 products, 3**4 products of parts
    assert (1, -1, [3]) in segs
    assert (2, -1, [3, 3]) in segs
    assert sum(1 for F, h, s in segs if F == 4 and h >= 0 and s == [3, 3, 3, 3]) == 2
    # and every sum block of this network is planned
    L = net.layout
    heads = []
    for g in np.flatnonzero(L.group_kind == 2):
        n = int(L.group_ptr[g])
        while n < L.group_ptr[g + 1]:
            heads.append(n)
            n = int(L.block_end[n])
    assert heads and np.all(L.row_plan[heads] >= 0)


@pytest.mark.parametrize("leaf", ["indicator", "categorical", "gaussian"])
def test_single_rows_match_the_naive_values(leaf):
    rng = np.random.default_rng(1)
    root = cross_net(rng, leaf=leaf)
    net = sk.compile(root)
    X = random_evidence(root, rng, 12, p_missing=0.3)
    one = np.array([net.log_likelihood(x)[0] for x in _rows(X)])
    _check(one, naive_log_likelihood(root, X))
    np.testing.assert_allclose(one, net.log_likelihood(X), rtol=1e-6)
    mx = np.array([net.log_max_product(x)[0] for x in _rows(X)])
    _check(mx, naive_log_likelihood(root, X, mode="max"))


def test_fully_missing_row_is_exactly_log_one():
    net = sk.compile(cross_net(np.random.default_rng(2), num_vars=12))
    X = np.full((1, 12), -1)
    assert net.log_likelihood(X)[0] == 0.0


def test_deep_row_does_not_underflow():
    # 128 three-state variables: P(x) ~ 3**-128 ~ 2**-203, below float32's range
    rng = np.random.default_rng(3)
    root = sk.Sum(_view(rng, list(range(128)), 2, "indicator"), [0.5, 0.5])
    net = sk.compile(root)
    X = rng.integers(0, 3, (3, 128))
    one = np.array([net.log_likelihood(x)[0] for x in _rows(X)])
    assert np.all(one < -150.0)
    _check(one, net.log_likelihood(X, dtype="float64"))


def test_single_row_mpe_and_counts_match_the_batch():
    rng = np.random.default_rng(4)
    root = cross_net(rng)
    net = sk.compile(root)
    X = random_evidence(root, rng, 10, p_missing=0.4)
    for upward in ("max", "sum"):
        done, val = net.mpe(X, upward=upward)
        for i, x in enumerate(_rows(X)):
            d1, v1 = net.mpe(x, upward=upward)
            assert np.array_equal(d1[0], done[i])
            assert v1[0] == pytest.approx(val[i], rel=1e-6)
    best = [naive_mpe(root, x)[0] for x in X[:4]]
    _check(net.log_max_product(X[:4]), np.log(best))
    for upward, weighted in itertools.product(("sum", "max"), (True, False)):
        counts = sum(net.mpe_counts(x, upward, weighted)[0] for x in _rows(X))
        assert np.array_equal(counts, net.mpe_counts(X, upward, weighted)[0])


@settings(max_examples=10)
@given(seeds)
def test_random_networks_one_row_at_a_time(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=5, depth=4)
    net = sk.compile(root)
    X = random_evidence(root, rng, 8, p_missing=0.3)
    one = np.array([net.log_likelihood(x)[0] for x in _rows(X)])
    _check(one, naive_log_likelihood(root, X))
    one = np.array([net.log_max_product(x)[0] for x in _rows(X)])
    _check(one, naive_log_likelihood(root, X, mode="max"))


def test_a_single_row_chunk_inside_a_batch():
    # n = chunk + 1 rows: the last chunk is one row in a workspace of `chunk` columns
    rng = np.random.default_rng(5)
    root = cross_net(rng, num_vars=6)
    net = sk.compile(root)
    X = random_evidence(root, rng, UPWARD_CHUNK + 1, p_missing=0.3)
    _check(net.log_likelihood(X), naive_log_likelihood(root, X))
    Xm = X[:SCALED_CHUNK + 1]
    done, val = net.mpe(Xm)
    d1, v1 = net.mpe(Xm[-1:])
    assert np.array_equal(done[-1], d1[0]) and val[-1] == pytest.approx(v1[0], rel=1e-6)


def test_chunks_wider_than_one_walk_match_row_by_row():
    # an MPE / hard-EM chunk of more than walk.MAX_ROWS rows is walked 64 rows at a
    # time; every row's completion and counts must be those of the row on its own
    from spnkit.kernels.walk import MAX_ROWS

    rng = np.random.default_rng(6)
    root = cross_net(rng, num_vars=6)
    net = sk.compile(root)
    n = 2 * SCALED_CHUNK + 9
    assert SCALED_CHUNK > MAX_ROWS
    X = random_evidence(root, rng, n, p_missing=0.4)
    for upward in ("max", "sum"):
        done, val = net.mpe(X, upward=upward)
        for i, x in enumerate(_rows(X)):
            d1, v1 = net.mpe(x, upward=upward)
            assert np.array_equal(d1[0], done[i]), (upward, i)
            assert v1[0] == pytest.approx(val[i], rel=1e-6)
    for upward, weighted in itertools.product(("sum", "max"), (True, False)):
        counts = sum(net.mpe_counts(x, upward, weighted)[0] for x in _rows(X))
        assert np.array_equal(counts, net.mpe_counts(X, upward, weighted)[0])
