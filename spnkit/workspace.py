"""The work buffers of a compiled network's queries (the workspace part of
``CompiledSPN``, issue 12 item 2).

Buffers are per thread (two threads querying one network never share one), reused
between calls of the same shape, and never pickled or copied: a copy or an unpickled
network starts with an empty workspace. The first axis of every buffer is the batch
thread ``t`` of :mod:`spnkit._threads` (``T`` threads x ``B`` columns).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from .layout import RowMap


@dataclass(frozen=True)
class WorkSizes:
    """The network sizes the buffers depend on."""

    num_nodes: int
    num_vars: int
    max_fanin: int
    max_block: int  # sums in the largest dense block


class Workspace:
    """This thread's reusable work buffers for one network."""

    def __init__(self, sizes: WorkSizes) -> None:
        self.sizes = sizes
        self._tls = threading.local()

    def fresh(self) -> Workspace:
        """An empty workspace for the same sizes (for a copy of the network)."""
        return Workspace(self.sizes)

    def __getstate__(self) -> dict[str, WorkSizes]:
        return {"sizes": self.sizes}

    def __setstate__(self, state: dict[str, WorkSizes]) -> None:
        self.__init__(state["sizes"])

    def buffer(self, name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
        """This thread's buffer ``name`` of this shape and dtype: a C-contiguous prefix of
        one flat array per (name, dtype), grown to the largest size asked for (zeros
        when grown; otherwise whatever the last call left). Queries of different
        shapes (MPE chunks, then likelihood chunks) reuse it instead of reallocating
        and touching fresh pages on every switch."""
        cache = getattr(self._tls, "ws", None)
        if cache is None:
            cache = self._tls.ws = {}
        dt = np.dtype(dtype)
        size = int(np.prod(shape, dtype=np.int64))
        flat = cache.get((name, dt.str))
        if flat is None or flat.size < size:
            flat = np.zeros(max(size, 1), dtype=dt)
            cache[(name, dt.str)] = flat
        return flat[:size].reshape(shape)

    def scaled(self, T: int, B: int, rows: RowMap) -> tuple[np.ndarray, ...]:
        """The scaled upward pass's buffers (M, SC, FAC, XT, W32, W64, WI, A, A64, AI) for
        T threads x B columns on the rows and scale slots ``rows`` (``Layout.rows`` or
        ``Layout.live``; the last tuple is kept: same-size calls cost one lookup)."""
        key = (T, B, rows.num_rows, rows.num_slots)
        last = getattr(self._tls, "scaled_ws", None)
        if last is not None and last[0] == key:
            return last[1]
        s = self.sizes
        G, nv, K = rows.num_slots, max(s.num_vars, 1), s.max_block
        ws = (self.buffer("M", (T, rows.num_rows, B), np.float32),
              self.buffer("SC", (T, G, B), np.int64),
              self.buffer("FAC", (T, G, B), np.float32),
              self.buffer("XT", (T, nv, B), np.float64),
              # row 3 also holds one block's child values in single-row chunks
              self.buffer("W32", (T, 4, max(B, s.max_fanin)), np.float32),
              self.buffer("W64", (T, 1, B), np.int64),
              self.buffer("WI", (T, 3, B), np.int32),
              # block accumulators and best values (float32), wide-sum partial sums
              self.buffer("A", (T, 2, K, B), np.float32),
              self.buffer("A64", (T, K, B), np.float64),
              # block choices, two rows per sum (read one, write the other)
              self.buffer("AI", (T, 2, K, B), np.int32))
        self._tls.scaled_ws = (key, ws)
        return ws

    def log_values(self, T: int, B: int, name: str = "V") -> np.ndarray:
        """A float64 node-value buffer of the log-space pass (T x nodes x B)."""
        return self.buffer(name, (T, self.sizes.num_nodes, B), np.float64)
