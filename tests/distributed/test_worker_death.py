"""A worker that dies during an iteration: the chunk is recomputed, no row is lost."""

import threading
import time

import numpy as np
import pytest
from _dask_helpers import da, distributed, mixture_data, mixture_net

from spnkit.distributed import fit as dfit
from spnkit.distributed import fit_distributed

_REAL = dfit._chunk_stats
_KILL = {"armed": False, "killed": None}
_LOCK = threading.Lock()


def _killing_chunk_stats(*args):
    """The first chunk task closes the worker it runs on, then never returns a result."""
    with _LOCK:
        kill = _KILL["armed"]
        _KILL["armed"] = False
    if kill:
        w = distributed.get_worker()
        _KILL["killed"] = w.address
        w.loop.add_callback(w.close)
        time.sleep(2.0)
        return None, [0.0]  # never delivered: the worker is gone
    return _REAL(*args)


def test_training_survives_a_worker_dying_mid_iteration(monkeypatch):
    X = mixture_data()
    opts = {"method": "hard_em", "max_iter": 3, "tol": 0.0, "init": "random", "seed": 3,
            "smoothing": 1.0}
    ref = mixture_net()
    ref.fit(X, **opts)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                       dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        monkeypatch.setattr(dfit, "_chunk_stats", _killing_chunk_stats)
        _KILL.update(armed=True, killed=None)
        got = mixture_net()
        fit_distributed(got, da.from_array(X, chunks=(60, -1)), client, retries=2, **opts)
        assert _KILL["killed"] is not None  # a worker really died
        assert len(client.scheduler_info()["workers"]) == 1
        np.testing.assert_allclose(got.weights, ref.weights, rtol=1e-10, atol=1e-12)
    finally:
        client.close()
        cluster.close()


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__, "-q"])
