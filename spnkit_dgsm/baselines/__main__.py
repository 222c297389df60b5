"""Run the baselines alone over the leave-one-floor-out folds and print their tables.

    python -m spnkit_dgsm.baselines [--quick] [--seed 0] [--out baselines.json]
        [--include-slow] [--dataset-quick]

Same splits as the DGSM protocol: train on the known-class places of three floors,
test on the fourth; novelty negatives are the novel-class places of the test floor;
completion masks from :func:`make_view_masks`.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from collections import defaultdict

import numpy as np

from . import (
    make_view_masks,
    run_classification_baselines,
    run_completion_baselines,
    run_novelty_baselines,
)


def run_folds(dataset, seed: int = 0, quick: bool = False, include_slow: bool = False) -> dict:
    """All baselines on every fold; returns ``{"folds": [...], "summary": {...}}``."""
    known, novel_all = dataset.known_mask(), dataset.novel_mask()
    floors = sorted(int(f) for f in np.unique(dataset.floor[known]))
    folds = []
    for k, f in enumerate(floors):
        t0 = time.perf_counter()
        train = dataset.subset(known & (dataset.floor != f))
        test = dataset.subset(known & (dataset.floor == f))
        novel = dataset.subset(novel_all & (dataset.floor == f))
        masks = make_view_masks(len(test), seed=10_000 + seed * 100 + k)
        fold = {
            "floor": f,
            "classification": run_classification_baselines(train, test, seed=seed + k, quick=quick),
            "novelty": run_novelty_baselines(train, test, novel, seed=seed + k, quick=quick)
            if len(novel)
            else [],
            "completion": run_completion_baselines(
                train, test, masks, seed=seed + k, quick=quick, include_slow=include_slow
            ),
        }
        fold["seconds"] = time.perf_counter() - t0
        print(f"floor {f}: {fold['seconds']:.0f} s", flush=True)
        folds.append(fold)
    return {"folds": folds, "summary": summarise(folds)}


def summarise(folds: list[dict]) -> dict:
    """Mean and std over folds of every row's main number."""
    table: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for fold in folds:
        for r in fold["classification"]:
            table["classification_rate"][f"{r['method']} [{r['selection']}]"].append(
                r["classification_rate"]
            )
        for r in fold["novelty"]:
            table["auc"][f"{r['method']} [{r['selection']}]"].append(r["auc"])
        for r in fold["completion"]:
            table["completion_accuracy"][r["method"]].append(r["accuracy"])
            table["seconds_per_completion"][r["method"]].append(r["seconds_per_completion"])
    return {
        metric: {k: (float(np.mean(v)), float(np.std(v)), v) for k, v in rows.items()}
        for metric, rows in table.items()
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="DGSM baselines over leave-one-floor-out folds")
    p.add_argument("--quick", action="store_true", help="small grids / iterations")
    p.add_argument("--dataset-quick", action="store_true", help="the small simulated dataset")
    p.add_argument("--include-slow", action="store_true", help="also slow plugins (DCGAN)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="write all rows as JSON here")
    args = p.parse_args(argv)
    from ..data import default_dataset

    ds = default_dataset(quick=args.dataset_quick)
    t0 = time.perf_counter()
    res = run_folds(ds, seed=args.seed, quick=args.quick, include_slow=args.include_slow)
    for metric, rows in res["summary"].items():
        print(f"\n| {metric} | mean | std | per fold |\n|---|---|---|---|")
        for name, (m, s, v) in rows.items():
            print(f"| {name} | {m:.4f} | {s:.4f} | {', '.join(f'{x:.4f}' for x in v)} |")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    if args.out:
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)))
        with os.fdopen(fd, "w") as fh:
            json.dump(res, fh)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
