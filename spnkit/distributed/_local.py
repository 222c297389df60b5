"""Per-thread copies of a network on a worker.

A ``CompiledSPN`` keeps reusable work buffers, so one object must not run two
kernels at once; several worker threads (``threads_per_worker > 1``, or several
in-process workers) each get their own copy of the network they were sent.
"""

from __future__ import annotations

import threading
import weakref
from typing import Any

_TLS = threading.local()


def thread_copy(net: Any) -> Any:
    """This thread's private copy of ``net`` (made once per thread and network)."""
    cache = getattr(_TLS, "nets", None)
    if cache is None:
        cache = _TLS.nets = weakref.WeakKeyDictionary()
    local = cache.get(net)
    if local is None:
        local = cache[net] = net.copy()
    return local


_SLOTS: dict[tuple[str, int], dict[str, Any]] = {}
_SLOTS_LOCK = threading.Lock()


def thread_slot(key: str) -> dict[str, Any]:
    """A per-thread dict for ``key`` (e.g. one training run's network copy)."""
    with _SLOTS_LOCK:
        return _SLOTS.setdefault((key, threading.get_ident()), {})


def forget(key: str) -> None:
    """Drop every thread's slot ``key`` (callable from any thread)."""
    with _SLOTS_LOCK:
        for k in [k for k in _SLOTS if k[0] == key]:
            del _SLOTS[k]
