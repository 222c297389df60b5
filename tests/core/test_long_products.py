"""Products of many factors on the default float32 path (tracked products).

A product of hundreds or thousands of small factors (a mixture component over every
cell of a grid, as the DGSM mixture network has) is far below float32 range; the
scaled kernels track its exponent in its own scale group (``kernels.scaled``,
group kind 4). Truth is independent of the kernels: float64 sums of logs in numpy
for the mixtures, the naive evaluator of :mod:`spnkit.testing` for the small
networks. The ``no_redo`` fixture (conftest) fails a test as soon as one row is sent to the
float64 log-space path, so the scaled kernels are what is tested.
"""

import numpy as np
import pytest
from scipy.special import logsumexp

import spnkit as sk
from spnkit.kernels.scaled import LONG_PRODUCT
from spnkit.testing import naive_edge_posteriors, naive_log_likelihood

from .test_precision import _check

STATES = 3


def _mixture(rng, cells, comps, classes=None):
    """root = [sum_c prior_c [Y=c]] sum_k w_ck prod_v sum_s theta_ckvs [x_v = s].

    Returns (root, params) with params = (log prior (C,), log w (C, K), log theta
    (C, K, cells, STATES)); Y is variable ``cells`` when ``classes`` is given.
    """
    C = classes or 1
    theta = rng.dirichlet(np.full(STATES, 0.5), size=(C, comps, cells)) * 0.97 + 0.01
    w = rng.dirichlet(np.ones(comps), size=C)
    prior = rng.dirichlet(np.ones(C))
    ind = [[sk.Indicator(v, s, STATES) for s in range(STATES)] for v in range(cells)]
    tops = []
    for c in range(C):
        prods = [sk.Product([sk.Sum(ind[v], theta[c, k, v]) for v in range(cells)])
                 for k in range(comps)]
        mix = sk.Sum(prods, w[c])
        tops.append(mix if classes is None else
                    sk.Product([sk.Indicator(cells, c, C), mix], name=f"class{c}"))
    root = tops[0] if classes is None else sk.Sum(tops, prior)
    return root, (np.log(prior), np.log(w), np.log(theta))


def _truth(params, X, cells):
    """(n, C) log P(x, y=c) (a missing cell adds 0; Y missing or equal to c)."""
    lprior, lw, lt = params
    x = X[:, :cells].astype(np.int64)
    obs = x >= 0
    # (n, C, K): sum over observed cells of log theta
    per = np.take_along_axis(lt[None], np.where(obs, x, 0)[:, None, None, :, None],
                             axis=-1)[..., 0]
    comp = np.where(obs[:, None, None, :], per, 0.0).sum(axis=-1) + lw[None]
    out = logsumexp(comp, axis=-1) + lprior[None]
    if X.shape[1] > cells:
        y = X[:, cells]
        C = lprior.size
        out = np.where((y[:, None] < 0) | (y[:, None] == np.arange(C)[None]), out, -np.inf)
    return out


def _grids(rng, n, cells, missing=0.2):
    X = rng.integers(0, STATES, (n, cells))
    X[rng.random((n, cells)) < missing] = -1
    return X


def test_long_products_are_tracked():
    rng = np.random.default_rng(0)
    root, _ = _mixture(rng, LONG_PRODUCT + 1, 2)
    net = sk.compile(root)
    long = np.diff(net.child_ptr) > LONG_PRODUCT
    prods = np.flatnonzero((net.kind == 3) & long)
    assert prods.size == 2
    lay = net.layout
    assert np.all(lay.group_kind[lay.node_grp[prods]] == 4)
    assert np.all(lay.buffer_row[prods] >= 0)
    # one node per tracked group
    assert np.unique(lay.node_grp[prods]).size == 2


@pytest.mark.parametrize("cells", [1176, 5000])
def test_product_of_thousands_of_small_factors(cells, no_redo):
    rng = np.random.default_rng(cells)
    root, params = _mixture(rng, cells, 2)
    net = no_redo(sk.compile(root))
    X = _grids(rng, 40, cells)
    X[0] = -1
    truth = _truth(params, X, cells)[:, 0]
    assert truth[1:].max() < -1000  # far below float32 (and float64) range
    for rows in (slice(None), slice(3, 4)):
        _check(net.log_likelihood(X[rows]), truth[rows])
    assert net.log_likelihood(X[:1])[0] == 0.0


def test_mixture_network_stays_on_fast_path(no_redo):
    # DGSM-mixture shape: per class, components that are products over 1176 cell sums
    rng = np.random.default_rng(1)
    cells, C = 1176, 2
    root, params = _mixture(rng, cells, 3, classes=C)
    net = no_redo(sk.compile(root))
    X = np.column_stack([_grids(rng, 30, cells), rng.integers(-1, C, 30)])
    X[0] = -1
    joint = _truth(params, X, cells)
    _check(net.log_likelihood(X), logsumexp(joint, axis=1))
    _check(net.log_likelihood(X[5:6]), logsumexp(joint[5:6], axis=1))
    # class posteriors as the DGSM computes them: the class products' log values
    # (log P(x | y=c), without the prior)
    Xu = X.copy()
    Xu[:, cells] = -1
    classes = [net.index_of(f"class{c}") for c in range(C)]
    _check(net.node_log_values(Xu, classes), _truth(params, Xu, cells) - params[0])
    # soft-EM statistics, max-product and MPE against the float64 log-space path
    c32, ll32, _ = net.soft_em_statistics(X)
    _check(ll32, logsumexp(joint, axis=1))
    ref = sk.compile(root)
    c64, _, _ = ref.soft_em_statistics(X, method="log")
    np.testing.assert_allclose(c32, c64, rtol=1e-5, atol=1e-6)
    _check(net.log_max_product(X), ref.log_max_product(X, method="log"))
    Xm = X[:8].copy()
    Xm[:, : cells // 2] = -1
    got, val = net.mpe(Xm)
    want, wval = ref.mpe(Xm, method="log")
    np.testing.assert_array_equal(got, want)
    _check(val, wval)
    counts, _ = net.mpe_counts(X)
    np.testing.assert_array_equal(counts, ref.mpe_counts(X, method="log")[0])


def test_mixture_log_derivatives_unlabelled(no_redo):
    rng = np.random.default_rng(2)
    cells, C = 300, 2
    root, _ = _mixture(rng, cells, 3, classes=C)
    net = no_redo(sk.compile(root))
    X = np.column_stack([_grids(rng, 12, cells, missing=0.5), np.full(12, -1)])
    got = net.log_derivatives(X)
    ind = np.flatnonzero(net.kind == 0)
    ref = sk.compile(root).log_derivatives(X, method="log")
    # (each factor carries its own float32 rounding: products of hundreds of them are
    # good to ~1e-6 relative, the bound of the other derivative tests is 1e-5)
    np.testing.assert_allclose(got[:, ind], ref[:, ind], rtol=1e-5, atol=1e-5)


def _small_long_net(rng):
    """Products of 9-12 factors over binary variables: indicators straight in the
    product (exact zeros), per-variable sums and Categorical leaves."""
    n = 12
    names = iter(range(10**6))

    def factor(v, how):
        if how == 0:
            return sk.Indicator(v, int(rng.integers(2)), 2)
        if how == 1:
            return sk.Sum([sk.Indicator(v, 0, 2), sk.Indicator(v, 1, 2)],
                          rng.dirichlet(np.ones(2)) * 0.9 + 0.05, name=f"s{next(names)}")
        return sk.Categorical(v, rng.dirichlet(np.ones(2)) * 0.98 + 0.01)

    prods = []
    for _ in range(4):
        k = int(rng.integers(LONG_PRODUCT + 1, n + 1))
        vs = list(range(k))
        rest = list(range(k, n))
        kids = [factor(v, int(rng.integers(3))) for v in vs]
        if rest:
            kids.append(sk.Product([factor(v, 1) for v in rest]))
        prods.append(sk.Product(kids))
    return sk.Sum(prods, rng.dirichlet(np.ones(len(prods))), name="root")


@pytest.mark.parametrize("seed", range(6))
def test_tracked_products_match_brute_force(seed):
    rng = np.random.default_rng(10 + seed)
    root = _small_long_net(rng)
    net = sk.compile(root)
    assert np.any(net.layout.group_kind == 4)
    X = rng.integers(0, 2, (30, 12))
    X[rng.random((30, 12)) < 0.4] = -1
    _check(net.log_likelihood(X), naive_log_likelihood(root, X))
    _check(net.log_max_product(X), naive_log_likelihood(root, X, mode="max"))
    counts, _ = net.expected_counts(X)
    ref = np.zeros(net.weights.size)
    s_of = {int(s): i for i, s in enumerate(net.sum_nodes)}
    for x in X:
        if np.isfinite(naive_log_likelihood(root, x[None])[0]):
            for (node, i), p in naive_edge_posteriors(root, x).items():
                ref[net.sum_edge_ptr[s_of[net.index_of(node.name)]] + i] += p
    np.testing.assert_allclose(counts, ref, rtol=1e-5, atol=1e-7)
    d32 = net.log_derivatives(X)
    d64 = net.log_derivatives(X, method="log")
    fin = np.isfinite(d64)
    assert np.array_equal(np.isfinite(d32), fin)
    np.testing.assert_allclose(d32[fin], d64[fin], rtol=1e-6, atol=1e-6)
