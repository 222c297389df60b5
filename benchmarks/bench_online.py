"""Per-step latency of DGSM on a robot: one grid at a time, one core.

Trains a DGSM briefly on the quick simulated set (latency does not depend on how
long it trained), then times, for single grids (batch 1):
- classification + novelty (``classify_and_score``: one upward pass over 4 rows),
- completion of a masked 90-degree view (``complete``: MPE up/down),
- a full ``PlaceTracker.step`` (scan integration + visibility grid + model).
Run with ``NUMBA_NUM_THREADS=1`` for the one-core figure (the script sets it).

    python benchmarks/bench_online.py [--repeats 50] [--shared-views]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up (compilation, buffers)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--shared-views", action="store_true", help="the smaller shared-view network")
    args = ap.parse_args()

    from spnkit_dgsm import DGSM, PlaceTracker
    from spnkit_dgsm.baselines import make_view_masks
    from spnkit_dgsm.data import default_dataset
    from spnkit_dgsm.data.mapping import cast_rays

    ds = default_dataset(quick=True)
    known = ds.subset(ds.known_mask())
    model = DGSM(max_iter=3, refine_iter=1, shared_views=args.shared_views).fit(
        known.polar, known.label)
    print(f"network: {model.network_.num_nodes} nodes, {model.network_.num_edges} edges; "
          f"NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']}")
    grid = known.polar[:1]
    masked = grid.astype(np.int64).copy()
    masked[make_view_masks(1, seed=0)] = -1
    cls = _median_ms(lambda: model.classify_and_score(grid), args.repeats)
    cmp_ = _median_ms(lambda: model.complete(masked), args.repeats)

    state = np.ones((120, 120), dtype=np.int8)
    state[:3], state[-3:], state[:, :3], state[:, -3:] = 2, 2, 2, 2
    from spnkit_dgsm.data import GridMap

    truth = GridMap(state, 0.05, (0.0, 0.0, 0.0))
    tracker = PlaceTracker(model, size=(6.0, 6.0), origin=(0.0, 0.0))
    angles = np.deg2rad(np.linspace(-90, 90, 181))
    pose = (3.0, 3.0, 0.3)
    ranges = cast_rays(truth, pose, angles, 10.0)
    step = _median_ms(lambda: tracker.step(ranges, angles, pose), args.repeats)
    print(f"classification + novelty, one grid: {cls:.2f} ms (target < 5 ms)")
    print(f"completion of a 90-degree view, one grid: {cmp_:.2f} ms (target < 10 ms)")
    print(f"PlaceTracker.step (integrate scan + grid + classify + novelty): {step:.2f} ms")
    print(f"load average: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
