"""Chunk claiming for the kernels that take a :class:`spnkit._threads.Split`."""

from __future__ import annotations

from .._numba_config import njit_serial
from .intrinsics import atomic_add


@njit_serial
def claim_chunk(own, nxt, t):
    """The next chunk for thread ``t``: its own (chunks ``own[t]:own[t + 1]``) in
    order, then what is left of threads ``t + 1, t + 2, ...``'s; -1 when every chunk
    is taken. Each chunk goes to exactly one thread: the claims on thread ``u``'s
    chunks all count on ``nxt[u]``."""
    T = own.shape[0] - 1
    for k in range(T):
        u = (t + k) % T
        ci = atomic_add(nxt, u, 1)
        if ci < own[u + 1]:
            return ci
    return -1
