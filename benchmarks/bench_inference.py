"""Inference benchmark on a DGSM-size network (not a test; prints a table).

    python benchmarks/bench_inference.py [--quick] [--spflow] [--json out.json]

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
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from dgsm_net import build_dgsm_net, random_grids

import spnkit as sk

# figures stated in the project issue for SPFlow 1.1 on a 2-core machine
SPFLOW_REFERENCE = {"batch 1024": 1800.0, "batch 1": 190.0}


def median_rate(fn, n_items: int, repeats: int, min_time: float = 0.2) -> float:
    """Median items/s over ``repeats`` runs (each run repeats fn until min_time)."""
    fn()  # warm-up
    rates = []
    for _ in range(repeats):
        k, t0 = 0, time.perf_counter()
        while True:
            fn()
            k += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        rates.append(n_items * k / dt)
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
    torch.set_num_threads(os.cpu_count() or 1)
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--spflow", action="store_true", help="also time SPFlow (slow)")
    ap.add_argument("--json", help="also write the results to this JSON file")
    args = ap.parse_args()
    reps = 3 if args.quick else 7
    cores = os.cpu_count() or 1
    res: dict[str, object] = {"cores": cores, "numba_threads": sk._numba_config.num_threads()}

    t0 = time.perf_counter()
    root = build_dgsm_net()
    res["build_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sk.validate(root)
    res["validate_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    net = sk.compile(root)
    res["compile_layout_s"] = time.perf_counter() - t0
    kinds = net.kind
    res["counts"] = {
        "indicators": int((kinds == 0).sum()), "sums": net.num_sums,
        "products": net.num_products, "nodes": net.num_nodes, "edges": net.num_edges,
        "weights": int(net.weights.size), "params": net.num_params, "depth": net.depth,
        "scale_groups": net.num_groups,
    }
    tmp = Path(tempfile.mkdtemp())
    model = tmp / "dgsm.spn"
    net.save(model)

    # kernel compile: cold (empty numba cache dir) and cached (warm cache), fresh processes
    code = STARTUP_CODE.format(path=str(model))
    cold = subprocess_time(code, {"NUMBA_CACHE_DIR": str(tmp / "numba_cold")})
    subprocess_time(code, {})  # make sure the default cache is warm
    warm = [subprocess_time(code, {}) for _ in range(3)]
    res["jit_cold_s"] = cold["first_ll"] + cold["first_mpe"]
    res["startup_cached_s"] = statistics.median(w["total"] for w in warm)
    res["startup_cached_detail"] = warm[-1]

    X = {"full": random_grids(1024, seed=1), "25% missing": random_grids(1024, seed=1,
                                                                        missing=0.25)}
    ll = {}
    for name, data in X.items():
        for bs in (1, 64, 1024):
            xb = data[:bs]
            ll[f"{name}, batch {bs}"] = median_rate(lambda xb=xb: net.log_likelihood(xb), bs,
                                                    reps)
    res["ll_samples_per_s"] = ll
    # CPU time per sample (all threads): robust to other processes sharing the cores
    cpu = {}
    for name, data in X.items():
        net.log_likelihood(data)
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(3):
            net.log_likelihood(data)
        cpu[name] = (time.process_time() - c0) / (3 * len(data))
        res.setdefault("ll_wall_s_per_sample_1024", {})[name] = (time.perf_counter() - w0) / (
            3 * len(data))
    res["ll_cpu_s_per_sample_1024"] = cpu
    mpe = {}
    miss = random_grids(64, seed=2, missing=0.25)
    for bs in (1, 64):
        xb = miss[:bs]
        for up in ("max", "sum"):
            r = median_rate(lambda xb=xb, up=up: net.mpe(xb, upward=up), bs, reps)
            mpe[f"upward={up}, batch {bs}"] = 1000.0 / r
    res["mpe_ms_per_grid"] = mpe
    res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    try:
        res["load_average"] = os.getloadavg()
    except OSError:  # pragma: no cover
        pass
    er = exp_rate()
    res["numpy_exp_per_s_1core"] = er
    res["numpy_matmul_gflops"] = matmul_gflops()
    limit = er * cores / net.num_nodes
    res["exp_bound_limit_samples_per_s"] = limit
    best = ll["full, batch 1024"]
    res["fraction_of_exp_bound"] = best / limit
    if args.spflow:
        res["spflow"] = spflow_bench(args.quick)
    res["spflow_reference_from_issue"] = SPFLOW_REFERENCE
    res["ratio_to_spflow_reference_batch1024"] = best / SPFLOW_REFERENCE["batch 1024"]

    c = res["counts"]
    print(f"network: {c['nodes']} nodes ({c['indicators']} indicators, {c['sums']} sums, "
          f"{c['products']} products), {c['edges']} edges, {c['weights']} weights, "
          f"depth {c['depth']}, {c['scale_groups']} scale groups")
    print(f"build {res['build_s']:.2f} s, validate {res['validate_s']:.2f} s, compile (layout) "
          f"{res['compile_layout_s']:.2f} s, kernel JIT cold {res['jit_cold_s']:.1f} s, "
          f"cached start-up (import+load+first query) {res['startup_cached_s']:.2f} s")
    print(f"cores {cores}, numba threads {res['numba_threads']}, load average "
          f"{res.get('load_average', '?')} (other processes share the cores)")
    print("log-likelihood (samples/s, median):")
    for k, v in ll.items():
        print(f"  {k:<26} {v:>10.0f}")
    for k, v in cpu.items():
        print(f"  {k}, batch 1024: {v * 1e6:.1f} CPU-us per sample = {1 / v:.0f} samples per "
              f"CPU-second ({cores / v:.0f}/s if the {cores} cores were ours alone)")
    print("MPE completion (ms per grid, median):")
    for k, v in mpe.items():
        print(f"  {k:<26} {v:>10.3f}")
    print(f"peak RSS {res['peak_rss_mb']:.0f} MB")
    print(f"numpy float32 exp {er / 1e9:.2f} G/s per core, matmul "
          f"{res['numpy_matmul_gflops']:.0f} GFLOP/s; exp-bound limit {limit:.0f} samples/s "
          f"({cores} cores x exp rate / {net.num_nodes} nodes); ours at batch 1024 = "
          f"{res['fraction_of_exp_bound']:.2f} of it")
    print(f"vs SPFlow reference from the issue ({SPFLOW_REFERENCE['batch 1024']:.0f}/s at "
          f"batch 1024): x{res['ratio_to_spflow_reference_batch1024']:.1f}")
    if "spflow" in res:
        print(f"SPFlow measured here: {res['spflow']}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2, default=float))


if __name__ == "__main__":
    main()
