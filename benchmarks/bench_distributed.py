"""Distributed EM benchmark: one EM iteration of the DGSM-size network on Dask vs one process.

Network: ``benchmarks/dgsm_net.py`` (162,868 weights). Data: ``--n`` random 3-state
grids (default 100,000; 1176 cells each) in chunks of ``--chunk`` rows, generated
*on the workers* from per-chunk seeds (the driver never holds the whole data set).

Measured:
- single process: one hard-EM iteration (E step over the same chunks + M step),
  numba using ``--threads`` threads;
- cluster: a ``LocalCluster`` of ``--workers`` worker processes, one Dask thread and
  ``--threads // --workers`` numba threads each: setup (scatter the network once,
  place the data), then per iteration the parameter broadcast, the map-reduce wall
  time, the per-chunk E-step times on the workers, and the M step on the driver;
- overhead per iteration = iteration wall time - the busiest worker's E-step time
  (= serialisation, scheduling, reduction and result transfer).

Extrapolation to M machines (``--machines``, default 10), from measured times only:
``T(M) = ceil(C / M) * t_chunk + overhead + t_M``, with C chunks, ``t_chunk`` the
median per-chunk E-step time on one worker, ``overhead`` the per-iteration overhead
measured on the local cluster, and ``t_M`` the driver's M step. It assumes each
machine is like one local worker (same cores per worker), chunks spread evenly, and
an overhead that does not grow with M; the broadcast and the reduce tree do grow
(about log8(C) levels, and one parameter copy per machine), so read it as a lower
bound on time (upper bound on speed-up).

Run: ``python benchmarks/bench_distributed.py`` (full: 100k grids) or
``--n 10000`` for a short run. The machine is shared: wall-clock, single run.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def make_chunk(rows: int, seed: int) -> np.ndarray:
    """One chunk of random grids (int8, values 0..2), reproducible from its seed."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, 3, (rows, 1176)).astype(np.int8)


def chunk_sizes(n: int, chunk: int) -> list[int]:
    return [min(chunk, n - i) for i in range(0, n, chunk)]


def single_process(net, sizes: list[int], seed: int) -> dict[str, float]:
    from spnkit.learn.em import e_step, m_step

    work = net.copy()
    e_step(work, make_chunk(10, 0), hard=True)  # warm-up (numba cache load)
    t0 = time.perf_counter()
    stats, per_chunk = None, []
    for i, rows in enumerate(sizes):
        X = make_chunk(rows, seed + i)
        t1 = time.perf_counter()
        st = e_step(work, X, hard=True, upward="sum")
        per_chunk.append(time.perf_counter() - t1)
        stats = st if stats is None else stats + st
    t_e = time.perf_counter() - t0
    t1 = time.perf_counter()
    m_step(work, stats, smoothing=1.0, prior_counts=20.0)
    t_m = time.perf_counter() - t1
    return {"e": t_e, "m": t_m, "chunk_median": float(np.median(per_chunk)),
            "mean_ll": stats.mean_loglik}


def cluster_run(net, sizes: list[int], seed: int, workers: int, threads: int,
                iters: int) -> dict[str, float]:
    import dask
    import dask.array as da
    from distributed import Client, LocalCluster
    from distributed.protocol import serialize_bytes

    from spnkit.distributed import ClusterStats
    from spnkit.learn.em import m_step

    t0 = time.perf_counter()
    blob = serialize_bytes(net)
    t_ser = time.perf_counter() - t0
    per_worker = max(1, threads // workers)
    env = {"NUMBA_NUM_THREADS": str(per_worker), "OMP_NUM_THREADS": "1"}
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, env=env)
    client = Client(cluster)
    try:
        blocks = [da.from_delayed(dask.delayed(make_chunk)(rows, seed + i), (rows, 1176),
                                  dtype=np.int8) for i, rows in enumerate(sizes)]
        X = da.concatenate(blocks, axis=0)
        t0 = time.perf_counter()
        engine = ClusterStats(client, net, X)
        t_setup = time.perf_counter() - t0
        work = net.copy()
        walls, ms, lls = [], [], []
        for _ in range(iters + 1):  # the first iteration also loads the numba cache
            t0 = time.perf_counter()
            stats = engine.e_step(work, hard=True, upward="sum")
            t_mr = time.perf_counter() - t0
            lls.append(stats.mean_loglik)
            t1 = time.perf_counter()
            m_step(work, stats, smoothing=1.0, prior_counts=20.0)
            ms.append(time.perf_counter() - t1)
            walls.append(t_mr)
        tm = engine.timings[1:]
        chunk_times = [s for t in tm for s in t["chunk_seconds"]]
        t_chunk = float(np.median(chunk_times))
        # busiest worker ~ total chunk time / workers (chunks spread evenly by Dask)
        busiest = float(np.mean([sum(t["chunk_seconds"]) / workers for t in tm]))
        wall = float(np.mean(walls[1:]))
        scatter = float(np.mean([t["scatter_params"] for t in tm]))
        engine.close()
        return {"serialise_net_s": t_ser, "net_bytes": len(blob), "setup": t_setup,
                "wall": wall, "scatter": scatter, "busiest": busiest,
                "overhead": wall - busiest, "chunk_median": t_chunk, "m": float(np.mean(ms)),
                "first_wall": walls[0], "mean_ll": lls[0]}
    finally:
        client.close()
        cluster.close()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100_000, help="number of grids")
    ap.add_argument("--chunk", type=int, default=5_000, help="rows per chunk")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2, help="cores to use in total")
    ap.add_argument("--iters", type=int, default=2, help="timed cluster iterations")
    ap.add_argument("--machines", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    os.environ.setdefault("NUMBA_NUM_THREADS", str(args.threads))

    from dgsm_net import build_dgsm_net

    import spnkit

    t0 = time.perf_counter()
    net = spnkit.compile(build_dgsm_net(0))
    t_build = time.perf_counter() - t0
    sizes = chunk_sizes(args.n, args.chunk)
    C = len(sizes)
    print(f"DGSM-size network: {net.num_nodes} nodes, {net.weights.size} weights "
          f"(built in {t_build:.1f} s); {args.n} grids in {C} chunks of <= {args.chunk} rows")
    one = single_process(net, sizes, args.seed)
    print(f"single process ({args.threads} numba threads): E {one['e']:.2f} s + "
          f"M {one['m']:.3f} s = {one['e'] + one['m']:.2f} s per iteration; "
          f"median chunk {one['chunk_median']:.3f} s")
    cl = cluster_run(net, sizes, args.seed, args.workers, args.threads, args.iters)
    print(f"cluster ({args.workers} worker processes x "
          f"{max(1, args.threads // args.workers)} numba threads):")
    print(f"- network: {cl['net_bytes'] / 1e6:.1f} MB serialised in "
          f"{cl['serialise_net_s']:.3f} s; setup (scatter network once, place and count "
          f"data) {cl['setup']:.2f} s")
    print(f"- per iteration: {cl['wall']:.2f} s map-reduce + M {cl['m']:.3f} s = "
          f"{cl['wall'] + cl['m']:.2f} s (first iteration {cl['first_wall']:.2f} s, "
          "numba cache load)")
    print(f"- of which parameter broadcast {cl['scatter'] * 1e3:.1f} ms; busiest worker's "
          f"E steps {cl['busiest']:.2f} s; overhead (serialisation, scheduling, reduce) "
          f"{cl['overhead']:.2f} s = {100 * cl['overhead'] / cl['wall']:.0f}% of the wall time")
    print(f"- median chunk E step on a worker: {cl['chunk_median']:.3f} s")
    print(f"- first iteration's mean LL {cl['mean_ll']:.6f} vs single process "
          f"{one['mean_ll']:.6f} (same start, same data): "
          f"{'equal' if math.isclose(cl['mean_ll'], one['mean_ll'], rel_tol=1e-9) else 'DIFFER'}")
    M = args.machines
    t_m = (math.ceil(C / M) * cl["chunk_median"] + cl["overhead"] + cl["m"])
    print(f"extrapolation to {M} machines (each like one local worker): "
          f"ceil({C}/{M}) x {cl['chunk_median']:.3f} s + overhead {cl['overhead']:.2f} s + "
          f"M {cl['m']:.3f} s = {t_m:.2f} s per iteration "
          f"({(one['e'] + one['m']) / t_m:.1f}x the single process)")


if __name__ == "__main__":
    main()
