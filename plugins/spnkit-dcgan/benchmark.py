"""Measure the DCGAN completion baseline on folds of the default simulated building.

Runs the DCGAN (and, on the same Cartesian edge-square masks, the mode and KNN
baselines) for the chosen test floors and writes a JSON file of rows. The paper's
configuration (width 64, 25 epochs, 300 steps) takes hours per fold on 2 CPU cores;
pass smaller ``--width/--epochs/--steps`` for a CPU-budget run and say so.

    python plugins/spnkit-dcgan/benchmark.py --floors 3 --width 16 --epochs 15 \
        --steps 100 --max-test 100 --threads 1 --out dcgan_rows.json
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--floors", type=int, nargs="*", default=None, help="test floors (all)")
    p.add_argument("--width", type=int, default=64)
    p.add_argument("--epochs", type=int, default=25)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--lambdas", type=float, nargs="+", default=[0.0, 0.01, 0.1])
    p.add_argument("--max-test", type=int, default=None)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="dcgan_rows.json")
    args = p.parse_args(argv)

    from spnkit_dgsm.baselines import make_view_masks, run_completion_baselines
    from spnkit_dgsm.data import default_dataset

    ds = default_dataset()
    known = ds.known_mask()
    floors = args.floors if args.floors else sorted(int(f) for f in np.unique(ds.floor[known]))
    options = {
        "width": args.width,
        "epochs": args.epochs,
        "steps": args.steps,
        "lambdas": tuple(args.lambdas),
        "threads": args.threads,
    }
    rows = []
    for k, f in enumerate(floors):
        train = ds.subset(known & (ds.floor != f))
        test = ds.subset(known & (ds.floor == f))
        if args.max_test is not None and len(test) > args.max_test:
            keep = np.sort(
                np.random.default_rng(args.seed + k).choice(len(test), args.max_test, False)
            )
            test = test.subset(keep)
        masks = make_view_masks(len(test), seed=args.seed + k)
        t0 = time.perf_counter()
        fold_rows = run_completion_baselines(
            train,
            test,
            masks,
            seed=args.seed + k,
            methods=["dcgan", "mode", "knn"],
            method_options={"dcgan": options},
        )
        for r in fold_rows:
            r["floor"] = f
            print(
                f"floor {f}: {r['method']}: accuracy {r['accuracy']:.4f}, "
                f"{r['seconds_per_completion']:.3f} s/completion, fit {r['fit_seconds']:.0f} s"
            )
        print(f"floor {f} done in {time.perf_counter() - t0:.0f} s", flush=True)
        rows += fold_rows
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)) or ".")
    with os.fdopen(fd, "w") as fh:
        json.dump({"options": options, "max_test": args.max_test, "rows": rows}, fh, indent=1)
    os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
