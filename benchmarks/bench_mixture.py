"""Queries on the DGSM mixture-network shape (not a test; prints a table).

    python benchmarks/bench_mixture.py [--before OLD_SOURCE_TREE] [--quick] [--cpu-time]
        [--classes 4] [--members 6] [--components 12] [--cells 1176]

The network of ``spnkit_dgsm.mixture.build_mixture_network`` with random parameters:
per class ``[Y=c] * sum_{m,k} w_mk prod_v sum_s theta_mkvs [x_v = s]`` (members x
components products over every cell of 3-state per-cell sums; 4 x 6 x 12 x 1176 is
~342k nodes, 1.36M edges), built here through the public API. Per query, the
median seconds per grid and the number of rows the scaled path sent to the float64
log-space redo.

With ``--before DIR`` the ``spnkit`` package of the source tree ``DIR`` (e.g. a
checkout of main) is imported into this process as a renamed copy, and every query
alternates between the two versions in windows of at least 50 ms, so load changes
hit both alike; the table prints both medians and the median of the paired ratios
(before / after: > 1 means faster now).
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from timing import seconds_per_call

import spnkit as sk

STATES = 3
WINDOW = 0.05


def build_mixture(mod, classes: int, members: int, comps: int, cells: int, seed: int = 0):
    """The mixture network compiled by package ``mod`` (nodes in topological order)."""
    rng = np.random.default_rng(seed)
    ind = [[mod.Indicator(v, s, STATES) for s in range(STATES)] for v in range(cells)]
    order = [leaf for cell in ind for leaf in cell]
    tops = []
    for c in range(classes):
        prods = []
        theta = rng.dirichlet(np.full(STATES, 0.5), size=(members * comps, cells)) * 0.97 + 0.01
        for k in range(members * comps):
            sums = [mod.Sum(ind[v], theta[k, v]) for v in range(cells)]
            prods.append(mod.Product(sums))
            order.extend(sums)
            order.append(prods[-1])
        mix = mod.Sum(prods, rng.dirichlet(np.ones(members * comps)))
        y = mod.Indicator(cells, c, classes)
        tops.append(mod.Product([y, mix], name=f"class:{c}"))
        order.extend([mix, y, tops[-1]])
    order.append(mod.Sum(tops, np.full(classes, 1.0 / classes)))
    return mod.CompiledSPN.from_order(order)


def grids(rng, n, cells, classes, missing=0.0, label=False):
    X = rng.integers(0, STATES, (n, cells + 1))
    X[:, :cells][rng.random((n, cells)) < missing] = -1
    X[:, cells] = rng.integers(0, classes, n) if label else -1
    return X


def queries(net, cells, classes):
    rng = np.random.default_rng(1)
    X1 = grids(rng, 1, cells, classes)
    X64 = grids(rng, 64, cells, classes)
    L256 = grids(rng, 256, cells, classes, missing=0.1, label=True)
    M64 = grids(rng, 64, cells, classes, missing=0.25)
    cls = [net.index_of(f"class:{c}") for c in range(classes)]
    ind = np.flatnonzero((net.leaf_state >= 0) & (net.leaf_var < cells))
    if "nodes" in inspect.signature(net.log_derivatives).parameters:
        def indicator_derivatives():
            return net.log_derivatives(M64, nodes=ind)
    else:  # a tree from before log_derivatives(nodes=): the full matrix, then the columns
        def indicator_derivatives():
            return net.log_derivatives(M64)[:, ind]
    return {
        "log-likelihood B=1": (lambda: net.log_likelihood(X1), 1),
        "log-likelihood B=64": (lambda: net.log_likelihood(X64), 64),
        "class log-likelihoods B=64": (lambda: net.node_log_values(X64, cls), 64),
        "class posterior B=64 (posterior())": (lambda: net.posterior(X64, cells), 64),
        "cell marginals B=64 (log_derivatives)": (lambda: net.log_derivatives(M64), 64),
        "cell marginals B=64 (indicators only)": (indicator_derivatives, 64),
        "soft E step, 256 labelled": (lambda: net.soft_em_statistics(L256), 256),
        "MPE B=64, 25% missing": (lambda: net.mpe(M64), 64),
    }


def count_redo(net):
    """Wrap the network's log-space redo entry points; returns the counter dict."""
    cnt = {"rows": 0}

    def wrap(name):
        orig = getattr(net, name)

        def f(Xc, *a, **k):
            if name != "_mpe_call" or a[-1] == 1:
                cnt["rows"] += Xc.shape[0]
            return orig(Xc, *a, **k)
        setattr(net, name, f)

    for name in ("_log_root", "_log_nodes", "_log_backward_call", "_mpe_call"):
        if hasattr(net, name):
            wrap(name)
    return cnt


def import_copy(tree: str):
    """``tree``'s spnkit package, imported as the module ``spnkit_before``."""
    tmp = Path(tempfile.mkdtemp(prefix="spnkit_before_"))
    shutil.copytree(Path(tree) / "spnkit", tmp / "spnkit_before",
                    ignore=shutil.ignore_patterns("__pycache__"))
    sys.path.insert(0, str(tmp))
    return importlib.import_module("spnkit_before")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", help="source tree of the old code to measure side by side")
    ap.add_argument("--quick", action="store_true", help="fewer rounds")
    ap.add_argument("--cpu-time", action="store_true",
                    help="time with process CPU time (single-threaded runs on a shared core)")
    ap.add_argument("--classes", type=int, default=4)
    ap.add_argument("--members", type=int, default=6)
    ap.add_argument("--components", type=int, default=12)
    ap.add_argument("--cells", type=int, default=1176)
    args = ap.parse_args()
    clock = time.process_time if args.cpu_time else time.perf_counter
    mods = {"now": sk}
    if args.before:
        mods = {"before": import_copy(args.before), "now": sk}
    shape = (args.classes, args.members, args.components, args.cells)
    nets, qs, redo = {}, {}, {}
    for name, mod in mods.items():
        t0 = time.perf_counter()
        nets[name] = build_mixture(mod, *shape)
        print(f"{name}: built and compiled in {time.perf_counter() - t0:.1f} s: "
              f"{nets[name].num_nodes} nodes, {nets[name].num_edges} edges")
        redo[name] = count_redo(nets[name])
        qs[name] = queries(nets[name], args.cells, args.classes)
    print(f"shape {shape} (classes, members, components, cells); threads "
          f"{os.environ.get('NUMBA_NUM_THREADS', 'default')}; clock "
          f"{'CPU' if args.cpu_time else 'wall'}; load {os.getloadavg()[0]:.2f}")
    rounds = 3 if args.quick else 7
    names = list(mods)
    head = "".join(f"{n + ' ms/grid':>16s}{n + ' redone':>14s}" for n in names)
    print(f"{'query':40s}{head}" + ("   before/now" if len(names) > 1 else ""))
    for q in qs[names[0]]:
        per = {n: [] for n in names}
        done = {}
        for n in names:
            redo[n]["rows"] = 0
            qs[n][q][0]()  # warm-up (JIT)
            done[n] = redo[n]["rows"]
        for _ in range(rounds):
            for n in names:
                fn, size = qs[n][q]
                per[n].append(seconds_per_call(fn, WINDOW, clock) / size)
        line = "".join(f"{1e3 * statistics.median(per[n]):16.3f}{done[n]:>8d}/{qs[n][q][1]:<5d}"
                       for n in names)
        if len(names) > 1:
            ratio = statistics.median(a / b for a, b in zip(per[names[0]], per[names[1]]))
            line += f"   {ratio:10.2f}x"
        print(f"{q:40s}{line}")


if __name__ == "__main__":
    main()
