"""The paper's evaluation protocol: leave-one-floor-out folds, one DGSM per fold.

For every fold the model is trained ONCE on the known-class places of the other
floors and that same model answers all four queries on the held-out floor:
classification (mean per-class recall), novelty (AUC of log P(x), known-class test
places positive, novel-class places of the test floor negative), completion (a
random 90-degree view masked: 14 angle bins x 21 rings; fraction of masked cells
correct, unknown counted as a value) and generation (MPE grid per class). The
baselines run on the same split and the same masks.

:func:`run_protocol` returns a plain, JSON-serialisable dict that
:mod:`spnkit_dgsm.report` turns into ``report.md`` / ``report.html`` and figures.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .baselines.completion import make_view_masks
from .metrics import classification_rate, roc
from .model import DGSM, entropy
from .tasks.queries import novelty

__all__ = ["ProtocolOptions", "floor_split", "run_protocol"]

@dataclass
class ProtocolOptions:
    """Knobs of the protocol (defaults reproduce the paper's set-up)."""

    seed: int = 0
    quick: bool = False
    baselines: bool = True
    model_params: dict[str, Any] = field(default_factory=dict)
    mask_bins: int = 14
    progress: bool = True
    novelty_quantile: float = 0.05
    #: also run slow completion plugins (the DCGAN) with these factory options
    gan: bool = False
    gan_options: dict[str, Any] = field(
        default_factory=lambda: {"width": 16, "epochs": 20, "steps": 200}
    )
    gan_max_test: int | None = 200


def floor_split(dataset, test_floor: int):
    """(train, test, novel) of one fold: known-class places off / on ``test_floor`` and the
    novel-class places on ``test_floor``."""
    known, novel = dataset.known_mask(), dataset.novel_mask()
    on_floor = dataset.floor == test_floor
    return (dataset.subset(known & ~on_floor), dataset.subset(known & on_floor),
            dataset.subset(novel & on_floor))


def _progress(total: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, disable=not enabled, leave=False)


def _dgsm_fold(
    train, test, novel, masks: np.ndarray, opts: ProtocolOptions, fold: int
) -> dict[str, Any]:
    params = dict(opts.model_params)
    params.setdefault("seed", opts.seed + fold)
    if opts.quick:
        params.setdefault("max_iter", 10)
        params.setdefault("refine_iter", 2)
    t0 = time.perf_counter()
    model = DGSM(**params).fit(train.polar, train.label)
    t_fit = time.perf_counter() - t0
    classes = list(model.classes_)

    # classification
    t0 = time.perf_counter()
    proba = model.predict_proba(test.polar)
    t_cls = (time.perf_counter() - t0) / max(len(test), 1)
    pred = np.asarray(classes)[np.argmax(proba, axis=1)]
    rate, recalls, cm = classification_rate(test.label, pred, classes)

    # novelty: log P(x); threshold for online use chosen on TRAINING data only
    nov = novelty(model, test.polar, novel.polar if len(novel) else None,
                  quantile=opts.novelty_quantile)
    known_score, threshold, auc = nov["score"], nov["threshold"], nov.get("auc")
    novel_score = nov.get("novel_score", np.zeros(0))

    # completion: same masks for every method
    masked = test.polar.astype(np.int64).copy()
    masked[masks] = -1
    t0 = time.perf_counter()
    filled = model.complete(masked)
    t_cmp = (time.perf_counter() - t0) / max(len(test), 1)
    correct = filled[masks] == test.polar[masks]
    completion = float(np.mean(correct))
    unchanged = bool(np.all(filled[~masks] == test.polar[~masks]))
    # beyond the paper: the per-cell Bayes decision (argmax of each cell's marginal
    # posterior, one derivative pass) maximises the expected fraction of correct cells
    t0 = time.perf_counter()
    marginal_fill = model.cell_marginals(masked).argmax(axis=-1)
    t_marg = (time.perf_counter() - t0) / max(len(test), 1)
    marginal_acc = float(np.mean(marginal_fill[masks] == test.polar[masks]))

    generated = {c: model.generate(c).tolist() for c in classes}
    return {
        "model": model,
        "classes": classes,
        "fit_seconds": t_fit,
        "history": [float(h) for h in model.history_],
        "n_hard_iter": int(model.n_hard_iter_),
        "classification_rate": rate,
        "per_class_recall": recalls,
        "confusion": cm.astype(float).tolist(),
        "entropy_mean": float(np.mean(entropy(proba))),
        "seconds_per_classification": t_cls,
        "novelty": {
            "auc": auc,
            "known_scores": known_score.tolist(),
            "novel_scores": novel_score.tolist(),
            "novel_labels": list(map(str, novel.label)),
            "threshold": threshold,
            "threshold_tpr": float(np.mean(known_score >= threshold)),
            "threshold_tnr": float(np.mean(novel_score < threshold)) if len(novel) else None,
        },
        "completion": {
            "accuracy": completion,
            "seconds_per_completion": t_cmp,
            "observed_unchanged": unchanged,
            "marginal_accuracy": marginal_acc,
            "seconds_per_marginal_completion": t_marg,
            "examples": _completion_examples(test, masked, filled, masks, classes),
        },
        "generated": generated,
    }


def _completion_examples(test, masked, filled, masks, classes, per_class: int = 2) -> list[dict]:
    out = []
    for c in classes:
        idx = np.flatnonzero(test.label == c)[:per_class]
        for i in idx:
            out.append(
                {
                    "label": c,
                    "true": test.polar[i].tolist(),
                    "filled": filled[i].tolist(),
                    "mask": masks[i].tolist(),
                    "accuracy": float(np.mean(filled[i][masks[i]] == test.polar[i][masks[i]])),
                }
            )
    return out


def _baselines_fold(train, test, novel, masks, opts: ProtocolOptions, fold: int) -> dict[str, Any]:
    from . import baselines

    seed = opts.seed + fold
    out: dict[str, Any] = {}
    out["classification"] = baselines.run_classification_baselines(
        train, test, seed=seed, quick=opts.quick
    )
    out["novelty"] = (
        baselines.run_novelty_baselines(train, test, novel, seed=seed, quick=opts.quick)
        if len(novel)
        else []
    )
    out["completion"] = baselines.run_completion_baselines(
        train, test, masks, seed=seed, quick=opts.quick, include_slow=opts.gan,
        method_options={"dcgan": dict(opts.gan_options)} if opts.gan else None,
        max_test=opts.gan_max_test if opts.gan else None,
    )
    return out


def run_protocol(
    dataset,
    options: ProtocolOptions | None = None,
    on_fold: Callable[[int, dict], None] | None = None,
) -> dict[str, Any]:
    """Run the four experiments over leave-one-floor-out folds; return the results."""
    opts = options or ProtocolOptions()
    known = dataset.known_mask()
    floors = sorted(int(f) for f in np.unique(dataset.floor[known]))
    if len(floors) < 2:
        raise ValueError(f"the protocol needs places on at least 2 floors, got floors {floors}")
    folds = []
    bar = _progress(len(floors), "folds", opts.progress)
    t_all = time.perf_counter()
    for k, f in enumerate(floors):
        train, test, novel = floor_split(dataset, f)
        masks = make_view_masks(len(test), seed=10_000 + opts.seed * 100 + k, bins=opts.mask_bins)
        bar.set_postfix_str(f"floor {f}: DGSM")
        res = _dgsm_fold(train, test, novel, masks, opts, k)
        res["floor"] = f
        res["n_train"], res["n_test"], res["n_novel"] = len(train), len(test), len(novel)
        if opts.baselines:
            bar.set_postfix_str(f"floor {f}: baselines")
            res["baselines"] = _baselines_fold(train, test, novel, masks, opts, k)
        if on_fold is not None:
            on_fold(k, res)
        folds.append(res)
        bar.update(1)
    bar.close()
    return summarise(folds, time.perf_counter() - t_all)


def _mean_std(values: list[float]) -> tuple[float, float]:
    a = np.asarray([v for v in values if v is not None], dtype=float)
    if a.size == 0:
        return float("nan"), float("nan")
    return float(a.mean()), float(a.std())


def summarise(folds: list[dict], seconds: float) -> dict[str, Any]:
    """Aggregate fold results (means/stds, pooled ROC) into the report's numbers."""
    classes = folds[0]["classes"]
    summary: dict[str, Any] = {"classes": classes, "seconds": seconds, "folds": []}
    rows_cls = {"DGSM": [f["classification_rate"] for f in folds]}
    rows_nov = {"DGSM": [f["novelty"]["auc"] for f in folds]}
    rows_cmp = {
        "DGSM": [f["completion"]["accuracy"] for f in folds],
        "DGSM (per-cell marginal argmax)": [f["completion"]["marginal_accuracy"] for f in folds],
    }
    cmp_time = {
        "DGSM": [f["completion"]["seconds_per_completion"] for f in folds],
        "DGSM (per-cell marginal argmax)": [
            f["completion"]["seconds_per_marginal_completion"] for f in folds
        ],
    }
    cms = {"DGSM": np.sum([np.asarray(f["confusion"]) for f in folds], axis=0)}
    pooled_known = np.concatenate([f["novelty"]["known_scores"] for f in folds])
    pooled_novel = np.concatenate([f["novelty"]["novel_scores"] for f in folds])
    rocs = {}
    if pooled_novel.size:
        rocs["DGSM"] = roc(pooled_known, pooled_novel)
    dev = "defaults chosen on a separate development building (simulator seed 1)"
    notes: dict[str, dict[str, str]] = {
        "classification": {"DGSM": dev + "; argmax_y P(y|x)"},
        "novelty": {"DGSM": "log P(x) = log sum_y P(y) P(x|y); no parameters"},
        "completion": {
            "DGSM": "MPE: one max-product upward and one downward pass, as in the paper",
            "DGSM (per-cell marginal argmax)": "beyond the paper: same model, each masked cell "
            "set to the argmax of its marginal posterior (one derivative pass)",
        },
    }
    for f in folds:
        b = f.get("baselines")
        if not b:
            continue
        for row in b["classification"]:
            key = row["method"] + (f" ({row['selection']})" if row.get("selection") else "")
            rows_cls.setdefault(key, []).append(row["classification_rate"])
            notes["classification"].setdefault(key, row.get("note", ""))
            if row.get("confusion") is not None:
                cm = np.asarray(row["confusion"], dtype=float)
                cms[key] = cms.get(key, 0) + cm
        for row in b["novelty"]:
            key = row["method"] + (f" ({row['selection']})" if row.get("selection") else "")
            rows_nov.setdefault(key, []).append(row["auc"])
            notes["novelty"].setdefault(key, row.get("note", ""))
            if "known_scores" in row:
                rocs.setdefault(key, {"known": [], "novel": []})
                rocs[key]["known"].extend(row["known_scores"])
                rocs[key]["novel"].extend(row["novel_scores"])
        for row in b["completion"]:
            key = row["method"]
            rows_cmp.setdefault(key, []).append(row["accuracy"])
            cmp_time.setdefault(key, []).append(row.get("seconds_per_completion"))
            notes["completion"].setdefault(key, row.get("note", ""))
    for key, r in list(rocs.items()):
        if "known" in r and r["novel"]:
            rocs[key] = roc(r["known"], r["novel"])
        elif "known" in r:
            del rocs[key]
    summary["classification"] = {k: _mean_std(v) + (v,) for k, v in rows_cls.items()}
    summary["novelty"] = {k: _mean_std(v) + (v,) for k, v in rows_nov.items()}
    summary["completion"] = {k: _mean_std(v) + (v,) for k, v in rows_cmp.items()}
    summary["completion_seconds"] = {
        k: float(np.nanmedian([t for t in v if t is not None])) if any(t is not None for t in v) else None
        for k, v in cmp_time.items()
    }
    summary["confusion"] = {
        k: (cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)).tolist() for k, cm in cms.items()
    }
    summary["roc"] = rocs
    summary["notes"] = notes
    for f in folds:
        summary["folds"].append(
            {
                k: v
                for k, v in f.items()
                if k not in ("model",)
            }
        )
    return summary
