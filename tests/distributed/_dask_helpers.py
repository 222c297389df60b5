import numpy as np
import pytest

import spnkit
from spnkit import Categorical, Indicator, Product, Sum

distributed = pytest.importorskip("distributed")
da = pytest.importorskip("dask.array")


@pytest.fixture(scope="module")
def client():
    """A 2-worker in-process LocalCluster on loopback (fast to start on 2 shared cores)."""
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                       dashboard_address=None)
    cl = distributed.Client(cluster)
    yield cl
    cl.close()
    cluster.close()


def mixture_net(seed=0, n_vars=5, k=3, n_comp=3, categorical=False):
    """Mixture of products of per-variable indicator sums (or categorical leaves)."""
    rng = np.random.default_rng(seed)

    def leaf(v):
        if categorical:
            return Categorical(v, rng.dirichlet(np.ones(k)))
        return Sum([Indicator(v, s, k) for s in range(k)], rng.dirichlet(np.ones(k)))

    comps = [Product([leaf(v) for v in range(n_vars)]) for _ in range(n_comp)]
    return spnkit.compile(Sum(comps, rng.dirichlet(np.ones(n_comp))))


def mixture_data(n=300, n_vars=5, k=3, seed=1, missing=0.1):
    """Rows from two well separated clusters, some entries missing (-1)."""
    rng = np.random.default_rng(seed)
    z = rng.integers(0, 2, n)
    X = np.where(rng.random((n, n_vars)) < 0.8, np.where(z[:, None] == 0, 0, k - 1),
                 rng.integers(0, k, (n, n_vars)))
    X[rng.random((n, n_vars)) < missing] = -1
    return X.astype(np.int64)
