"""Inference benchmark on a DGSM-size network (not a test; prints a table).

    python benchmarks/bench_inference.py [--quick] [--spflow] [--startup]
        [--before OLD_SOURCE_TREE [--rounds N]] [--json out.json] [--cpu-time]

Side by side in one run: spnkit on the indicator form and on the ``Categorical``-leaf
form of the network, a plain layered torch implementation of the same network
(``benchmarks/torch_spn.py``; torch is a benchmark-only extra), SPFlow where
installed (``--spflow``), and with ``--before DIR`` the same spnkit measurements of
another source tree (e.g. a checkout of main) run in a subprocess in the same run,
alternated with this tree's (``--rounds`` times, medians), printed as a before/after
table with ratios. Also: MPE ms per grid, one hard-EM
iteration over 2000 grids, 2 threads vs 1 thread beside two pinned one-thread
processes at once (the machine's own two-core scaling, ``core_pair.py``), the machine
load.

Measures, on the network of ``benchmarks/dgsm_net.py`` (1176 three-state variables,
~54.5k nodes): node/edge/parameter counts, compile time (layout; kernel JIT cold
and from the numba cache, in fresh subprocesses), log-likelihood samples/s at
batch 1, 64 and 1024 with full evidence and with 25% missing, MPE ms per grid at
batch 1 and 64, peak memory, cached start-up (import + load + first query), and
side by side the machine's numpy float32 exp and matmul rates, our rate as a
fraction of the exp-bound limit (exp rate x cores / nodes per sample), and SPFlow
(``--spflow``; the same network built from SPFlow 1.x modules, one module per
region) where importable. Reported times are medians over repeats.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from core_pair import CorePair
from dgsm_net import build_dgsm_net, random_grids
from timing import seconds_per_call

import spnkit as sk

#: the clock of every rate: wall time, or with ``--cpu-time`` (SPNKIT_BENCH_CPU_TIME=1)
#: the process CPU time, which other processes sharing the core do not inflate
#: (meaningful for single-threaded runs only)
CLOCK = time.process_time if os.environ.get("SPNKIT_BENCH_CPU_TIME") == "1" else time.perf_counter


def median_rate(fn, n_items: int, repeats: int, min_time: float = 0.2) -> float:
    """Median items/s over ``repeats`` runs (each run repeats fn until min_time)."""
    fn()  # warm-up
    rates = []
    for _ in range(repeats):
        rates.append(n_items / seconds_per_call(fn, min_time, CLOCK))
    return statistics.median(rates)


def exp_rate() -> float:
    x = np.random.default_rng(0).uniform(-10, 0, 4_000_000).astype(np.float32)
    out = np.empty_like(x)
    return median_rate(lambda: np.exp(x, out=out), x.size, 5)


def matmul_gflops() -> float:
    a = np.random.default_rng(0).random((1024, 1024), dtype=np.float32)
    b = np.random.default_rng(1).random((1024, 1024), dtype=np.float32)
    return median_rate(lambda: a @ b, 2 * 1024**3, 5) / 1e9


def subprocess_time(code: str, env: dict[str, str]) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, **env}, check=True, cwd=HERE)
    return json.loads(out.stdout.strip().splitlines()[-1])


STARTUP_CODE = """
import json, sys, time
t0 = time.perf_counter()
import numpy as np
import spnkit as sk
t1 = time.perf_counter()
net = sk.load(sys.argv[1] if len(sys.argv) > 1 else {path!r})
t2 = time.perf_counter()
X = np.zeros((1, net.num_vars), dtype=np.int64)
net.log_likelihood(X)
t3 = time.perf_counter()
net.mpe(X)
t4 = time.perf_counter()
print(json.dumps({{"import": t1 - t0, "load": t2 - t1, "first_ll": t3 - t2,
                  "first_mpe": t4 - t3, "total": t3 - t0}}))
"""


def spflow_bench(quick: bool) -> dict[str, float] | str:
    """The same structure from SPFlow 1.x modules (one module per region)."""
    try:
        import itertools  # noqa: F401

        import torch
        from spflow.meta.data import Scope
        from spflow.modules.leaves import Categorical
        from spflow.modules.products import OuterProduct
        from spflow.modules.sums import Sum
        from spflow.utils.cache import Cache
    except Exception as exc:  # noqa: BLE001
        return f"not available ({type(exc).__name__}: {exc})"
    torch.set_num_threads(numba.get_num_threads())  # the same thread count as spnkit
    rng = np.random.default_rng(0)

    def region(vs, top=None):
        if len(vs) == 1:
            return Categorical(scope=Scope([int(vs[0])]), out_channels=top or 4, K=3)
        perm = list(rng.permutation(vs))
        h = len(perm) // 2
        left, right = region(sorted(perm[:h])), region(sorted(perm[h:]))
        return Sum(OuterProduct([left, right]), out_channels=top or 4)

    views = [region([r * 56 + a for r in range(21) for a in range(k * 7, (k + 1) * 7)], 14)
             for k in range(8)]
    classes = []
    for _ in range(4):
        decs = []
        for _ in range(4):
            groups = np.array_split(rng.permutation(8), 4)
            parts = [Sum(OuterProduct([views[g[0]], views[g[1]]]), out_channels=5)
                     for g in groups]
            decs.append(OuterProduct(parts))
        classes.append(Sum(decs, out_channels=1))
    root = Sum(classes, out_channels=1)
    X = torch.tensor(random_grids(64), dtype=torch.float32)
    res = {}
    with torch.no_grad():
        for bs in (1, 64):
            xb = X[:bs]
            res[f"ll batch {bs}"] = median_rate(
                lambda xb=xb: root.log_likelihood(xb, cache=Cache()), bs, 1 if quick else 3,
                min_time=0.0,
            )
    return res


SPNKIT_KEYS = ("ind B=1", "ind B=64", "ind B=1024", "cat B=1", "cat B=64", "cat B=1024",
               "ind 25% missing B=1024", "1 thread B=1024", "threads / 1 thread B=1024",
               "2 processes / 1 B=1024",
               "MPE ms B=1", "MPE ms/grid B=64", "EM iteration s (2000 grids)")


def paired(fa, fb, pairs: int, setup_a=None, setup_b=None) -> tuple[float, float, float]:
    """(median seconds per call of ``fa``, of ``fb``, median of t_a / t_b), ``fa`` and
    ``fb`` timed in turn ``pairs`` times and each ratio taken within one such pair.

    A ratio of two rates measured minutes apart also measures how the machine changed
    in between: on the 2-core VMs here, single runs gave thread ratios of "1.20" and
    "2.41", and Categorical/indicator ratios of 0.69 and 1.42 for the same work.
    ``setup_a``/``setup_b`` run (untimed) before each timing (e.g. the thread count).
    """
    for setup, f in ((setup_a, fa), (setup_b, fb)):  # warm-up, in each call's setting
        if setup:
            setup()
        f()
    ta, tb, ratios = [], [], []
    for _ in range(pairs):
        if setup_a:
            setup_a()
        a = seconds_per_call(fa, 0.1, CLOCK)
        if setup_b:
            setup_b()
        b = seconds_per_call(fb, 0.1, CLOCK)
        ta.append(a)
        tb.append(b)
        ratios.append(a / b)
    return statistics.median(ta), statistics.median(tb), statistics.median(ratios)


@contextlib.contextmanager
def _restore_threads(n: int):
    try:
        yield
    finally:
        numba.set_num_threads(n)


def scaling(net, X: np.ndarray, rounds: int) -> dict[str, Any]:
    """The thread ratio and, in the same rounds, the machine's own two-core scaling.

    Each round times one call on one thread, one call on all threads (the one-thread
    calls on a copy of the network, so neither thread count reallocates its work
    buffers), then two pinned one-thread worker processes (``core_pair.CorePair``),
    each alone and both at once. Per-round ratios, medians over the rounds (see
    :func:`paired` for why not a ratio of medians)."""
    nthreads = numba.get_num_threads()
    one = net.copy()
    f1, fT = (lambda: one.log_likelihood(X)), (lambda: net.log_likelihood(X))
    t1s, threads, procs, alone = [], [], [], []
    try:
        pair = CorePair(len(X)) if nthreads > 1 and hasattr(os, "sched_setaffinity") else None
    except RuntimeError:  # (fewer than two cores in the affinity)
        pair = None
    with pair or contextlib.nullcontext(), _restore_threads(nthreads):
        for _ in range(rounds):
            numba.set_num_threads(1)
            t1 = seconds_per_call(f1, 0.1, CLOCK)
            numba.set_num_threads(nthreads)
            tT = seconds_per_call(fT, 0.1, CLOCK)
            t1s.append(t1)
            threads.append(t1 / tT)
            if pair:
                a = [pair.seconds((i,), 0.2)[0] for i in (0, 1)]
                b = pair.seconds((0, 1), 0.3)
                alone.append(a)
                procs.append((1 / b[0] + 1 / b[1]) * min(a))
    out: dict[str, Any] = {"1 thread B=1024": len(X) / statistics.median(t1s),
                           "threads / 1 thread B=1024": statistics.median(threads),
                           "thread ratio rounds": threads}
    if pair:
        out["2 processes / 1 B=1024"] = statistics.median(procs)
        out["process ratio rounds"] = procs
        out["per core"] = {f"cpu{c}": len(X) / statistics.median(a[i] for a in alone)
                           for i, c in enumerate(pair.cpus)}
    return out


def measure_spnkit(reps: int) -> dict[str, float]:
    """The spnkit figures of the table (public API only, so an old tree runs it too)."""
    root = build_dgsm_net()
    net = sk.compile(root)
    from torch_spn import to_categorical_leaves

    cnet = sk.compile(to_categorical_leaves(root))
    X = random_grids(1024, seed=1)
    out: dict[str, float] = {}
    for tag, nt in (("ind", net), ("cat", cnet)):
        for bs in (1, 64, 1024):
            xb = X[:bs]
            out[f"{tag} B={bs}"] = median_rate(lambda xb=xb, nt=nt: nt.log_likelihood(xb), bs,
                                               reps)
    for bs in (1, 64, 1024):  # the speed ratio from alternated pairs (see paired)
        xb = X[:bs]
        out[f"cat / ind B={bs}"] = paired(lambda xb=xb: net.log_likelihood(xb),
                                          lambda xb=xb: cnet.log_likelihood(xb), reps)[2]
    Xm = random_grids(1024, seed=1, missing=0.25)
    out["ind 25% missing B=1024"] = median_rate(lambda: net.log_likelihood(Xm), 1024, reps)
    out.update(scaling(net, X, 3 * reps))
    miss = random_grids(64, seed=2, missing=0.25)
    out["MPE ms B=1"] = 1000.0 / median_rate(lambda: net.mpe(miss[:1]), 1, reps)
    out["MPE ms/grid B=64"] = 1000.0 / median_rate(lambda: net.mpe(miss), 64, reps)
    data = random_grids(2000, seed=3)
    enet = net.copy()
    enet.fit(data, method="hard_em", max_iter=1, tol=0.0, verbose=False)  # warm-up
    times = []
    for _ in range(max(5, reps)):
        h = enet.fit(data, method="hard_em", max_iter=1, tol=0.0, verbose=False)
        times.append(h.times[0])
    out["EM iteration s (2000 grids)"] = statistics.median(times)
    return out


def measure_torch(reps: int, threads: int | None = None) -> dict[str, float] | str:
    try:
        import torch
        from torch_spn import TorchLayeredSPN
    except Exception as exc:  # noqa: BLE001
        return f"not available ({type(exc).__name__}: {exc})"
    torch.set_num_threads(threads or numba.get_num_threads())  # spnkit's thread count
    root = build_dgsm_net()
    tnet = TorchLayeredSPN(root)
    X = random_grids(1024, seed=1)
    out = {}
    for bs in (1, 64, 1024):
        xb = X[:bs]
        out[f"B={bs}"] = median_rate(lambda xb=xb: tnet.log_likelihood(xb), bs, reps)
    # the check runs after the timings: numba's worker threads, once started, compete
    # with torch's for the cores (torch at B=1: ~900/s before an spnkit call, ~500/s after)
    ref = sk.compile(root).log_likelihood(X[:64])
    got = tnet.log_likelihood(X[:64]).numpy()
    return {"max |torch - spnkit| log-lik": float(np.max(np.abs(got - ref))), **out}


def _before(tree: str, reps: int) -> dict[str, float]:
    """``measure_spnkit`` of another source tree, in a subprocess."""
    env = {**os.environ, "PYTHONPATH": str(Path(tree).resolve())}
    code = ("import json, sys; sys.path.insert(0, %r); import bench_inference as b; "
            "print(json.dumps(b.measure_spnkit(%d)))" % (str(HERE), reps))
    return _json_of_subprocess(code, env=env, cwd=tree)


def _alternated(tree: str, reps: int, rounds: int) -> tuple[dict, dict, list]:
    """(median before, median after, every round as (before, after)): the old tree and
    this one measured in turn ``rounds`` times, each in a subprocess, so that both see
    the same minutes of a machine whose speed drifts (one core at two thirds of the
    other's speed for a while, then not). The order swaps every round: a machine that
    slowed down through a run (one-grid MPE 0.40 -> 0.71 ms over five rounds, both
    trees) otherwise penalises whichever tree always goes second."""
    here = str(HERE.parent)
    runs = []
    for r in range(rounds):
        got = {t: _before(t, reps) for t in ((tree, here) if r % 2 == 0 else (here, tree))}
        runs.append((got[tree], got[here]))
    return _median_of([b for b, _ in runs]), _median_of([a for _, a in runs]), runs


def _gain(key: str, before: float, after: float) -> float:
    """after / before as a speed-up (> 1 is faster): rates divide, times the other way."""
    return (after / before) if "ms" not in key and " s " not in key else (before / after)


def _round_gains(runs: list, key: str) -> list[float]:
    """The speed-up of ``key`` within each round (before and after minutes apart, not
    a whole run apart)."""
    return [_gain(key, b[key], a[key]) for b, a in runs if key in b and key in a]


def _fmt(xs: list[float]) -> str:
    return " ".join(f"{x:.2f}" for x in xs)


def _median_of(results: list[dict]) -> dict:
    """Key by key median of several ``measure_spnkit`` results (nested dicts too)."""
    out: dict = {}
    for k, v in results[0].items():
        vals = [r[k] for r in results if k in r]
        if isinstance(v, dict):
            out[k] = _median_of(vals)
        elif isinstance(v, list):  # per-round lists: all rounds of all runs
            out[k] = [x for r in vals for x in r]
        else:
            out[k] = statistics.median(vals)
    return out


def _json_of_subprocess(code: str, **kwargs: Any) -> Any:
    """Run ``python -c code`` and parse the JSON its last output line prints."""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       **kwargs)
    return json.loads(r.stdout.strip().splitlines()[-1])


def _torch_in_subprocess(reps: int) -> dict[str, float] | str:
    """:func:`measure_torch` in its own process, with spnkit's thread count.

    Numba's OpenMP worker threads, once started in a process (by any spnkit query or
    ``numba.set_num_threads``), compete with torch's own OpenMP threads there: torch at
    B=1 measured 63 samples/s after them against ~800/s in a process of its own
    (2 threads, quiet machine). The child process never starts numba's pool; torch gets
    the machine as a user running only torch would have it."""
    code = ("import json, sys; sys.path.insert(0, %r); import bench_inference as b; "
            "print(json.dumps(b.measure_torch(%d, threads=%d)))"
            % (str(HERE), reps, numba.get_num_threads()))
    return _json_of_subprocess(code)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--spflow", action="store_true", help="also time SPFlow (slow)")
    ap.add_argument("--startup", action="store_true",
                    help="also time kernel JIT (cold) and cached start-up in subprocesses")
    ap.add_argument("--before", help="source tree of the old code to measure side by side")
    ap.add_argument("--rounds", type=int, default=3,
                    help="with --before: before and after measured in turn this many times, "
                         "each in a subprocess; the table gives the medians (default 3)")
    ap.add_argument("--json", help="also write the results to this JSON file")
    ap.add_argument("--cpu-time", action="store_true",
                    help="rates from process CPU time (single-threaded runs on a shared core)")
    args = ap.parse_args()
    if args.cpu_time:
        global CLOCK
        os.environ["SPNKIT_BENCH_CPU_TIME"] = "1"  # also for the --before subprocess
        CLOCK = time.process_time
    reps = 3 if args.quick else 7
    cores = os.cpu_count() or 1
    res: dict[str, object] = {"cores": cores, "numba_threads": sk._numba_config.num_threads(),
                              "load_before": os.getloadavg()}
    t0 = time.perf_counter()
    root = build_dgsm_net()
    res["build_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    net = sk.compile(root)
    res["compile_s"] = time.perf_counter() - t0
    res["counts"] = {"nodes": net.num_nodes, "edges": net.num_edges,
                     "weights": int(net.weights.size), "depth": net.depth}
    if args.startup:
        tmp = Path(tempfile.mkdtemp())
        model = tmp / "dgsm.spn"
        net.save(model)
        code = STARTUP_CODE.format(path=str(model))
        cold = subprocess_time(code, {"NUMBA_CACHE_DIR": str(tmp / "numba_cold")})
        subprocess_time(code, {})
        warm = [subprocess_time(code, {}) for _ in range(3)]
        res["jit_cold_s"] = cold["first_ll"] + cold["first_mpe"]
        res["startup_cached_s"] = statistics.median(w["total"] for w in warm)
    # torch first, in its own process, while no numba worker thread of this one runs yet
    torch_res = _torch_in_subprocess(reps)
    if args.before:
        before, after, res["rounds"] = _alternated(args.before, reps, max(1, args.rounds))
    else:
        before, after = None, measure_spnkit(reps)
    res.update(spnkit=after, before=before, torch=torch_res)
    if args.spflow:
        res["spflow"] = spflow_bench(args.quick)
    res["load_after"] = os.getloadavg()
    res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    res["numpy_matmul_gflops"] = matmul_gflops()

    c = res["counts"]
    print(f"network: {c['nodes']} nodes, {c['edges']} edges, {c['weights']} weights, depth "
          f"{c['depth']}; build {res['build_s']:.2f} s, compile {res['compile_s']:.2f} s")
    if args.startup:
        print(f"kernel JIT cold {res['jit_cold_s']:.1f} s, cached start-up "
              f"{res['startup_cached_s']:.2f} s")
    print(f"clock: {'process CPU time' if args.cpu_time else 'wall time'}")
    print(f"cores {cores}, numba threads {res['numba_threads']}, load average before "
          f"{res['load_before']}, after {res['load_after']} (other processes share the cores)")
    print("medians; log-likelihood in samples/s (ind = indicator leaves, cat = Categorical "
          "leaves)")
    if before:
        print(f"before: {args.before}; before and after alternated {len(res['rounds'])} times "
              "(order swapped every round), each in a subprocess: medians over the rounds; "
              "after/before is the median of the rounds' own ratios (>1: faster), then each "
              "round's")
    hdr = f"  {'':<30} {'before':>10} {'after':>10} {'after/before':>12}"
    print(hdr if before else f"  {'':<30} {'spnkit':>10}")
    for k in SPNKIT_KEYS:
        a = after.get(k, float("nan"))
        if before:
            b = before.get(k, float("nan"))
            gains = _round_gains(res["rounds"], k)
            better = statistics.median(gains) if gains else float("nan")
            print(f"  {k:<30} {b:>10.4g} {a:>10.4g} {better:>11.2f}x   ({_fmt(gains)})")
        else:
            print(f"  {k:<30} {a:>10.4g}")
    print("  cat / ind speed (median of alternated pairs): " + ", ".join(
        f"B={bs} {after[f'cat / ind B={bs}']:.2f}" for bs in (1, 64, 1024)))
    print(f"  {res['numba_threads']} threads / 1 thread at B=1024, median of "
          f"{len(after['thread ratio rounds'])} rounds: {after['threads / 1 thread B=1024']:.2f}"
          f" (rounds: {_fmt(after['thread ratio rounds'])})")
    if "process ratio rounds" in after:
        print("  the machine's own two-core scaling in the same rounds: two one-thread "
              "processes, one pinned to each core, both at once / the faster core alone: "
              f"{after['2 processes / 1 B=1024']:.2f} (rounds: {_fmt(after['process ratio rounds'])});"
              " one core alone: " + ", ".join(f"{c} {r:.4g}/s" for c, r in after["per core"].items()))
    if isinstance(torch_res, dict):
        print(f"torch layered (float32), max |log-lik difference| "
              f"{torch_res['max |torch - spnkit| log-lik']:.2e}:")
        for bs in (1, 64, 1024):
            t = torch_res[f"B={bs}"]
            print(f"  B={bs:<5} torch {t:>9.4g}/s   spnkit ind / torch {after[f'ind B={bs}'] / t:.2f}"
                  f"   cat / torch {after[f'cat B={bs}'] / t:.2f}"
                  + (f"   before ind / torch {before[f'ind B={bs}'] / t:.2f}" if before else ""))
    else:
        print(f"torch: {torch_res}")
    if "spflow" in res:
        print(f"SPFlow measured here: {res['spflow']}")
    print(f"numpy float32 matmul {res['numpy_matmul_gflops']:.0f} GFLOP/s, peak RSS "
          f"{res['peak_rss_mb']:.0f} MB")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2, default=float))


if __name__ == "__main__":
    main()
