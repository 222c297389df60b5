"""Scale out on Dask: distributed EM training and batch inference.

EM statistics are sums over rows, so one EM iteration is a map (E step per chunk
on the workers, numba kernels) and a reduce (``EMStats`` addition), then the
M step on the driver. The compiled network is sent to every worker once; each
iteration only the parameter vector is broadcast. Inference is a ``map_blocks``
over a row-chunked Dask array.

Needs the ``[dask]`` extra (``dask`` and ``distributed``).
"""

from .fit import ClusterStats, fit_distributed
from .inference import (
    log_likelihood_dask,
    mpe_dask,
    novelty_dask,
    posterior_dask,
    scatter_network,
)
from .pipeline import map_to_npz, npz_array

__all__ = [
    "ClusterStats",
    "fit_distributed",
    "log_likelihood_dask",
    "map_to_npz",
    "mpe_dask",
    "novelty_dask",
    "npz_array",
    "posterior_dask",
    "scatter_network",
]
