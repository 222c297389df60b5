"""The benchmarks' timing loop (one copy, shared by bench_inference and bench_mixture)."""

from __future__ import annotations

import time
from collections.abc import Callable


def seconds_per_call(fn: Callable[[], object], min_time: float,
                     clock: Callable[[], float] = time.perf_counter) -> float:
    """Seconds per call of ``fn``, repeated until ``min_time`` of ``clock`` has passed."""
    k, t0 = 0, clock()
    while True:
        fn()
        k += 1
        dt = clock() - t0
        if dt >= min_time:
            return dt / k
