"""The machine's own two-core scaling, measured beside spnkit's threads (benchmarks only).

Two worker processes, each pinned to one core and running one-thread log-likelihood
calls of the benchmark network, timed alone and at the same time. Two independent
processes share nothing but the machine, so

    (rate of both at once) / (rate of the faster core alone)

is what two cores give this work at that moment, with no threading in it: the peer for
"2 threads / 1 thread". On the shared VMs here it moves with the minute (1.8 to 2.6 in
ten rounds of one run), and one core often runs a third slower than the other.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from multiprocessing.connection import Connection

import numba
from dgsm_net import build_dgsm_net, random_grids
from timing import seconds_per_call


def _worker(cpu: int, n: int, conn: Connection) -> None:
    """Pinned to ``cpu``, one numba thread: time ``n`` grids' log-likelihood on request
    (a request is the minimum time of one measurement; ``None`` ends the worker)."""
    import spnkit as sk

    os.sched_setaffinity(0, {cpu})
    numba.set_num_threads(1)
    net = sk.compile(build_dgsm_net())
    X = random_grids(n, seed=1)
    net.log_likelihood(X)
    conn.send("ready")
    while (min_time := conn.recv()) is not None:
        conn.send(seconds_per_call(lambda: net.log_likelihood(X), min_time))


class CorePair:
    """Two pinned one-thread workers (the first two cores of this process's affinity).

    ``with CorePair(1024) as pair: pair.seconds((0, 1), 0.1)`` times both at once."""

    def __init__(self, n: int) -> None:
        self.cpus = sorted(os.sched_getaffinity(0))[:2]
        if len(self.cpus) < 2:
            raise RuntimeError(f"CorePair needs two cores in this process's affinity, "
                               f"got {self.cpus}")
        self.n = n
        self._conns: list[Connection] = []
        self._procs: list[mp.Process] = []

    def __enter__(self) -> CorePair:  # noqa: PYI034
        ctx = mp.get_context("spawn")  # (a fork would copy this process's numba threads)
        for cpu in self.cpus:
            here, there = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(cpu, self.n, there), daemon=True)
            p.start()
            self._conns.append(here)
            self._procs.append(p)
        for c in self._conns:
            if c.recv() != "ready":
                raise RuntimeError("a CorePair worker did not start")
        return self

    def seconds(self, which: tuple[int, ...], min_time: float) -> list[float]:
        """Seconds per call of the workers ``which`` (indices into ``cpus``), all timed at once."""
        for i in which:
            self._conns[i].send(min_time)
        return [self._conns[i].recv() for i in which]

    def __exit__(self, *exc: object) -> None:
        for c in self._conns:
            try:
                c.send(None)
            except OSError:
                pass
        for p in self._procs:
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()
