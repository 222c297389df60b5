"""How the DGSM defaults were chosen: variants on the DEVELOPMENT building only.

    python benchmarks/select_dgsm.py [--variants mix4x10,mix12x6,...] [--folds 4]
        [--seeds 1,2,3] [--frames aligned|turned] [--baselines] [--out select_dgsm.md]

The development building is the simulator with seed 1 (never seed 0, the evaluation
building), aligned floors, leave one floor out. ``--seeds`` runs more development
buildings (other simulator seeds, never 0): a fold's classification rate moves by
several points with which rooms a floor happens to hold, so one building alone cannot
tell a 1-point lever from noise. ``--baselines`` adds the report's classification
baselines on the same folds and prints DGSM's margin over the best of them per
building (what issue 11's "best baseline + 2" asks). Every variant runs the report's own
fold function (``spnkit_dgsm.experiment.dgsm_fold``), so the three numbers per fold are the
report's: classification rate (mean per-class recall), novelty AUC (known test places
against the novel places of the test floor) and completion accuracy (the report's
masks: 14 consecutive angle bins, all rings), plus the fit time.

Variants (``--variants``, comma separated):

- ``dense``: the dense random views of the paper's structure with the defaults of
  before the mixture architecture (hard EM + soft refinement, 180-degree augmentation,
  no mirror images);
- ``mixKxM``: the bagged mixture with K components per member and M members, with the
  default augmentation (180-degree turn and mirror images);
- ``mixKxM-nomirror``: the same without the mirror images;
- ``mixKxM-noaug``: the same without any augmentation.
- ``mixKxM-j1``: the default augmentation plus a one-bin (6.4 degree) turn either way
  of the grid and of its 180-degree copy (``augment_shifts=(28, 1, -1, 27, 29)``).
- ``mixKxM-subPP``: random subspaces, each member's components over PP % of the cells
  (``mixture_subspace=PP/100``).

Every ``mixKxM`` name has per-cell factors on every cell (``mixture_patterns=0``, as the
sessions before local patterns measured them); a trailing ``-patJ`` (after any suffix
above but ``-subPP``) models the inner patches by ``J`` local patterns shared by a
member's components (``mixture_patterns=J``, ``mixture_pattern_scope="member"``,
:mod:`spnkit_dgsm.patterns`); ``-cpatJ``: ``J`` patterns of each component's own
(``mixture_pattern_scope="component"``). A trailing ``-sB`` cuts the patches' sectors
into ``B`` angle bins (``mixture_sector_bins=B``, a divisor of 56; default 8); a
trailing ``-inv`` makes the model exactly invariant to the augmentation's group
(``invariant=True``, :mod:`spnkit_dgsm.symmetry`); without it ``invariant=False``, as
every variant before that option was measured.

``--frames turned`` runs the development buildings with turned map frames (half the
floors at 180 degrees, the report's "turned frames" table) instead of aligned ones.
"""

from __future__ import annotations

import argparse
import re
import time
from typing import Any

import numpy as np

from spnkit.io import atomic_open
from spnkit_dgsm.baselines.classify import run_classification_baselines
from spnkit_dgsm.baselines.completion import make_view_masks
from spnkit_dgsm.data import default_dataset
from spnkit_dgsm.experiment import ProtocolOptions, dgsm_fold, floor_split
from spnkit_dgsm.report import markdown_table
from spnkit_dgsm.selection import MarginRow, margin_table

DEV_SEED = 1
#: the evaluation building's simulator seed: never used to choose anything
EVAL_SEED = 0
#: the 180-degree turn plus one angle bin either way of the grid and of its turned copy
JITTER_SHIFTS = (28, 1, -1, 27, 29)


def variant_params(name: str) -> dict[str, Any]:
    """DGSM parameters of a variant name (see the module docstring)."""
    if name == "dense":
        return {"architecture": "dense", "augment_mirror": False, "invariant": False}
    m = re.fullmatch(r"mix(\d+)x(\d+)(-noaug|-nomirror|-j1|-sub(\d+))?(-(c?)pat(\d+))?"
                     r"(-s(\d+))?(-inv)?", name)
    if not m:
        raise SystemExit(f"unknown variant {name!r}: expected 'dense' or "
                         "'mixKxM[-noaug|-nomirror|-j1|-subPP][-patJ|-cpatJ][-sB][-inv]'")
    params: dict[str, Any] = {"architecture": "mixture", "components": int(m[1]),
                              "members": int(m[2]),
                              "mixture_patterns": int(m[7]) if m[7] else 0,
                              "mixture_pattern_scope": "component" if m[6] else "member"}
    if m[9]:
        params["mixture_sector_bins"] = int(m[9])
    params["invariant"] = bool(m[10])
    if m[3] == "-noaug":
        params.update(augment_shifts=(), augment_mirror=False)
    elif m[3] == "-nomirror":
        params["augment_mirror"] = False
    elif m[4]:
        params["mixture_subspace"] = int(m[4]) / 100
    elif m[3] == "-j1":
        params["augment_shifts"] = JITTER_SHIFTS
    return params


def run_variant(ds, name: str, folds: int, seed: int = DEV_SEED) -> list[dict[str, float]]:
    opts = ProtocolOptions(seed=seed, progress=False, paper_row=False,
                           model_params=variant_params(name))
    rows = []
    for k in range(folds):
        train, test, novel = floor_split(ds, k)
        masks = make_view_masks(len(test), seed=10_000 + opts.seed * 100 + k, bins=opts.mask_bins)
        r = dgsm_fold(train, test, novel, masks, opts, k)
        rows.append({"cls": 100 * r["classification_rate"], "auc": r["novelty"]["auc"] or np.nan,
                     "compl": 100 * r["completion"]["accuracy"], "fit": r["fit_seconds"]})
        print(f"{name} (seed {seed}) fold {k}: "
              + ", ".join(f"{a} {b:.3f}" for a, b in rows[-1].items()), flush=True)
    return rows


def run_baselines(ds, folds: int, seed: int) -> dict[str, float]:
    """Mean classification rate (%) of each report baseline row over the folds."""
    rates: dict[str, list[float]] = {}
    for k in range(folds):
        train, test, _ = floor_split(ds, k)
        for r in run_classification_baselines(train, test, seed=seed + k):
            rates.setdefault(f"{r['method']} ({r['selection']})", []).append(
                100 * r["classification_rate"])
    return {name: float(np.mean(v)) for name, v in rates.items()}


def parse_seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise SystemExit(f"--seeds: expected comma-separated integers, got {text!r}") from None
    if not seeds or EVAL_SEED in seeds:
        raise SystemExit(f"--seeds: expected development seeds (not {EVAL_SEED}, the evaluation "
                         f"building), got {text!r}")
    return seeds


def margin_rows(per_seed: dict[int, list[dict[str, float]]],
                baselines: dict[int, dict[str, float]]) -> list[MarginRow]:
    """One variant against the best baseline row of each building."""
    out = []
    for seed, rates in baselines.items():
        best = max(rates, key=rates.get)
        dgsm = float(np.mean([r["cls"] for r in per_seed[seed]]))
        out.append(MarginRow(seed, best, rates[best], dgsm))
    return out


def table(results: dict[str, list[dict[str, float]]]) -> str:
    out = ["| variant | class. rate % | novelty AUC | completion % | fit s | per fold (class.) |",
           "|---|---|---|---|---|---|"]
    for name, rows in results.items():
        col = {k: np.array([r[k] for r in rows]) for k in rows[0]}
        out.append(f"| {name} | {col['cls'].mean():.1f} ± {col['cls'].std():.1f} | "
                   f"{np.nanmean(col['auc']):.3f} | {col['compl'].mean():.1f} | "
                   f"{np.median(col['fit']):.0f} | "
                   + " / ".join(f"{v:.1f}" for v in col["cls"]) + " |")
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--variants", default="dense,mix12x6-noaug,mix12x6-nomirror,mix12x6,mix12x6-pat8,mix12x6-cpat2")
    p.add_argument("--folds", type=int, default=4)
    p.add_argument("--seeds", default=str(DEV_SEED),
                   help=f"development buildings (simulator seeds, not {EVAL_SEED})")
    p.add_argument("--frames", choices=("aligned", "turned"), default="aligned",
                   help="the floors' map frames: aligned (the default) or turned (0/180)")
    p.add_argument("--baselines", action="store_true",
                   help="also run the classification baselines and print DGSM's margin")
    p.add_argument("--out", default="select_dgsm.md")
    a = p.parse_args(argv)
    seeds = parse_seeds(a.seeds)
    variants = a.variants.split(",")
    for v in variants:
        variant_params(v)  # unknown names fail before any fit
    t0 = time.perf_counter()
    results: dict[str, dict[int, list]] = {v: {} for v in variants}
    baselines: dict[int, dict[str, float]] = {}
    parts = []
    for seed in seeds:
        ds = default_dataset(seed=seed, floor_turns=a.frames)
        for v in variants:
            results[v][seed] = run_variant(ds, v, a.folds, seed)
        if a.baselines:
            baselines[seed] = run_baselines(ds, a.folds, seed)
        parts.append(f"Development building (simulator seed {seed}, {a.frames} floors), "
                     f"{a.folds} leave-one-floor-out folds.\n\n"
                     + table({v: results[v][seed] for v in variants}) + "\n")
    if len(seeds) > 1:
        pooled = {v: [r for s in seeds for r in results[v][s]] for v in variants}
        parts.append(f"All {len(seeds)} development buildings ({len(seeds) * a.folds} folds)."
                     f"\n\n{table(pooled)}\n")
    for v in variants if baselines else ():
        rows = margin_table(margin_rows(results[v], baselines))
        parts.append(f"Classification margin of {v} over the best baseline row of each "
                     f"building.\n\n{markdown_table(rows)}\n")
    md = "\n".join(parts) + f"\n{time.perf_counter() - t0:.0f} s in all.\n"
    print(md)
    with atomic_open(a.out, "w") as fh:
        fh.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
