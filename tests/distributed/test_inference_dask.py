"""Batch inference over Dask arrays equals the single-process calls; the network is one key."""

import numpy as np
import pytest
from _dask_helpers import da, mixture_data, mixture_net

from spnkit.distributed import (
    log_likelihood_dask,
    mpe_dask,
    novelty_dask,
    posterior_dask,
    scatter_network,
)


@pytest.fixture(scope="module")
def net_and_data():
    X = mixture_data(n=200)
    return mixture_net(seed=4), X, da.from_array(X, chunks=(45, -1))


def test_log_likelihood_matches_single_process_and_sums_to_one(client, net_and_data):
    net, X, dX = net_and_data
    out = log_likelihood_dask(net, dX, client=client)
    assert isinstance(out, da.Array) and out.shape == (200,)
    np.testing.assert_allclose(out.compute(), net.log_likelihood(X), rtol=1e-12)
    # independent truth: the probabilities of all 3**5 complete rows sum to one
    grid = np.stack(np.meshgrid(*[range(3)] * 5, indexing="ij"), -1).reshape(-1, 5)
    total = np.exp(log_likelihood_dask(net, da.from_array(grid, chunks=(50, -1))).compute())
    assert total.sum() == pytest.approx(1.0, abs=1e-6)  # float32 kernels


def test_mpe_and_posterior_match_single_process(client, net_and_data):
    net, X, dX = net_and_data
    comp = mpe_dask(net, dX, client=client)
    assert comp.shape == X.shape
    np.testing.assert_array_equal(comp.compute(), net.mpe(X)[0])
    post = posterior_dask(net, dX, 2, client=client)
    assert post.shape == (200, 3)
    p = post.compute()
    np.testing.assert_allclose(p, net.posterior(X, 2), rtol=1e-12)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-9)


def test_novelty_is_loglik_with_the_class_variable_marginalised(client, net_and_data):
    net, X, dX = net_and_data
    Xm = X.copy()
    Xm[:, 0] = -1
    got = novelty_dask(net, dX, 0, client=client).compute()
    np.testing.assert_allclose(got, net.log_likelihood(Xm), rtol=1e-12)


def test_network_is_a_single_graph_key_for_all_blocks(client, net_and_data):
    net, _, dX = net_and_data
    out = log_likelihood_dask(net, dX, client=client)
    graph = dict(out.__dask_graph__())
    deps = [{str(d) for d in t.dependencies} for k, t in graph.items() if "_ll_block" in str(k)]
    assert len(deps) == dX.numblocks[0] == 5
    shared = set.intersection(*deps)
    # every block task depends on the same scattered network key
    assert [d for d in shared if d.startswith("CompiledSPN-")] != []
    handle = scatter_network(net, client)
    assert str(handle.key).startswith("CompiledSPN-")


def test_inference_input_errors(net_and_data):
    net, X, dX = net_and_data
    with pytest.raises(TypeError, match="dask.array.Array"):
        log_likelihood_dask(net, X)
    with pytest.raises(ValueError, match="expected 5 columns"):
        log_likelihood_dask(net, da.zeros((4, 3), chunks=(2, -1)))
    with pytest.raises(ValueError, match="class_var"):
        novelty_dask(net, dX, 9)
