"""Batch queries on several threads: the (``nogil``, serially compiled) kernels run on
a shared pool of Python threads.

A kernel splits its rows into chunks and works the chunks of threads ``t0..t1-1`` of
``T``, thread ``t`` with its own work buffers ``WS[t]``. :func:`run` calls a kernel
once per thread, the calling thread taking thread 0, and returns when all are done.
The kernels release the GIL, so the threads run in parallel. Kernels whose per-thread
sums depend on the split (flows, derivatives) take chunks ``t, t + T, ...``.

The likelihood and MPE / hard-EM kernels take a :class:`Split` instead (:func:`run_split`):
each thread owns a run of chunks sized by how fast that thread went in recent calls,
works its own first and then takes what is left of the others'
(``kernels.claim.claim_chunk``, one atomic counter per thread). The two vCPUs of the
machines here often run at different speeds for seconds at a time (one call's
threads: 10.8 ms for one half of the rows, 14.5 ms for the other); with chunks dealt
equally and claimed from one counter, the faster thread then idles while the slower
one finishes its last chunk. Every row's answer is the same whichever thread and chunk
width computed it (the tests check this bit for bit), so the split changes times only.

Why not numba's ``prange``: a ``parallel=True`` compilation of a kernel took ~10 s on
a cold cache (its gufunc links in and recompiles the whole upward pass once more), a
serial one ~2.5 s, and a run used both (the serial one for single-chunk calls). With
the threads here each kernel has one compilation.
"""

from __future__ import annotations

import os
import threading
import time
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

#: how far one call moves a thread's speed estimate towards the rate it just had
SPEED_STEP = 0.3
#: a thread's speed estimate stays within [1/LIMIT, LIMIT] times the threads' mean
SPEED_LIMIT = 2.0
#: rows of one float32 vector of the kernels' inner loops (16 x 4 bytes): a chunk of
#: 33 rows cost as much as one of 48 (MPE, DGSM network, one thread: 32 rows 4.3 ms,
#: 33 rows 5.2, 39 rows 5.9-7.2, 48 rows 5.0-5.3)
VECTOR = 16
_speed: list[float] = []  # per thread slot, relative (mean about 1)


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
    _run(kernel, T, args, None)


def _run(kernel, T: int, args: tuple, seconds: list[float] | None) -> None:
    precompile.wait()  # (kernels being compiled in the background: see spnkit.precompile)
    if T <= 1:
        kernel(*args, 0, 1)
        return
    call = kernel if seconds is None else _timed(kernel, seconds)
    pool = _workers(T - 1)
    futures = [pool.submit(call, *args, t, t + 1) for t in range(1, T)]
    try:
        call(*args, 0, 1)
    finally:
        wait(futures)
    for f in futures:
        f.result()


def _timed(kernel, seconds: list[float]):
    """``kernel``, writing the seconds thread ``t`` took into ``seconds[t]``."""
    def call(*args):
        t = args[-2]  # (the arguments end with t, t + 1)
        start = time.perf_counter()
        kernel(*args)
        seconds[t] = time.perf_counter() - start
    return call


# ---------------------------------------------------------------------- speed-sized chunks
class Split(NamedTuple):
    """One call's ``n`` rows dealt to ``T`` threads.

    Chunk ``c`` is rows ``bounds[c]:bounds[c + 1]`` (at most ``width`` of them: the
    work buffers' columns); thread ``t`` owns chunks ``own[t]:own[t + 1]``; ``nxt[t]``
    counts the claims on thread ``t``'s chunks and ``done[t]`` the rows thread ``t``
    worked (the kernels update both). ``timed``: the call's speeds feed the next splits."""

    T: int
    width: int
    bounds: np.ndarray
    own: np.ndarray
    nxt: np.ndarray
    done: np.ndarray
    timed: bool = False

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """(bounds, own, nxt, done): the kernel arguments before ``t0, t1``."""
        return self.bounds, self.own, self.nxt, self.done


def shares(T: int) -> list[float]:
    """The fraction of a large call's rows each of ``T`` threads owns (sums to 1): in
    proportion to the threads' speed estimates, each within ``[1/SPEED_LIMIT,
    SPEED_LIMIT]`` (so a thread's share is at least ``1 / (1 + (T - 1) SPEED_LIMIT**2)``)."""
    with _lock:
        s = [_speed[t] if t < len(_speed) else 1.0 for t in range(T)]
    s = [min(max(x, 1.0 / SPEED_LIMIT), SPEED_LIMIT) for x in s]
    tot = sum(s)
    return [x / tot for x in s]


def split(n: int, T: int, cap: int, widest: int) -> Split:
    """``n`` rows on ``T`` threads (one for one row) in about ``rows / cap`` chunks per
    thread of at most ``widest`` rows, every chunk but the last a whole number of
    :data:`VECTOR` rows. A call of at least ``T * cap`` rows is dealt by the threads'
    :func:`shares` (and timed, see :func:`run_split`); a smaller one equally (the
    per-chunk costs, not the cores' speeds, then decide its threads' times)."""
    if n <= 1 or T <= 1:
        bounds = [0, n] if 0 < n <= cap else [0] + _chunk_ends(0, n, cap, widest)
        width = max((b - a for a, b in pairwise(bounds)), default=1)
        return Split(1, width, np.array(bounds, dtype=np.int64),
                     np.array((0, len(bounds) - 1), dtype=np.int64), np.zeros(1, dtype=np.int64),
                     np.zeros(1, dtype=np.int64))
    timed = n >= T * cap
    share = shares(T) if timed else [1.0 / T] * T
    q = VECTOR if n >= 2 * T * VECTOR else 1  # (whole vectors once each thread has some)
    bounds, own, lo, acc = [0], [0], 0, 0.0
    for t in range(T):
        acc += share[t]
        hi = n if t == T - 1 else max(lo, min(n, round(acc * n / q) * q))
        bounds += _chunk_ends(lo, hi, cap, widest)
        own.append(len(bounds) - 1)
        lo = hi
    width = max((b - a for a, b in pairwise(bounds)), default=1)
    own_a = np.array(own, dtype=np.int64)
    return Split(T, width, np.array(bounds, dtype=np.int64), own_a, own_a[:-1].copy(),
                 np.zeros(T, dtype=np.int64), timed)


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
    """``kernel(*args, *s.arrays, t, t + 1)`` on ``s.T`` threads, then each thread's
    rows per second feed the speed estimates of the next calls' splits."""
    if s.T == 1:
        _run(kernel, 1, args + s.arrays, None)
        return
    seconds = [0.0] * s.T
    _run(kernel, s.T, args + s.arrays, seconds)
    if s.timed:
        _learn_speeds(s.done, seconds)


def _learn_speeds(done: np.ndarray, seconds: list[float]) -> None:
    """Move each thread's speed estimate :data:`SPEED_STEP` of the way to its rows per
    second in this call, relative to the threads' mean. (Dealing rows by these rates
    converges to the split at which the threads finish together.)"""
    rows = done.tolist()
    if min(rows) <= 0 or min(seconds) <= 0.0:
        return
    rate = [r / s for r, s in zip(rows, seconds)]
    mean = sum(rate) / len(rate)
    with _lock:
        _speed.extend([1.0] * (len(rate) - len(_speed)))
        for t, r in enumerate(rate):
            rel = min(max(r / mean, 1.0 / SPEED_LIMIT), SPEED_LIMIT)
            _speed[t] += SPEED_STEP * (rel - _speed[t])
