"""Distributed EM: E step per chunk on Dask workers, reduce, M step on the driver.

:class:`ClusterStats` is the "statistics source" that :func:`spnkit.learn.fit`
uses when it is given ``client=``: it places the data on the workers once,
scatters the compiled network once (broadcast to every worker), and for each
iteration broadcasts only the parameter dict, maps the E step over the chunks,
tree-reduces the :class:`~spnkit.learn.stats.EMStats` on the workers and returns
the total. Everything else (smoothing schedule, initial/accumulated counts,
stopping, history, checkpoints) is the single-machine ``fit`` loop, so the result
equals single-machine training up to the floating-point order of the sums.

Each iteration's statistics must cover exactly the rows counted when the data was
placed; if not (a lost chunk), or a worker dies, the iteration is run again (up
to ``retries`` times) and then fails loudly, never silently training on less data.
"""

from __future__ import annotations

import logging
import os
import threading
import time
import uuid
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..learn import _netops
from ..learn.stats import EMStats

__all__ = ["ClusterStats", "IncompleteStatistics", "fit_distributed"]

log = logging.getLogger("spnkit.distributed")

_FAN_IN = 8


class IncompleteStatistics(RuntimeError):
    """An iteration's statistics did not cover every training row, even after retries."""


# ---------------------------------------------------------------- worker side
def _apply_params(net: Any, params: dict[str, np.ndarray]) -> None:
    """Set the parameters exactly (no renormalisation, so workers match the driver bit for bit)."""
    net.set_weights(np.array(params["weights"], dtype=np.float64), normalize=False)
    for kind, _, old in _netops.leaf_groups(net):
        new = {k: np.asarray(params[f"leaf.{kind}.{k}"]) for k in old
               if f"leaf.{kind}.{k}" in params}
        if new:
            _netops.set_leaf_params(net, kind, dict(old, **new))


#: per training run (engine id): (parameter version, the network with those parameters)
_NETS: dict[str, tuple[int, Any]] = {}
_NETS_LOCK = threading.Lock()


def _worker_net(net: Any, params: dict[str, np.ndarray] | None, engine: str, version: int) -> Any:
    """This worker's network with the parameters of ``version`` (shared by its threads).

    The scattered network is never mutated (with an in-process cluster it may be the
    driver's own object): each new parameter version gets a copy that shares the
    layout (copy-on-write parameters). Queries are thread-safe, so all threads of
    the worker use the same copy.
    """
    with _NETS_LOCK:
        got = _NETS.get(engine)
        if got is not None and got[0] == version:
            return got[1]
    local = net.copy()
    if params is not None:
        _apply_params(local, params)
    with _NETS_LOCK:
        got = _NETS.get(engine)
        if got is None or got[0] < version:
            _NETS[engine] = (version, local)
    return local


def _forget(engine: str) -> None:
    with _NETS_LOCK:
        _NETS.pop(engine, None)


def _parts(chunk: Any) -> list[np.ndarray]:
    """A chunk is an array or (dask bag partition) a list of arrays."""
    if isinstance(chunk, (list, tuple)):
        return [np.asarray(c) for c in chunk]
    return [np.asarray(chunk)]


def _load_npy(path: str) -> np.ndarray:
    return np.load(path)


def _count_rows(net: Any, chunk: Any) -> int:
    n = 0
    for part in _parts(chunk):
        if part.size == 0:
            continue
        n += len(_netops.check_data(net, part))
    return n


def _chunk_stats(net: Any, params: dict[str, np.ndarray], engine: str, version: int, chunk: Any,
                 hard: bool, upward: str, weighted: bool, learn_leaves: bool
                 ) -> tuple[EMStats | None, list[float]]:
    """E step of one chunk on a worker: (statistics, [seconds])."""
    from ..learn.em import e_step

    t0 = time.perf_counter()
    local = _worker_net(net, params, engine, version)
    stats = None
    for part in _parts(chunk):
        if part.size == 0:
            continue
        st = e_step(local, part, hard=hard, upward=upward, weighted=weighted,
                    learn_leaves=learn_leaves)
        stats = st if stats is None else stats + st
    return stats, [time.perf_counter() - t0]


def _chunk_loglik(net: Any, params: dict[str, np.ndarray], engine: str, version: int,
                  chunk: Any) -> tuple[EMStats | None, list[float]]:
    t0 = time.perf_counter()
    local = _worker_net(net, params, engine, version)
    n, ll = 0, 0.0
    for part in _parts(chunk):
        if part.size == 0:
            continue
        n += len(part)
        ll += float(np.sum(local.log_likelihood(part)))
    return EMStats(n, ll, np.zeros(0)), [time.perf_counter() - t0]


def _add(*items: tuple[EMStats | None, list[float]]) -> tuple[EMStats | None, list[float]]:
    total, times = None, []
    for st, t in items:
        times.extend(t)
        if st is not None:
            total = st if total is None else total + st
    return total, times


# ---------------------------------------------------------------- driver side
def _failures(distributed: Any) -> tuple[type[BaseException], ...]:
    """Exceptions that mean "a worker or its data was lost", across distributed versions."""
    import asyncio

    names = [("scheduler", "KilledWorker"), ("comm", "CommClosedError"),
             ("client", "FutureCancelledError")]
    found = [getattr(getattr(distributed, mod, None), name, None) for mod, name in names]
    return tuple(e for e in found if isinstance(e, type)) + (asyncio.CancelledError, OSError)


def _is_dask_array(X: Any) -> bool:
    return type(X).__module__.startswith("dask.array") and hasattr(X, "to_delayed")


def _is_dask_bag(X: Any) -> bool:
    return type(X).__module__.startswith("dask.bag") and hasattr(X, "to_delayed")


class ClusterStats:
    """Training data placed on a Dask cluster, and the distributed E step over it.

    Args:
        client: a ``distributed.Client`` (any scheduler: ``LocalCluster`` or an address).
        net: the compiled network (its structure is scattered once to every worker).
        X: a Dask array of shape (n, num_vars) chunked by rows, a list of ``.npy``
            file paths (readable by the workers; one chunk per file), or a Dask bag
            whose partitions hold arrays of rows.
        retries: how many times an iteration is re-run after a worker failure or a
            sample-count mismatch before :class:`IncompleteStatistics` is raised.

    The data is loaded into worker memory once (``client.compute``/``client.map``,
    so Dask can recompute a chunk a dead worker held) and its row count is recorded;
    every iteration's statistics are checked against it.
    """

    def __init__(self, client: Any, net: Any, X: Any, retries: int = 2) -> None:
        if not hasattr(client, "submit") or not hasattr(client, "scatter"):
            raise TypeError(f"client: expected a distributed.Client, got {type(client).__name__}")
        if isinstance(retries, bool) or not isinstance(retries, (int, np.integer)) or retries < 0:
            raise ValueError(f"retries: expected an int >= 0, got {retries!r}")
        self.client = client
        self.retries = int(retries)
        self.engine = uuid.uuid4().hex
        self.version = 0
        self.timings: list[dict[str, Any]] = []
        self.net_future = client.scatter(net, broadcast=True, hash=False)
        self.chunks = self._place(X, net)
        rows = client.gather(client.map(_count_rows, [self.net_future] * len(self.chunks),
                                        self.chunks, pure=False))
        self.rows = [int(r) for r in rows]
        self.n = int(sum(self.rows))
        if self.n == 0:
            raise ValueError("X: expected at least one row of training data, got 0 rows")

    def _place(self, X: Any, net: Any) -> list[Any]:
        c = self.client
        if _is_dask_array(X):
            if X.ndim != 2:
                raise ValueError(f"X: expected a 2-D Dask array (n, num_vars), got {X.ndim}-D "
                                 f"shape {X.shape}")
            nv = _netops.num_vars(net)
            if X.shape[1] != nv:
                raise ValueError(f"X: expected {nv} columns (one per variable), got {X.shape[1]}")
            if X.numblocks[1] != 1:
                X = X.rechunk({1: -1})
            return list(c.compute(list(X.to_delayed().ravel())))
        if _is_dask_bag(X):
            return list(c.compute(list(X.to_delayed())))
        if isinstance(X, Sequence) and not isinstance(X, (str, bytes)) and len(X) and all(
                isinstance(p, (str, os.PathLike)) for p in X):
            paths = [os.fspath(p) for p in X]
            return list(c.map(_load_npy, paths, pure=False))
        raise TypeError("X: with client=, expected a Dask array chunked by rows, a list of "
                        f".npy file paths or a Dask bag of row arrays, got {type(X).__name__}")

    def _run(self, net: Any, fn: Any, *args: Any) -> EMStats:
        """Broadcast the parameters, map ``fn`` over the chunks, reduce, check the row count."""
        import distributed

        c = self.client
        t0 = time.perf_counter()
        self.version += 1
        # a list, not the dict: scatter(dict) would scatter each value under its dict key
        params_f = c.scatter([_netops.get_params(net)], broadcast=True, hash=False)[0]
        t_scatter = time.perf_counter() - t0
        last_error = None
        for attempt in range(self.retries + 1):
            t1 = time.perf_counter()
            try:
                futs = [c.submit(fn, self.net_future, params_f, self.engine, self.version, ch,
                                 *args, pure=False) for ch in self.chunks]
                keep = [futs]  # hold every level: a released future loses its dependants
                while len(futs) > 1:
                    futs = [c.submit(_add, *futs[i : i + _FAN_IN], pure=False)
                            for i in range(0, len(futs), _FAN_IN)]
                    keep.append(futs)
                stats, chunk_seconds = futs[0].result()
                del keep
            except _failures(distributed) as exc:
                last_error = f"{type(exc).__name__}: {exc}"
                log.warning("distributed E step failed (%s), attempt %d of %d", last_error,
                            attempt + 1, self.retries + 1)
                continue
            got = 0 if stats is None else stats.n
            if got == self.n:
                self.timings.append({"scatter_params": t_scatter,
                                     "map_reduce": time.perf_counter() - t1,
                                     "chunk_seconds": chunk_seconds, "attempts": attempt + 1})
                return stats
            last_error = f"statistics cover {got} rows, expected {self.n}"
            log.warning("distributed E step: %s, attempt %d of %d", last_error, attempt + 1,
                        self.retries + 1)
        raise IncompleteStatistics(f"distributed E step failed after {self.retries + 1} attempts: "
                                   f"{last_error}")

    def e_step(self, net: Any, hard: bool = False, upward: str = "sum", weighted: bool = True,
               learn_leaves: bool = False) -> EMStats:
        """The summed E-step statistics of all chunks under ``net``'s current parameters."""
        return self._run(net, _chunk_stats, hard, upward, weighted, learn_leaves)

    def mean_loglik(self, net: Any) -> float:
        """Mean log-likelihood of all rows under ``net``'s current parameters."""
        return self._run(net, _chunk_loglik).mean_loglik

    def close(self) -> None:
        """Drop the worker-side copies of the network (the data futures go with this object)."""
        try:
            self.client.run(_forget, self.engine)
        except Exception:
            log.debug("could not clear worker copies of the network", exc_info=True)


def fit_distributed(net: Any, X: Any, client: Any, method: str = "hard_em", *,
                    retries: int = 2, **kwargs: Any) -> Any:
    """Train ``net`` in place on a Dask cluster; same options and result as :func:`spnkit.learn.fit`.

    ``X`` is a Dask array chunked by rows, a list of ``.npy`` paths or a Dask bag of
    row arrays (see :class:`ClusterStats`); ``method`` is ``"hard_em"`` or
    ``"soft_em"``. Returns the :class:`~spnkit.learn.history.FitHistory`.
    """
    from ..learn.fit import fit

    engine = ClusterStats(client, net, X, retries=retries)
    try:
        return fit(net, X, method=method, estep=engine, **kwargs)
    finally:
        engine.close()
