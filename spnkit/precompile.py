"""Compile the query kernels before the first query, several at once (a cold start).

numba compiles a kernel at its first call and caches it on disk (see
:mod:`spnkit._numba_config`). On a cold cache the first queries of a session pay for
it one kernel after another; on the DGSM network (2-core machine, 2026-12): the
log-likelihood kernel ~23 s, flows ~11 s, MPE ~9 s, node values ~5 s.

:func:`precompile` compiles them in ``len(groups)`` subprocesses at once, each on a
tiny network whose queries give the kernels the argument types every network gives
them, so the caller's first query loads them from the cache instead.
``background=True`` returns at once: the caller goes on (loading data, fitting
what does not need the kernels) and its first kernel call (:func:`spnkit._threads.run`)
waits for the subprocesses. A subprocess that fails costs only its time: the query
then compiles in process, as it would have without this (a warning says so).

Nothing happens when the kernel cache is off (``SPNKIT_NUMBA_CACHE=0``) or already
holds the big kernels.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import threading

from . import _numba_config

__all__ = ["GROUPS", "precompile", "wait"]

log = logging.getLogger(__name__)

#: the kernels compiled by each subprocess, by the query that compiles them. Every
#: kernel contains the scaled upward pass (~12 s of a cold compile): the first group
#: compiles it first (log_likelihood) and the others start once it is in the cache,
#: so it is compiled once. Measured alone: (log_likelihood, node_values) 30 s, mpe
#: 26 s, flows 28 s, each with its own upward pass.
GROUPS: tuple[tuple[str, ...], ...] = (("log_likelihood", "node_values"), ("mpe",),
                                       ("flows",))
#: how long a later group waits for the first one's upward pass in the cache
WAIT_FOR_UPWARD_S = 120.0

_lock = threading.Lock()
_pending: list[subprocess.Popen] = []


def precompile(background: bool = False,
               groups: tuple[tuple[str, ...], ...] = GROUPS) -> None:
    """Compile the query kernels into the cache, one subprocess per group.

    ``background``: return at once; the first kernel call waits (see the module)."""
    known = set(_QUERIES)
    for g in groups:
        bad = [q for q in g if q not in known]
        if bad:
            raise ValueError(f"precompile: unknown queries {bad}; expected some of "
                             f"{sorted(known)}")
    if not _numba_config.CACHE or _cache_is_warm():
        return
    procs = [subprocess.Popen([sys.executable, "-c", _WORKER, *(["@upward"] if i else []), *g],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              env={**os.environ, "NUMBA_NUM_THREADS": "1"})
             for i, g in enumerate(groups)]
    with _lock:
        _pending.extend(procs)
    if not background:
        wait()


#: the kernels a warm cache holds (their index files, ``<module>.<kernel>-<line>...nbi``)
_KERNELS = ("scaled._scaled_ll_kernel", "downward._mpe_kernel", "flow._scaled_flow_kernel",
            "nodes._scaled_nodes_kernel")


def _cache_is_warm() -> bool:
    """Every big kernel has a cache index already: then the subprocesses would only
    load them, so none is started."""
    found = _numba_config.kernel_cache_indexes()
    return all(any(f.startswith(k + "-") for f in found) for k in _KERNELS)


def wait() -> None:
    """Wait for background precompilation (if any) to finish."""
    if not _pending:  # (the common case: one list check per kernel call)
        return
    with _lock:
        procs = list(_pending)
        _pending.clear()
    for p in procs:
        _, err = p.communicate()
        if p.returncode != 0:
            tail = err.decode(errors="replace").strip().splitlines()[-1:] if err else []
            log.warning("spnkit.precompile: a kernel subprocess failed (exit %s%s); the "
                        "kernels compile at their first query instead", p.returncode,
                        f": {tail[0]}" if tail else "")


def _tiny_network():
    """Indicators and a Categorical leaf, a dense block of sums over products."""
    import numpy as np

    from .structure.nodes import Categorical, Indicator, Product, Sum

    def weights(w):
        return np.asarray(w, dtype=np.float64) / np.sum(w)

    def var_sum(v, k):
        parts = [Indicator(v, s, 3) for s in range(3)]
        return Sum(parts, weights(np.linspace(1.0, 2.0, 3) + k))

    prods = [Product([var_sum(0, a), var_sum(1, b)]) for a in range(2) for b in range(2)]
    block = [Sum(prods, weights(np.arange(1.0, 5.0) + k)) for k in range(4)]
    leaf = Categorical(2, np.array([0.2, 0.3, 0.5]))
    return Sum([Product([s, leaf]) for s in block], weights(np.ones(4)))


def _run(queries: list[str]) -> None:
    import time

    import numpy as np

    if queries and queries[0] == "@upward":
        # wait for the first group to cache the shared upward pass, then load it
        queries = queries[1:]
        t0 = time.monotonic()
        while time.monotonic() - t0 < WAIT_FOR_UPWARD_S and not any(
                f.startswith("scaled.scaled_up_chunk-")
                for f in _numba_config.kernel_cache_indexes()):
            time.sleep(0.25)

    from .compiled import compile as compile_net

    net = compile_net(_tiny_network())
    X = np.array([[0, 1, 2], [-1, 2, 0], [1, -1, -1]] * 3, dtype=np.float64)
    for q in queries:
        _QUERIES[q](net, X)


_QUERIES = {
    "log_likelihood": lambda net, X: (net.log_likelihood(X), net.log_likelihood(X[:1]),
                                      net.log_max_product(X)),
    "node_values": lambda net, X: net.node_log_values(X, [0, net.num_nodes - 1]),
    "log_path": lambda net, X: (net.log_likelihood(X, method="log"),
                                net.mpe(X, method="log"), net.sample(3, seed=0)),
    "mpe": lambda net, X: (net.mpe(X), net.mpe(X[:1]), net.mpe_counts(X)),
    "flows": lambda net, X: (net.expected_counts(X), net.log_derivatives(X),
                             net.soft_em_statistics(X, leaves=True)),
}


#: what each subprocess runs (``-c``: ``-m spnkit.precompile`` would import this module
#: twice, once through the package)
_WORKER = "import sys; from spnkit.precompile import _run; _run(sys.argv[1:])"
