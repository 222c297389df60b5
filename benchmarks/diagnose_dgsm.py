"""Diagnosis of DGSM against shallow density models, on the DEVELOPMENT building only.

    python benchmarks/diagnose_dgsm.py [--quick] [--folds 2] [--rows old,default,paper,nb,nbmix]
        [--out diagnose_dgsm.md] [--max-iter N]

The development building is the simulator with seed 1 (never seed 0, the evaluation
building), aligned floors. Leave one floor out: train on the known-class places of the
other floors, test on the held-out floor. For every row and fold: mean training and
test log P(x) per grid (nats; the class summed out), the classification rate (mean
per-class recall, the paper's metric) and the plain rate (fraction correct), and the
fit time. Rows:

- ``old``: DGSM with the defaults of before issue 11, written out (:data:`OLD_DEFAULTS`),
  so the row stays "before" when ``DGSM()``'s defaults change;
- ``default``: ``DGSM()`` as it is now;
- ``paper``: ``DGSM.paper()``, the authors' settings;
- ``nb``: a naive Bayes per class (one component, the spnkit mixture with K = 1);
- ``nbmix``: a per-class mixture of K naive-Bayes components, K chosen on a held-out
  training floor (inner split of the training floors).

``--quick``: the small simulated building, one fold, at most 10 hard-EM iterations
and the small K grid (about a minute or two). The table is printed (markdown) and
written to ``--out``.
"""

from __future__ import annotations

import argparse
import inspect
import sys
import time
from typing import Any

import numpy as np

from spnkit.io import atomic_open
from spnkit_dgsm import DGSM
from spnkit_dgsm.baselines.nb_mixture import (
    NB_COMPONENT_GRID,
    QUICK_NB_COMPONENT_GRID,
    NBMixture,
    select_components,
)
from spnkit_dgsm.data import default_dataset
from spnkit_dgsm.experiment import floor_split
from spnkit_dgsm.metrics import accuracy, mean_per_class_recall

DEV_SEED = 1
ALIGNED = "aligned"  # the simulator's floor_turns

#: DGSM() parameters before issue 11 (model.py at 9293cd8), pinned
OLD_DEFAULTS: dict[str, Any] = {
    "architecture": "dense", "config": None, "views": None, "view_mixtures": None, "view_top_sums": None,
    "class_decompositions": None, "class_subsets": None, "class_mixtures": None,
    "shared_views": False, "max_iter": 300, "tol": 0.05, "smoothing": 0.1,
    "smoothing_decay": 0.0, "initial_count": 1.0, "accumulate_counts": True,
    "upward": "sum", "weighted": False, "init": "random", "refine_iter": 5,
    "class_prior": "train", "completion": "max",
    # parameters added by issue 11, at the values that reproduce the behaviour before it
    "objective": "generative", "augment_shifts": (), "augment_mirror": False,
}

ROWS = {
    "old": "DGSM, defaults before issue 11 (pinned)",
    "default": "DGSM() (current defaults)",
    "paper": "DGSM.paper() (authors' settings)",
    "nb": "naive Bayes per class (K = 1)",
    "nbmix": "mixture of naive Bayes per class (K on training floors)",
}


def unpinned_parameters() -> list[str]:
    """DGSM parameters that appeared after OLD_DEFAULTS was written (so the "old" row uses
    their current defaults)."""
    names = [p for p in inspect.signature(DGSM.__init__).parameters if p != "self"]
    return [n for n in names if n not in OLD_DEFAULTS and n not in ("seed", "verbose")]


def make_dgsm(row: str, seed: int, max_iter: int | None) -> DGSM:
    """The (unfitted) DGSM of a row."""
    if row == "old":
        valid = set(inspect.signature(DGSM.__init__).parameters)
        model = DGSM(**{k: v for k, v in OLD_DEFAULTS.items() if k in valid}, seed=seed)
    elif row == "paper":
        model = DGSM.paper(seed=seed)
    else:
        model = DGSM(seed=seed)
    if max_iter is not None:
        model.set_params(max_iter=max_iter)
    return model


def _evaluate(model, train, test, t_fit: float) -> dict[str, float]:
    pred = model.predict(test.polar)
    return {
        "train_ll": float(np.mean(model.score_samples(train.polar))),
        "test_ll": float(np.mean(model.score_samples(test.polar))),
        "rate": mean_per_class_recall(test.label, pred),
        "plain": accuracy(test.label, pred),
        "seconds": t_fit,
    }


def run_row(row: str, train, test, seed: int, quick: bool, max_iter: int | None,
            done: dict[str, dict] | None = None) -> dict:
    """One row on one fold. ``done`` maps a DGSM's parameters to its result on this fold:
    a row with the same parameters (e.g. ``DGSM()`` while it equals the old defaults) is
    not trained twice."""
    if row in ("old", "default", "paper") and done is not None:
        key = repr(sorted(make_dgsm(row, seed, max_iter).get_params().items()))
        if key not in done:
            done[key] = run_row(row, train, test, seed, quick, max_iter)
        return done[key]
    t0 = time.perf_counter()
    extra: dict[str, Any] = {}
    if row in ROWS and row.startswith("nb"):
        if row == "nb":
            k = 1
        else:
            grid = QUICK_NB_COMPONENT_GRID if quick else NB_COMPONENT_GRID
            k, scores = select_components(train.polar, train.label, train.floor, grid, seed=seed)
            extra["inner"] = scores
        extra["K"] = k
        model = NBMixture(k, seed=seed).fit(train.polar, train.label)
    elif row in ROWS:
        model = make_dgsm(row, seed, max_iter).fit(train.polar, train.label)
        extra["iters"] = f"{model.n_hard_iter_} + {len(model.history_) - 1 - model.n_hard_iter_}"
    else:
        raise SystemExit(f"--rows: unknown row {row!r}; expected some of {sorted(ROWS)}")
    return {**_evaluate(model, train, test, time.perf_counter() - t0), **extra}


def _ms(values: list[float], fmt: str, scale: float = 1.0) -> str:
    a = np.asarray(values, dtype=float) * scale
    return f"{a.mean():{fmt}} ± {a.std():{fmt}}" if a.size > 1 else f"{a.mean():{fmt}}"


def table(results: dict[str, list[dict]]) -> str:
    head = ["row", "train log P(x) per grid (nats)", "test log P(x) per grid (nats)",
            "class. rate % (mean per-class recall)", "plain rate % (fraction correct)",
            "fit s", "notes"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row, folds in results.items():
        notes = []
        if "K" in folds[0]:
            notes.append("K per fold: " + ", ".join(str(f["K"]) for f in folds))
        if "iters" in folds[0]:
            notes.append("EM iters (hard + soft): " + ", ".join(f["iters"] for f in folds))
        cells = [ROWS[row], _ms([f["train_ll"] for f in folds], ".1f"),
                 _ms([f["test_ll"] for f in folds], ".1f"),
                 _ms([f["rate"] for f in folds], ".1f", 100), _ms([f["plain"] for f in folds], ".1f", 100),
                 f"{np.median([f['seconds'] for f in folds]):.0f}", "; ".join(notes)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small building, one fold, 10 EM iterations")
    ap.add_argument("--folds", type=int, default=None, help="number of held-out floors (default: all)")
    ap.add_argument("--rows", default=",".join(ROWS), help=f"comma-separated, of {','.join(ROWS)}")
    ap.add_argument("--max-iter", type=int, default=None, help="cap the DGSM hard-EM iterations")
    ap.add_argument("--seed", type=int, default=DEV_SEED, help="development building seed (not 0)")
    ap.add_argument("--out", default="diagnose_dgsm.md", help="markdown file for the table")
    args = ap.parse_args(argv)
    if args.seed == 0:
        raise SystemExit("--seed 0 is the evaluation building; diagnose on a development seed")
    rows = [r.strip() for r in args.rows.split(",") if r.strip()]
    max_iter = args.max_iter if args.max_iter is not None else (10 if args.quick else None)
    data = default_dataset(seed=args.seed, quick=args.quick, floor_turns=ALIGNED, progress=True)
    floors = sorted(int(f) for f in np.unique(data.floor[data.known_mask()]))
    floors = floors[: 1 if args.quick and args.folds is None else (args.folds or len(floors))]
    results: dict[str, list[dict]] = {r: [] for r in rows}
    command = " ".join(sys.argv[1:] if argv is None else argv)
    for k, f in enumerate(floors):
        train, test, _ = floor_split(data, f)
        done: dict[str, dict] = {}
        for r in rows:
            res = run_row(r, train, test, seed=k, quick=args.quick, max_iter=max_iter, done=done)
            results[r].append(res)
            print(f"floor {f} {r}: " + ", ".join(f"{a}={b:.3f}" if isinstance(b, float) else f"{a}={b}"
                                                 for a, b in res.items()), flush=True)
        text = report(results, floors[: k + 1], args, command, len(train), len(test))
        with atomic_open(args.out, "w") as fh:  # after every fold: a partial table survives
            fh.write(text)
    print(text)
    return 0


def report(results, floors, args, command: str, n_train: int, n_test: int) -> str:
    unpinned = unpinned_parameters()
    return "\n".join([
        f"Development building: simulator seed {args.seed}, aligned floors, "
        f"{'quick' if args.quick else 'full'} data set; leave one floor out, test floors "
        f"{floors}; {n_train} train / {n_test} test places in the last fold.",
        f"Command: python benchmarks/diagnose_dgsm.py {command}",
        "" if not unpinned else f"Parameters new since the old defaults (their current defaults "
        f"are used in the 'old' row): {', '.join(unpinned)}",
        "",
        table(results),
        "",
    ])


if __name__ == "__main__":
    sys.exit(main())
