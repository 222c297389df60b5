"""Novelty baselines: a one-class SVM on the geometric features of the virtual scan.

Hyper-parameters are chosen two ways, as for the classification baselines
(:mod:`.classify`): ``test_floor`` (the best AUC on the test floor itself, the paper's
optimistic protocol) and ``cv_train_floors`` (on the training floors only: each known
class in turn plays the novel class on a held-out training floor).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import OneClassSVM

from ..metrics import auc as _auc
from ..metrics import roc
from .common import (
    QUICK_GAMMA_GRID,
    check_dataset,
    dataset_features,
    default_classes,
    select_classes,
    subsample,
)
from .nb_mixture import NB_HOW_CHOSEN, fit_selected_mixture

__all__ = ["NOVELTY_METHODS", "OCSVM_GAMMA_GRID", "OCSVM_NU_GRID", "QUICK_NU_GRID",
           "run_novelty_baselines"]

NOVELTY_METHODS = ("ocsvm", "nb_mixture")

OCSVM_NU_GRID: tuple[float, ...] = (0.01, 0.05, 0.1, 0.3, 0.5)
OCSVM_GAMMA_GRID: tuple[float, ...] = (0.03, 0.1, 0.3, 1.0, 3.0)
QUICK_NU_GRID: tuple[float, ...] = (0.05, 0.2)


def _ocsvm(nu: float, gamma: float):
    return make_pipeline(StandardScaler(), OneClassSVM(nu=nu, gamma=gamma, kernel="rbf"))


def run_novelty_baselines(
    train_ds: Any,
    test_known_ds: Any,
    novel_ds: Any,
    seed: int = 0,
    quick: bool = False,
    classes: Sequence[str] | None = None,
    max_fit: int = 800,
    methods: Sequence[str] = NOVELTY_METHODS,
) -> list[dict[str, Any]]:
    """One-class SVM novelty detection on the geometric features, and log P(x) of the
    per-class mixture of naive Bayes (``methods``: ``"ocsvm"``, ``"nb_mixture"``).

    The OC-SVM (RBF, standardised features) is fit on the known-class training samples;
    its decision function is the "known" score. Positives are ``test_known_ds``
    samples of the known classes, negatives all ``novel_ds`` samples. nu x gamma:

    - ``selection="test_floor"``: the grid point with the best test AUC (paper).
    - ``selection="cv_train_floors"``: honest; for every training floor and every known
      class, fit on the other floors without that class, and score the held-out
      floor's other-class samples (positives) against that class's samples
      (pseudo-novel negatives); the grid point with the best mean AUC wins.

    The mixture of naive Bayes (``selection="cv_train_floors"``) is the classification
    baseline's model (K chosen on a held-out training floor); its score is log P(x).

    ``max_fit`` caps the samples per fit during the honest search (random subset).
    Each row: ``method``, ``selection``, ``auc``, ``fpr``, ``tpr``, ``known_scores``,
    ``novel_scores``, ``params``, ``seconds``, ``note``.
    """
    for name, ds in (
        ("train_ds", train_ds),
        ("test_known_ds", test_known_ds),
        ("novel_ds", novel_ds),
    ):
        check_dataset(ds, name, ["scan", "label"])
    classes = tuple(classes) if classes is not None else default_classes(train_ds.label)
    if len(novel_ds.label) == 0:
        raise ValueError("novel_ds is empty: novelty AUC needs novel (negative) samples")
    tr, te = select_classes(train_ds, classes), select_classes(test_known_ds, classes)
    if not te.any():
        raise ValueError("test_known_ds has no sample of the known classes")
    unknown = set(methods) - set(NOVELTY_METHODS)
    if unknown:
        raise ValueError(f"unknown novelty baselines {sorted(unknown)}; expected some of "
                         f"{list(NOVELTY_METHODS)}")
    rows = []
    if "ocsvm" in methods:
        rows += _ocsvm_rows(train_ds, test_known_ds, novel_ds, tr, te, seed, quick, max_fit)
    if "nb_mixture" in methods:
        rows.append(_nb_mixture_row(train_ds, test_known_ds, novel_ds, classes, te, seed, quick))
    return rows


def _nb_mixture_row(train_ds, test_known_ds, novel_ds, classes, te, seed, quick) -> dict:
    t0 = time.perf_counter()
    model, info = fit_selected_mixture(train_ds, classes, seed=seed, quick=quick)
    pos = model.score_samples(np.asarray(test_known_ds.polar)[te])
    neg = model.score_samples(np.asarray(novel_ds.polar))
    curve = roc(pos, neg)
    return {
        "method": "mixture of naive Bayes (spnkit, soft EM)", "selection": "cv_train_floors",
        "auc": curve["auc"], "fpr": curve["fpr"], "tpr": curve["tpr"],
        "known_scores": pos.tolist(), "novel_scores": neg.tolist(), "params": info,
        "seconds": time.perf_counter() - t0, "how_chosen": NB_HOW_CHOSEN,
        "note": "log P(x) of the classification baseline's mixture (K chosen for "
                "classification on a held-out training floor)",
    }


def _ocsvm_rows(train_ds, test_known_ds, novel_ds, tr, te, seed, quick, max_fit) -> list[dict]:
    t0 = time.perf_counter()
    f_tr = dataset_features(train_ds)[tr]
    f_te = dataset_features(test_known_ds)[te]
    f_nov = dataset_features(novel_ds)
    t_feat = time.perf_counter() - t0
    n_feat = f_tr.shape[1]
    nus = QUICK_NU_GRID if quick else OCSVM_NU_GRID
    gammas = [g / n_feat for g in (QUICK_GAMMA_GRID if quick else OCSVM_GAMMA_GRID)]
    grid = [(nu, g) for nu in nus for g in gammas]
    rng = np.random.default_rng(seed)
    fit_idx = subsample(np.arange(len(f_tr)), max(max_fit, 1), rng)

    def finish(selection, nu, g, extra, seconds, note):
        model = _ocsvm(nu, g).fit(f_tr[fit_idx])
        pos, neg = model.decision_function(f_te), model.decision_function(f_nov)
        curve = roc(pos, neg)
        return {
            "method": "one-class SVM (geometric features)",
            "selection": selection,
            "auc": curve["auc"],
            "fpr": curve["fpr"],
            "tpr": curve["tpr"],
            "known_scores": pos.tolist(),
            "novel_scores": neg.tolist(),
            "params": {"nu": nu, "gamma": g, "n_features": n_feat, "grid": len(grid), **extra},
            "seconds": seconds,
            "note": note,
        }

    t0 = time.perf_counter()
    best = None
    for nu, g in grid:
        model = _ocsvm(nu, g).fit(f_tr[fit_idx])
        auc = _auc(model.decision_function(f_te), model.decision_function(f_nov))
        if best is None or auc > best[0]:
            best = (auc, nu, g)
    rows = [
        finish(
            "test_floor",
            best[1],
            best[2],
            {},
            time.perf_counter() - t0 + t_feat,
            "RBF one-class SVM; nu and gamma chosen for the best AUC on the test floor "
            "(the paper's protocol; optimistic)",
        )
    ]

    t0 = time.perf_counter()
    y_tr = np.asarray(train_ds.label).astype(str)[tr]
    floors = np.asarray(getattr(train_ds, "floor", np.zeros(len(train_ds.label))))[tr]
    tasks = []
    for f in np.unique(floors):
        for c in np.unique(y_tr):
            fit = np.flatnonzero((floors != f) & (y_tr != c))
            pos = np.flatnonzero((floors == f) & (y_tr != c))
            neg = np.flatnonzero(y_tr == c)
            if len(fit) and len(pos) and len(neg):
                tasks.append((subsample(fit, max_fit, rng), pos, neg))
    if not tasks:  # one floor: hold out a class, score on the same floor (in-sample)
        for c in np.unique(y_tr):
            fit = np.flatnonzero(y_tr != c)
            tasks.append((subsample(fit, max_fit, rng), fit, np.flatnonzero(y_tr == c)))
    best = None
    for nu, g in grid:
        aucs = []
        for fit, pos, neg in tasks:
            model = _ocsvm(nu, g).fit(f_tr[fit])
            aucs.append(
                _auc(model.decision_function(f_tr[pos]), model.decision_function(f_tr[neg]))
            )
        score = float(np.mean(aucs))
        if best is None or score > best[0]:
            best = (score, nu, g)
    rows.append(
        finish(
            "cv_train_floors",
            best[1],
            best[2],
            {"cv_auc": best[0], "cv_tasks": len(tasks)},
            time.perf_counter() - t0 + t_feat,
            "RBF one-class SVM; nu and gamma chosen on the training floors only (each known "
            "class in turn held out as pseudo-novel on a held-out floor)",
        )
    )
    return rows


