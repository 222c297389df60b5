"""Batch inference over row-chunked Dask arrays (log-likelihood, MPE, posteriors, novelty).

The compiled network enters the graph once: scattered to every worker
(``client.scatter(net, broadcast=True)``) when a client is given or running, else
as a single ``dask.delayed`` key. Every block task then references that one key,
so the network is transferred once per worker, never once per task.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..learn import _netops

__all__ = ["log_likelihood_dask", "mpe_dask", "novelty_dask", "posterior_dask",
           "scatter_network"]


def _check(net: Any, X: Any) -> Any:
    import dask.array as da

    if not isinstance(X, da.Array):
        raise TypeError(f"X: expected a dask.array.Array of shape (n, num_vars), got "
                        f"{type(X).__name__} (wrap arrays with dask.array.from_array)")
    if X.ndim != 2:
        raise ValueError(f"X: expected a 2-D Dask array (n, num_vars), got shape {X.shape}")
    nv = _netops.num_vars(net)
    if X.shape[1] != nv:
        raise ValueError(f"X: expected {nv} columns (one per variable), got {X.shape[1]}")
    return X.rechunk({1: -1}) if X.numblocks[1] != 1 else X


def scatter_network(net: Any, client: Any = None) -> Any:
    """The network as one graph key: a broadcast Future on ``client`` (or the current
    client, if any), else a ``dask.delayed`` object. Pass the result as ``net=`` to
    the ``*_dask`` functions to reuse it across calls."""
    import dask

    if client is None:
        try:
            from distributed import get_client

            client = get_client()
        except (ImportError, ValueError):
            client = None
    if client is not None:
        return client.scatter(net, broadcast=True, hash=False)
    return dask.delayed(net, traverse=False)


def _resolve(net: Any, client: Any) -> tuple[Any, Any]:
    """(local network for checks and shapes, graph handle)."""
    if hasattr(net, "log_likelihood"):
        return net, scatter_network(net, client)
    raise TypeError(f"net: expected a compiled network, got {type(net).__name__}")


def _ll_block(block: np.ndarray, net: Any) -> np.ndarray:
    return net.log_likelihood(block) if len(block) else np.zeros(0)


def _mpe_block(block: np.ndarray, net: Any, upward: str) -> np.ndarray:
    if not len(block):
        return np.asarray(block, dtype=np.float64)
    out = net.mpe(block, upward=upward)
    return np.asarray(out[0] if isinstance(out, tuple) else out)


def _post_block(block: np.ndarray, net: Any, var: int) -> np.ndarray:
    return net.posterior(block, var)


def _novelty_block(block: np.ndarray, net: Any, class_var: int) -> np.ndarray:
    Xm = np.array(block, dtype=np.float64)
    Xm[:, class_var] = -1
    return net.log_likelihood(Xm) if len(Xm) else np.zeros(0)


def log_likelihood_dask(net: Any, X: Any, client: Any = None) -> Any:
    """log P(x) per row as a Dask array of shape (n,) (missing values marginalised)."""
    X = _check(net, X)
    _, handle = _resolve(net, client)
    return X.map_blocks(_ll_block, handle, drop_axis=1, dtype=np.float64)


def mpe_dask(net: Any, X: Any, upward: str = "max", client: Any = None) -> Any:
    """MPE completion of the missing entries, a Dask array shaped like ``X``
    (the completed rows of ``net.mpe``)."""
    X = _check(net, X)
    _, handle = _resolve(net, client)
    sample = _mpe_block(np.full((1, X.shape[1]), -1.0), net, upward)
    return X.map_blocks(_mpe_block, handle, upward, dtype=sample.dtype)


def posterior_dask(net: Any, X: Any, var: int, client: Any = None) -> Any:
    """P(X_var = k | the other observed entries) per row, a Dask array of shape (n, K)."""
    X = _check(net, X)
    _, handle = _resolve(net, client)
    k = net.posterior(np.full((1, X.shape[1]), -1.0), var).shape[1]  # also validates var
    return X.map_blocks(_post_block, handle, var, chunks=(X.chunks[0], (k,)),
                        dtype=np.float64)


def novelty_dask(net: Any, X: Any, class_var: int, client: Any = None) -> Any:
    """DGSM novelty score per row, ``log sum_y P(y) P(x | y)`` = log-likelihood with the
    class variable marginalised (low = novel), a Dask array of shape (n,)."""
    X = _check(net, X)
    if isinstance(class_var, bool) or not isinstance(class_var, (int, np.integer)) \
            or not 0 <= class_var < X.shape[1]:
        raise ValueError(f"class_var: expected a variable index in [0, {X.shape[1]}), got "
                         f"{class_var!r}")
    _, handle = _resolve(net, client)
    return X.map_blocks(_novelty_block, handle, int(class_var), drop_axis=1, dtype=np.float64)
