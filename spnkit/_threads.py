"""Batch queries on several threads: the (``nogil``, serially compiled) kernels run on
a shared pool of Python threads.

A kernel splits its rows into chunks and works the chunks of threads ``t0..t1-1`` of
``T``, thread ``t`` with its own work buffers ``WS[t]``. :func:`run` calls a kernel
once per thread, the calling thread taking thread 0, and returns when all are done.
The kernels release the GIL, so the threads run in parallel. Kernels whose per-thread
sums depend on the split (flows, derivatives) take chunks ``t, t + T, ...``.

The likelihood and MPE / hard-EM kernels take a :class:`Split` instead (:func:`run_split`):
each thread owns an equal run of chunks of whole 16-row vectors, works its own first
and then takes what is left of the others' (``kernels.claim.claim_chunk``, one atomic
counter per thread), so a thread on a faster core takes more of them (the two vCPUs
of the machines here often run at different speeds for seconds at a time). Every
row's answer is the same whichever thread and chunk width computed it (the tests
check this bit for bit).

Not done: dealing the rows by each thread's measured rows per second. Built and
measured (session 12, DGSM network, B=1024, two threads): the thread given more rows
measured faster per row (forced 640 / 384 rows: 41 vs 30 rows/ms; 384 / 640: 30 vs 44),
so the estimates drifted to 640 / 384 on cores of equal speed, and such a split was
~10 % slower than 512 / 512. (Not the chunk width alone: chunks of 512 against 256
rows on two threads, 0.97-1.0x.) Against equal runs: 1.003x (median of 12
alternations); for one 40 s stretch 1.33x slower than one shared counter.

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
from itertools import pairwise
from typing import NamedTuple

import numpy as np

from . import precompile

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_pid = 0

#: rows of one float32 vector of the kernels' inner loops (16 x 4 bytes): a chunk of
#: 33 rows cost as much as one of 48 (MPE, DGSM network, one thread: 32 rows 4.3 ms,
#: 33 rows 5.2, 39 rows 5.9-7.2, 48 rows 5.0-5.3)
VECTOR = 16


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


# ---------------------------------------------------------------------- chunk runs
class Split(NamedTuple):
    """One call's ``n`` rows dealt to ``T`` threads.

    Chunk ``c`` is rows ``bounds[c]:bounds[c + 1]`` (at most ``width`` of them: the
    work buffers' columns); thread ``t`` owns chunks ``own[t]:own[t + 1]``; ``nxt[t]``
    counts the claims on thread ``t``'s chunks (the kernels update it)."""

    T: int
    width: int
    bounds: np.ndarray
    own: np.ndarray
    nxt: np.ndarray

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """(bounds, own, nxt): the kernel arguments before ``t0, t1``."""
        return self.bounds, self.own, self.nxt


def split(n: int, T: int, cap: int, widest: int) -> Split:
    """``n`` rows on ``T`` threads (one for one row): an equal run of rows each (a whole
    number of :data:`VECTOR` rows once each thread has two vectors), in about ``rows /
    cap`` chunks per thread of at most ``widest`` rows, every chunk but the call's last
    a whole number of vectors."""
    T = 1 if n <= 1 else max(T, 1)
    q = VECTOR if n >= 2 * T * VECTOR else 1
    bounds, own, lo = [0], [0], 0
    for t in range(T):
        hi = n if t == T - 1 else max(lo, min(n, round((t + 1) * n / (T * q)) * q))
        bounds += _chunk_ends(lo, hi, cap, widest)
        own.append(len(bounds) - 1)
        lo = hi
    width = max((b - a for a, b in pairwise(bounds)), default=1)
    own_a = np.array(own, dtype=np.int64)
    return Split(T, width, np.array(bounds, dtype=np.int64), own_a, own_a[:-1].copy())


def _chunk_ends(lo: int, hi: int, cap: int, widest: int) -> list[int]:
    """The ends of about ``(hi - lo) / cap`` chunks of rows ``lo:hi``, whole vectors but
    the last."""
    m = hi - lo
    if m <= 0:
        return []
    k = max(1, round(m / cap), -(-m // widest))
    vec = m // VECTOR
    if vec < k:  # (fewer rows than vectors to deal: one chunk, or unaligned ones)
        return [lo + (j * m) // k for j in range(1, k + 1)]
    # (the first chunks round their share of vectors up; the last also takes the rows
    # past the last whole vector, and more chunks keep it within widest)
    while hi - (lo - (-(k - 1) * vec // k) * VECTOR) > widest:
        k += 1
    return [lo - (-j * vec // k) * VECTOR for j in range(1, k)] + [hi]


def run_split(kernel: Callable[..., object], s: Split, *args: object) -> None:
    """``kernel(*args, *s.arrays, t, t + 1)`` on ``s.T`` threads."""
    run(kernel, s.T, *args, *s.arrays)
