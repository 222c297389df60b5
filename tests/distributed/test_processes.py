"""Across process boundaries (network and statistics serialised): still equal to one machine."""

import numpy as np
from _dask_helpers import da, distributed, mixture_data, mixture_net

from spnkit.distributed import fit_distributed, log_likelihood_dask


def test_worker_processes_train_and_infer_like_one_machine():
    X = mixture_data()
    opts = {"method": "soft_em", "max_iter": 3, "tol": 0.0, "init": "random", "seed": 5,
            "smoothing": 0.1}
    ref = mixture_net()
    ref.fit(X, **opts)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"})
    client = distributed.Client(cluster)
    try:
        got = mixture_net()
        fit_distributed(got, da.from_array(X, chunks=(100, -1)), client, **opts)
        np.testing.assert_allclose(got.weights, ref.weights, rtol=1e-10, atol=1e-12)
        ll = log_likelihood_dask(got, da.from_array(X, chunks=(100, -1)), client=client)
        np.testing.assert_allclose(ll.compute(), ref.log_likelihood(X), rtol=1e-10)
    finally:
        client.close()
        cluster.close()
