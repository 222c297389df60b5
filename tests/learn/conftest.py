import numpy as np
import pytest

import spnkit
from spnkit import Indicator, Product, Sum


def compile_net(root):
    return spnkit.compile(root)


def var_sum(v, w, k=2):
    return Sum([Indicator(v, s, k) for s in range(k)], w)


def tiny_mixture(rng, n_comp=2, n_vars=2, k=2):
    """Mixture of products of per-variable indicator sums, random weights."""
    comps = [Product([var_sum(v, rng.dirichlet(np.ones(k)), k) for v in range(n_vars)])
             for _ in range(n_comp)]
    return Sum(comps, rng.dirichlet(np.ones(n_comp)))


def shared_dag(rng):
    """A small DAG: two roots' children share sub-networks (per-node counting matters)."""
    a = [var_sum(0, rng.dirichlet(np.ones(2))) for _ in range(2)]
    b = [var_sum(1, rng.dirichlet(np.ones(2))) for _ in range(2)]
    c = [var_sum(2, rng.dirichlet(np.ones(3)), 3) for _ in range(2)]
    p = [Product([a[i], b[j]]) for i in range(2) for j in range(2)]
    m = [Sum(p, rng.dirichlet(np.ones(4))) for _ in range(2)]
    top = [Product([m[i], c[j]]) for i in range(2) for j in range(2)]
    return Sum(top, rng.dirichlet(np.ones(4)))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
