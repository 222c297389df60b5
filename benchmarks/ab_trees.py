"""Two source trees side by side on the DGSM-size network: per-round time ratios.

    python benchmarks/ab_trees.py OLD_TREE NEW_TREE [--rounds 10] [--threads 2]
        [--queries ll1024,cnt2000,mpe64]

One long-lived worker process per tree (each imports ``spnkit`` from its tree and
warms its kernels once); the workers are asked in turn, the order swapped every
round, to time one query for about a second (median of the calls). Each round's
NEW/OLD ratio is taken within the round, seconds apart, so a machine whose speed
drifts over minutes charges neither tree; the median and every round are printed.
(``bench_inference.py --before`` measures the whole table, one subprocess per tree
and round, minutes apart.) Not a test.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

WORKER = r'''
import sys, time, json, statistics
tree, bench, T = sys.argv[1], sys.argv[2], int(sys.argv[3])
sys.path.insert(0, tree); sys.path.insert(1, bench)
import numba
import spnkit as sk
from pathlib import Path
assert Path(sk.__file__).resolve().is_relative_to(Path(tree).resolve()), sk.__file__
from dgsm_net import build_dgsm_net, random_grids
numba.set_num_threads(T)
net = sk.compile(build_dgsm_net())
X = random_grids(1024, seed=1)
Xm = random_grids(64, seed=2, missing=0.25)
D = random_grids(2000, seed=3)
Q = {"ll1": lambda: net.log_likelihood(X[:1]), "ll64": lambda: net.log_likelihood(X[:64]),
     "ll300": lambda: net.log_likelihood(X[:300]), "ll1024": lambda: net.log_likelihood(X),
     "mpe1": lambda: net.mpe(Xm[:1]), "mpe64": lambda: net.mpe(Xm),
     "cnt2000": lambda: net.mpe_counts(D)}
for f in Q.values():
    f()
print("ready", flush=True)
for line in sys.stdin:
    f = Q[line.strip()]
    ts, end = [], time.perf_counter() + 1.0
    while time.perf_counter() < end or len(ts) < 3:
        s = time.perf_counter(); f(); ts.append(time.perf_counter() - s)
    print(json.dumps(statistics.median(ts)), flush=True)
'''

QUERIES = ("ll1", "ll64", "ll300", "ll1024", "mpe1", "mpe64", "cnt2000")


def _worker(tree: str, threads: int) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", WORKER, str(Path(tree).resolve()), str(HERE),
                          str(threads)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True, cwd="/")
    if p.stdout.readline().strip() != "ready":
        raise RuntimeError(f"the worker for {tree} did not start (see its error above)")
    return p


def _ask(p: subprocess.Popen, query: str) -> float:
    p.stdin.write(query + "\n")
    p.stdin.flush()
    return json.loads(p.stdout.readline())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", help="source tree of the old code (holding spnkit/)")
    ap.add_argument("new", help="source tree of the new code")
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--queries", default="ll1024,cnt2000,mpe64",
                    help="comma-separated, of " + ", ".join(QUERIES))
    args = ap.parse_args()
    queries = args.queries.split(",")
    unknown = sorted(set(queries) - set(QUERIES))
    if unknown:
        ap.error(f"unknown queries {unknown}; expected some of {', '.join(QUERIES)}")
    procs = [_worker(args.old, args.threads), _worker(args.new, args.threads)]
    try:
        print(f"{args.threads} threads, {args.rounds} rounds; NEW/OLD time (< 1: new faster)")
        for q in queries:
            old, new = [], []
            for r in range(args.rounds):
                for i in ((0, 1) if r % 2 == 0 else (1, 0)):
                    (old if i == 0 else new).append(_ask(procs[i], q))
            ratios = [b / a for a, b in zip(old, new)]
            print(f"  {q:<8} old {statistics.median(old) * 1e3:8.3f} ms  new "
                  f"{statistics.median(new) * 1e3:8.3f} ms  new/old {statistics.median(ratios):.3f}"
                  f"  (rounds {' '.join(f'{x:.2f}' for x in ratios)})", flush=True)
    finally:
        for p in procs:
            p.stdin.close()
            p.wait()


if __name__ == "__main__":
    main()
