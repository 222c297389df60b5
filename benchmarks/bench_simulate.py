"""Time the generation of the default simulated data set (4 floors, seed 0).

Run: /work/venv/bin/python benchmarks/bench_simulate.py [--floors 4] [--repeat 1]
The first run in a fresh environment also compiles the numba kernels (cached after).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from spnkit_dgsm.data import simulate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--floors", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    simulate(floors=1, seed=99, small_offices=(1, 1), large_offices=(1, 1),
             novel_rooms=[["kitchen"]])  # warm-up: numba compilation / cache load
    times = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        ds = simulate(floors=a.floors, seed=a.seed)
        times.append(time.perf_counter() - t)
    print(f"{len(ds)} places ({int(ds.known_mask().sum())} known, {int(ds.novel_mask().sum())} "
          f"novel) in {min(times):.1f} s (best of {a.repeat}); "
          f"cells unknown/empty/occupied = "
          f"{', '.join(f'{(ds.polar == k).mean():.3f}' for k in range(3))}")
    print("per class:", ds.class_counts(), "floors:", np.bincount(ds.floor).tolist())


if __name__ == "__main__":
    main()
