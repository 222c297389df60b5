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
from .metrics import accuracy, classification_rate, roc
from .model import DGSM, entropy
from .tasks.queries import novelty

__all__ = ["HOW_CHOSEN", "ProtocolOptions", "dgsm_fold", "floor_split", "run_protocol",
           "run_turned_frames"]

#: the report's "how chosen" column for the DGSM rows and for each baseline selection
HOW_CHOSEN = {
    "DGSM": "dev buildings (simulator seeds 1-5)",
    "DGSM (paper settings)": "paper (authors' settings, DGSM.paper())",
    "test_floor": "on the test floor (paper's protocol; optimistic)",
    "cv_train_floors": "CV on training floors",
    "fixed": "fixed, not tuned",
}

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
    #: also fit DGSM.paper() per fold (the "DGSM (paper settings)" rows), with these overrides
    paper_row: bool = True
    paper_params: dict[str, Any] = field(default_factory=dict)
    #: the simulator's ``floor_turns`` for the "turned frames" table (half the floors at 180)
    turned_floor_turns: Any = "turned"
    #: folds of the turned-frames table (None: all); DGSM and the classification baselines
    turned_folds: int | None = 2


#: the completion methods of the one DGSM the report compares (``DGSM.complete(method=)``)
COMPLETION_METHODS = ("max", "sum", "marginals")
#: completion method -> (row label, note)
COMPLETION_ROWS = {
    "max": ("MPE, as in the paper", "MPE: one max-product upward and one downward pass, as in "
            "the paper"),
    "sum": ("approximate marginal MAP", "sums upward, max downward: approximate marginal MAP "
            "of the masked cells"),
    "marginals": ("per-cell marginal argmax", "beyond the paper: each masked cell set to the "
                  "argmax of its marginal posterior (one derivative pass)"),
}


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


def _fit_dgsm(train, opts: ProtocolOptions, fold: int, paper: bool = False):
    """(fitted model, fit seconds); ``paper``: the authors' settings (DGSM.paper())."""
    params = dict(opts.paper_params if paper else opts.model_params)
    params.setdefault("seed", opts.seed + fold)
    if opts.quick:
        params.setdefault("max_iter", 10)
        params.setdefault("refine_iter", 0 if paper else 2)
        if not paper:
            params.setdefault("members", 2)
    t0 = time.perf_counter()
    model = (DGSM.paper(**params) if paper else DGSM(**params)).fit(train.polar, train.label)
    return model, time.perf_counter() - t0


def _paper_fold(train, test, novel, opts: ProtocolOptions, fold: int) -> dict[str, Any]:
    """Classification and novelty of DGSM.paper() on one fold."""
    model, t_fit = _fit_dgsm(train, opts, fold, paper=True)
    pred = model.predict(test.polar)
    rate, _, cm = classification_rate(test.label, pred, list(model.classes_))
    out = {"classification_rate": rate, "accuracy": accuracy(test.label, pred),
           "confusion": cm.astype(float).tolist(), "fit_seconds": t_fit,
           "n_hard_iter": int(model.n_hard_iter_), "auc": None}
    if len(novel):
        out["auc"] = roc(model.score_samples(test.polar), model.score_samples(novel.polar))["auc"]
    return out


def dgsm_fold(
    train, test, novel, masks: np.ndarray, opts: ProtocolOptions, fold: int
) -> dict[str, Any]:
    """One fold of the report's DGSM rows: fit ``DGSM(**opts.model_params)`` on
    ``train`` and run all four experiments on ``test`` / ``novel`` with the completion
    ``masks``; returns the fold's results (what ``run_protocol`` reports, the fitted
    model under ``"model"``). ``benchmarks/select_dgsm.py`` calls it on the
    development building."""
    model, t_fit = _fit_dgsm(train, opts, fold)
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

    # completion: same masks for every method; every completion method of the one model
    masked = test.polar.astype(np.int64).copy()
    masked[masks] = -1
    methods = {}
    for method in COMPLETION_METHODS:
        t0 = time.perf_counter()
        fill = model.complete(masked, method=method)
        methods[method] = {"accuracy": float(np.mean(fill[masks] == test.polar[masks])),
                           "seconds": (time.perf_counter() - t0) / max(len(test), 1),
                           "fill": fill}
    default = methods[model.completion if model.completion in methods else "max"]
    filled = default["fill"]
    unchanged = bool(np.all(filled[~masks] == test.polar[~masks]))

    generated = {c: model.generate(c).tolist() for c in classes}
    return {
        "model": model,
        "classes": classes,
        "fit_seconds": t_fit,
        "history": [float(h) for h in model.history_],
        "n_hard_iter": int(model.n_hard_iter_),
        "classification_rate": rate,
        "accuracy": accuracy(test.label, pred),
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
            "method": str(model.completion),
            "accuracy": default["accuracy"],
            "seconds_per_completion": default["seconds"],
            "observed_unchanged": unchanged,
            "by_method": {m: {k: v for k, v in r.items() if k != "fill"}
                          for m, r in methods.items()},
            "marginal_accuracy": methods["marginals"]["accuracy"],
            "seconds_per_marginal_completion": methods["marginals"]["seconds"],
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
        res = dgsm_fold(train, test, novel, masks, opts, k)
        if opts.paper_row:
            bar.set_postfix_str(f"floor {f}: DGSM (paper settings)")
            res["paper"] = _paper_fold(train, test, novel, opts, k)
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


def _row_key(row: dict) -> str:
    return row["method"] + (f" ({row['selection']})" if row.get("selection") else "")


def _how(row: dict) -> str:
    """A baseline row's "how chosen": its own ``how_chosen``, else from its selection."""
    if row.get("how_chosen"):
        return row["how_chosen"]
    return HOW_CHOSEN.get(row.get("selection") or "fixed", str(row.get("selection")))


def _confusion_accuracy(cm: Any) -> float:
    cm = np.asarray(cm, dtype=float)
    return float(np.trace(cm) / cm.sum()) if cm.sum() else float("nan")


class _Table:
    """Per-row values over folds, plus each row's note and how it was chosen."""

    def __init__(self) -> None:
        self.values: dict[str, list] = {}
        self.notes: dict[str, str] = {}
        self.how: dict[str, str] = {}

    def add(self, key: str, value: Any, note: str = "", how: str = "") -> None:
        self.values.setdefault(key, []).append(value)
        self.notes.setdefault(key, note)
        self.how.setdefault(key, how)

    def stats(self) -> dict[str, tuple]:
        return {k: _mean_std(v) + (v,) for k, v in self.values.items()}


def _classification_tables(folds: list[dict]) -> tuple[_Table, _Table, dict]:
    """(mean per-class recall, plain rate, summed confusions) of DGSM, paper row, baselines."""
    rate, plain = _Table(), _Table()
    cms: dict[str, Any] = {}
    dev = HOW_CHOSEN["DGSM"]
    for f in folds:
        rate.add("DGSM", f["classification_rate"], "argmax_y P(y|x)", dev)
        plain.add("DGSM", f.get("accuracy", _confusion_accuracy(f["confusion"])))
        cms["DGSM"] = cms.get("DGSM", 0) + np.asarray(f["confusion"])
        if f.get("paper"):
            key = "DGSM (paper settings)"
            rate.add(key, f["paper"]["classification_rate"], "hard EM only (sums up, max down, "
                     "unweighted), 20 pseudo-counts per edge, no smoothing, tol 0.05; argmax_y "
                     "log P(x|y) + log P(y)", HOW_CHOSEN[key])
            plain.add(key, f["paper"]["accuracy"])
        for row in (f.get("baselines") or {}).get("classification", []):
            key = _row_key(row)
            rate.add(key, row["classification_rate"], row.get("note", ""), _how(row))
            if row.get("confusion") is not None:
                plain.add(key, _confusion_accuracy(row["confusion"]))
                cms[key] = cms.get(key, 0) + np.asarray(row["confusion"], dtype=float)
    return rate, plain, cms


def _novelty_table(folds: list[dict]) -> tuple[_Table, dict]:
    nov, rocs = _Table(), {}
    for f in folds:
        nov.add("DGSM", f["novelty"]["auc"], "log P(x) = log sum_y P(y) P(x|y); no parameters",
                HOW_CHOSEN["DGSM"])
        if f.get("paper"):
            nov.add("DGSM (paper settings)", f["paper"]["auc"], "log P(x) of the paper-settings "
                    "model", HOW_CHOSEN["DGSM (paper settings)"])
        for row in (f.get("baselines") or {}).get("novelty", []):
            key = _row_key(row)
            nov.add(key, row["auc"], row.get("note", ""), _how(row))
            if "known_scores" in row:
                r = rocs.setdefault(key, {"known": [], "novel": []})
                r["known"].extend(row["known_scores"])
                r["novel"].extend(row["novel_scores"])
    pooled_known = np.concatenate([f["novelty"]["known_scores"] for f in folds])
    pooled_novel = np.concatenate([f["novelty"]["novel_scores"] for f in folds])
    out = {"DGSM": roc(pooled_known, pooled_novel)} if pooled_novel.size else {}
    out.update({k: roc(r["known"], r["novel"]) for k, r in rocs.items() if r["novel"]})
    return nov, out


def _completion_table(folds: list[dict]) -> tuple[_Table, dict]:
    cmp_, times = _Table(), {}
    for f in folds:
        c = f["completion"]
        default = c.get("method", "max")
        for method, r in c.get("by_method", {}).items():
            key = "DGSM" if method == default else f"DGSM ({COMPLETION_ROWS[method][0]})"
            note = COMPLETION_ROWS[method][1] + (" (the default)" if method == default else "")
            cmp_.add(key, r["accuracy"], note, HOW_CHOSEN["DGSM"])
            times.setdefault(key, []).append(r["seconds"])
        for row in (f.get("baselines") or {}).get("completion", []):
            key = row["method"]
            cmp_.add(key, row["accuracy"], row.get("note", ""), _how(row))
            times.setdefault(key, []).append(row.get("seconds_per_completion"))
    seconds = {k: float(np.nanmedian([t for t in v if t is not None]))
               if any(t is not None for t in v) else None for k, v in times.items()}
    return cmp_, seconds


def summarise(folds: list[dict], seconds: float) -> dict[str, Any]:
    """Aggregate fold results (means/stds, pooled ROC) into the report's numbers."""
    rate, plain, cms = _classification_tables(folds)
    nov, rocs = _novelty_table(folds)
    cmp_, cmp_seconds = _completion_table(folds)
    return {
        "classes": folds[0]["classes"],
        "seconds": seconds,
        "classification": rate.stats(),
        "classification_accuracy": plain.stats(),
        "novelty": nov.stats(),
        "completion": cmp_.stats(),
        "completion_seconds": cmp_seconds,
        "confusion": {k: (cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)).tolist()
                      for k, cm in cms.items()},
        "roc": rocs,
        "notes": {"classification": rate.notes, "novelty": nov.notes, "completion": cmp_.notes},
        "how_chosen": {"classification": rate.how, "novelty": nov.how, "completion": cmp_.how},
        "folds": [{k: v for k, v in f.items() if k != "model"} for f in folds],
    }


def run_turned_frames(dataset, options: ProtocolOptions | None = None) -> dict[str, Any]:
    """Classification of DGSM and the classification baselines on a building whose floors'
    map frames are turned (``dataset``), over the first ``options.turned_folds`` folds."""
    from . import baselines

    opts = options or ProtocolOptions()
    known = dataset.known_mask()
    floors = sorted(int(f) for f in np.unique(dataset.floor[known]))[: opts.turned_folds]
    folds = []
    invariant = False
    t0 = time.perf_counter()
    bar = _progress(len(floors), "turned frames", opts.progress)
    for k, f in enumerate(floors):
        train, test, _ = floor_split(dataset, f)
        model, t_fit = _fit_dgsm(train, opts, k)
        invariant = bool(getattr(model, "invariant", False))
        pred = model.predict(test.polar)
        rate, _, cm = classification_rate(test.label, pred, list(model.classes_))
        fold = {"classes": list(model.classes_), "classification_rate": rate,
                "accuracy": accuracy(test.label, pred), "confusion": cm.tolist(),
                "fit_seconds": t_fit, "floor": f}
        if opts.baselines:
            fold["baselines"] = {"classification": baselines.run_classification_baselines(
                train, test, seed=opts.seed + k, quick=opts.quick)}
        folds.append(fold)
        bar.update(1)
    bar.close()
    rate, plain, _ = _classification_tables(folds)
    return {"floors": floors, "seconds": time.perf_counter() - t0,
            "floor_turns_deg": (getattr(dataset, "metadata", None) or {}).get(
                "parameters", {}).get("floor_turns_deg", opts.turned_floor_turns),
            "classification": rate.stats(), "classification_accuracy": plain.stats(),
            "how_chosen": rate.how, "invariant": invariant}

