"""MPE against brute-force maximisation, and hard-EM counts against a naive walk."""

import numpy as np
import pytest
from hypothesis import given

import spnkit as sk
from spnkit.testing import (
    naive_log_likelihood,
    naive_mpe,
    naive_sum_max_down,
    naive_true_mpe,
    naive_value,
    random_evidence,
    random_spn,
)

from .conftest import rng_of, seeds

CATEGORICAL = ("indicator", "categorical", "bernoulli")


def _is_among(row, candidates):
    return any(np.array_equal(np.nan_to_num(row), np.nan_to_num(c)) for c in candidates)


@given(seeds)
def test_mpe_value_and_state_equal_brute_force_max_product(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(1, 5)), leaf_kinds=CATEGORICAL)
    net = sk.compile(root)
    X = random_evidence(root, rng, 6, p_missing=0.5)
    for method in ("scaled", "log"):
        Xc, val = net.mpe(X, method=method)
        for i, x in enumerate(X):
            best, argmaxes = naive_mpe(root, x)
            assert np.exp(val[i]) == pytest.approx(best, rel=1e-4)
            obs = x >= 0
            np.testing.assert_array_equal(Xc[i][obs], x[obs])  # evidence unchanged
            # the returned completion attains the maximum of the max-product network
            assert naive_value(root, Xc[i], "max") == pytest.approx(best, rel=1e-4)
            assert _is_among(Xc[i], argmaxes)


@given(seeds)
def test_mpe_on_selective_network_is_the_true_mpe(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(2, 5)), selective=True)
    net = sk.compile(root)
    assert net.report.is_selective is True
    X = random_evidence(root, rng, 5, p_missing=0.6)
    Xc, val = net.mpe(X)
    for i, x in enumerate(X):
        best, _ = naive_true_mpe(root, x)
        assert naive_value(root, Xc[i]) == pytest.approx(best, rel=1e-4)
        assert np.exp(val[i]) == pytest.approx(best, rel=1e-4)


def test_argmax_of_marginals_differs_from_max_product_mpe():
    # P(x0, x1): mixture of two point masses and a diffuse component
    i = {(v, s): sk.Indicator(v, s, 2) for v in range(2) for s in range(2)}
    a = sk.Product([i[0, 0], i[1, 0]])  # (0, 0) with weight 0.4
    b = sk.Product([i[0, 1], i[1, 1]])  # (1, 1) with weight 0.35
    c = sk.Product([sk.Sum([i[0, 0], i[0, 1]], [0.1, 0.9]), sk.Sum([i[1, 0], i[1, 1]], [0.1, 0.9])])
    root = sk.Sum([a, b, c], [0.4, 0.35, 0.25])
    net = sk.compile(root)
    Xc, val = net.mpe(np.array([[-1, -1]]))
    np.testing.assert_array_equal(Xc[0], [0, 0])  # max-product picks the 0.4 point mass
    assert np.exp(val[0]) == pytest.approx(0.4)
    # marginals: P(x0=1) = 0.35 + 0.25*0.9 = 0.575 > 0.5, same for x1 -> (1, 1)
    m0 = np.exp(net.log_likelihood(np.array([[1, -1]])))[0]
    m1 = np.exp(net.log_likelihood(np.array([[-1, 1]])))[0]
    assert m0 > 0.5 and m1 > 0.5
    # ... and the true joint MPE is (1, 1) (0.35 + 0.25*0.81 = 0.5525 > 0.4 + 0.0025)
    p11 = np.exp(net.log_likelihood(np.array([[1, 1]])))[0]
    p00 = np.exp(net.log_likelihood(np.array([[0, 0]])))[0]
    assert p11 > p00


@given(seeds)
def test_sum_upward_max_downward_matches_naive_walk(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(1, 5)))
    net = sk.compile(root)
    X = random_evidence(root, rng, 5, p_missing=0.5)
    Xc, val = net.mpe(X, upward="sum")
    for i, x in enumerate(X):
        ref, _ = naive_sum_max_down(root, x, upward="sum")
        np.testing.assert_allclose(Xc[i], ref, atol=1e-12)
    np.testing.assert_allclose(val, naive_log_likelihood(root, Xc, "max"), atol=1e-4)


def _edge_slot(net, node_name, i):
    s = int(net.layout.sum_pos[net.index_of(node_name)])
    return int(net.sum_edge_ptr[s]) + i


@given(seeds)
def test_mpe_counts_count_each_reached_sum_edge(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(1, 5)))
    net = sk.compile(root)
    X = random_evidence(root, rng, 8, p_missing=0.4)
    for upward in ("sum", "max"):
        for weighted in (True, False):
            counts, total = net.mpe_counts(X, upward=upward, weighted=weighted)
            ref = np.zeros_like(counts)
            tied = np.zeros_like(counts)
            for x in X:
                _, chosen, ties = naive_sum_max_down(
                    root, x, weighted=weighted, upward=upward, return_ties=True
                )
                one = np.zeros_like(counts)
                for node, i in chosen:
                    one[_edge_slot(net, node.name, i)] += 1
                if ties:  # an exact tie: any maximiser is right; leave the row out
                    tied += net.mpe_counts(x[None], upward=upward, weighted=weighted)[0]
                else:
                    ref += one
            np.testing.assert_array_equal(counts - tied, ref)
            expect = naive_log_likelihood(root, X, upward).sum()
            assert total == pytest.approx(expect, rel=1e-5, abs=1e-4)


def test_mpe_fills_gaussian_with_mean_and_keeps_dtype():
    root = sk.Product([sk.Gaussian(0, 1.5, 2.0), sk.Sum([sk.Indicator(1, 0), sk.Indicator(1, 1)],
                                                        [0.2, 0.8])])
    net = sk.compile(root)
    Xc, _ = net.mpe(np.array([[np.nan, -1.0], [0.3, 0.0]]))
    np.testing.assert_allclose(Xc, [[1.5, 1.0], [0.3, 0.0]])
    cat = sk.compile(sk.Sum([sk.Indicator(0, 0), sk.Indicator(0, 1)], [0.2, 0.8]))
    out, _ = cat.mpe(np.array([[-1]], dtype=np.int32))
    assert out.dtype == np.int32 and out[0, 0] == 1


def _named_block_net(rng, k=4):
    """DGSM-shaped dense blocks (k sums per region sharing one child list of virtual
    2-factor products of two regions' sums), every sum named."""
    count = iter(range(10**6))

    def region(children):
        return [sk.Sum(children, rng.dirichlet(np.ones(len(children))), name=f"s{next(count)}")
                for _ in range(k)]

    leaf = [region([sk.Indicator(v, s, 3) for s in range(3)]) for v in range(6)]

    def cross(a, b):
        return region([sk.Product([x, y]) for x in a for y in b])

    top = cross(cross(cross(leaf[0], leaf[1]), cross(leaf[2], leaf[3])), cross(leaf[4], leaf[5]))
    return sk.Sum(top, rng.dirichlet(np.ones(k)), name="root")


@pytest.mark.parametrize("seed,k", [(0, 4), (1, 4), (2, 4), (3, 9)])
def test_mpe_counts_on_dense_blocks_match_naive_walk(seed, k):
    # batched blocks: the per-block argmax of the unweighted choice, the pair and fused
    # product paths, and the downward pass over a chunk's rows at once (k = 9: sums of
    # 81 children, walked row by row, not with walk.LOCAL_MASK_CHILDREN masks)
    rng = np.random.default_rng(seed)
    root = _named_block_net(rng, k)
    net = sk.compile(root)
    X = rng.integers(0, 3, (70, 6))
    X[rng.random((70, 6)) < 0.05] = -1  # (more missing cells: more exact ties)
    for upward in ("sum", "max"):
        for weighted in (True, False):
            counts, _ = net.mpe_counts(X, upward=upward, weighted=weighted)
            ref = np.zeros_like(counts)
            tied = np.zeros_like(counts)
            n_tied = 0
            for x in X:
                _, chosen, ties = naive_sum_max_down(root, x, weighted=weighted, upward=upward,
                                                     return_ties=True)
                single = net.mpe_counts(x[None], upward=upward, weighted=weighted)[0]
                if ties:
                    tied += single
                    n_tied += 1
                    continue
                one = np.zeros_like(counts)
                for node, i in chosen:
                    one[_edge_slot(net, node.name, i)] += 1
                np.testing.assert_array_equal(single, one)  # the one-row walk
                ref += one
            assert n_tied < len(X) // 2
            np.testing.assert_array_equal(counts - tied, ref)
            done, _ = net.mpe(X, upward=upward)
            if weighted:
                want = [naive_sum_max_down(root, x, upward=upward)[0] for x in X]
                np.testing.assert_array_equal(done, np.array(want))


@pytest.mark.parametrize("children", [32767, 40000])
def test_choices_of_a_sum_with_tens_of_thousands_of_children(children):
    # 32767 children: the largest sum whose recorded choices are int16
    # (kernels.walk.ARG_DTYPE); 40000: int32 choices (queries.arg_dtype). The winning
    # child is placed near the end, where a narrower type would wrap.
    rng = np.random.default_rng(children)
    tables = rng.dirichlet(np.ones(3), size=children)
    w = rng.uniform(0.5, 1.0, children)
    tables[children - 2] = [0.98, 0.01, 0.01]  # x = 0: child children - 2 wins
    tables[children - 1] = [0.01, 0.01, 0.98]  # x = 2 and x missing: the last child
    w[children - 2], w[children - 1] = 1.9, 2.0  # no ties: the last child wins a missing x
    root = sk.Sum([sk.Categorical(0, t) for t in tables], w / w.sum())
    net = sk.compile(root)
    from spnkit import queries
    assert queries.arg_dtype(net.layout) == (np.int16 if children <= 32767 else np.int32)
    X = np.array([[0], [2], [-1], [1]])
    wn = w / w.sum()
    best = np.argmax(wn[:, None] * tables, axis=0)  # the chosen child per state
    best_missing = np.argmax(wn * tables.max(axis=1))
    assert (best[0], best[2], best_missing) == (children - 2, children - 1, children - 1)
    got, val = net.mpe(X)
    assert got[:3, 0].tolist() == [0, 2, 2]
    np.testing.assert_allclose(val[:3], np.log([wn[children - 2] * 0.98, wn[-1] * 0.98,
                                                wn[-1] * 0.98]), rtol=1e-6)
    counts, _ = net.mpe_counts(X)
    want = np.zeros(children)
    for k in (best[0], best[2], best_missing, best[1]):  # rows x = 0, 2, missing, 1
        want[k] += 1
    np.testing.assert_array_equal(counts, want)
