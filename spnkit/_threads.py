"""Batch queries on several threads: the (``nogil``, serially compiled) kernels run on
a shared pool of Python threads.

A kernel splits its rows into chunks and works the chunks of threads ``t0..t1-1`` of
``T``, thread ``t`` with its own work buffers ``WS[t]``: the likelihood and MPE /
hard-EM kernels claim chunks one at a time from a counter of the call
(``kernels.intrinsics.atomic_add``), so a thread on a faster core takes more of
them (the cores of a shared machine often run at different speeds); kernels whose
per-thread sums depend on the split (flows, derivatives) take chunks ``t, t + T,
...``. :func:`run` calls a kernel once per thread, the calling thread taking thread 0,
and returns when all are done. The kernels release the GIL, so the threads run in
parallel.

Why not numba's ``prange``: a ``parallel=True`` compilation of a kernel took ~10 s on
a cold cache (its gufunc links in and recompiles the whole upward pass once more), a
serial one ~2.5 s, and a run used both (the serial one for single-chunk calls). With
the threads here each kernel has one compilation.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait

from . import precompile

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_pid = 0


def _workers(n: int) -> ThreadPoolExecutor:
    """A pool of at least ``n`` threads (a new one after ``fork``: threads do not survive it)."""
    global _pool, _pool_size, _pool_pid
    with _lock:
        if _pool is None or _pool_size < n or _pool_pid != os.getpid():
            old = _pool if _pool_pid == os.getpid() else None
            _pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="spnkit")
            _pool_size, _pool_pid = n, os.getpid()
            if old is not None:
                old.shutdown(wait=False)
        return _pool


def run(kernel: Callable[..., object], T: int, *args: object) -> None:
    """``kernel(*args, t, t + 1)`` for every thread ``t < T``, on ``T`` threads."""
    precompile.wait()  # (kernels being compiled in the background: see spnkit.precompile)
    if T <= 1:
        kernel(*args, 0, 1)
        return
    pool = _workers(T - 1)
    futures = [pool.submit(kernel, *args, t, t + 1) for t in range(1, T)]
    try:
        kernel(*args, 0, 1)
    finally:
        wait(futures)
    for f in futures:
        f.result()
