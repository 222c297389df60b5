"""Classification baselines: SVMs on geometric features, MLPs on the polar grid and the
per-class mixture of naive Bayes built with spnkit.

Every function takes datasets with the DGSM data contract (see :mod:`.common`) and
returns plain JSON-serialisable rows, one per (method, hyper-parameter selection) pair,
for the report.

Hyper-parameters are chosen two ways where the paper tuned on the test set:

``test_floor``
    the best grid point measured on the test floor itself, as the paper did: an
    optimistic upper bound, not an achievable number.
``cv_train_floors``
    chosen on the training floors only (the honest number): leave-one-floor-out
    cross-validation for the SVM, a held-out training floor for the number of
    naive-Bayes components.

The novelty baselines live in :mod:`.novelty` (also importable from here, as before).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from ..geometry import KNOWN_CLASSES, NOVEL_CLASSES
from ..metrics import classification_rate
from ..metrics import mean_per_class_recall as _balanced_recall
from .common import (
    QUICK_GAMMA_GRID,
    check_dataset,
    dataset_features,
    default_classes,
    floor_splits,
    select_classes,
)
from .features import feature_names
from .nb_mixture import NB_HOW_CHOSEN, fit_selected_mixture
from .novelty import (  # noqa: F401  (the old import path of the novelty baselines)
    OCSVM_GAMMA_GRID,
    OCSVM_NU_GRID,
    QUICK_NU_GRID,
    run_novelty_baselines,
)

#: Grids (gamma is relative to 1 / n_features, scikit-learn's "scale" for standardised data).
SVM_C_GRID: tuple[float, ...] = (0.1, 1.0, 10.0, 100.0, 1000.0)
SVM_GAMMA_GRID: tuple[float, ...] = (0.03, 0.1, 0.3, 1.0, 3.0)
QUICK_C_GRID: tuple[float, ...] = (1.0, 10.0, 100.0)

#: every classification method, and those run by default
CLASSIFICATION_METHODS = ("svm_geometric", "hgb_polar", "mlp_polar", "mlp_polar_spectrum",
                          "nb_mixture")
DEFAULT_CLASSIFICATION_METHODS = ("svm_geometric", "mlp_polar", "mlp_polar_spectrum",
                                  "nb_mixture")

__all__ = [
    "CLASSIFICATION_METHODS",
    "DEFAULT_CLASSIFICATION_METHODS",
    "KNOWN_CLASSES",
    "NOVEL_CLASSES",
    "classification_rate",
    "dataset_features",
    "polar_spectrum",
    "run_classification_baselines",
    "run_novelty_baselines",
]


# ----------------------------------------------------------------------------- helpers
def _one_hot_polar(polar: np.ndarray) -> np.ndarray:
    """``(N, ...)`` cells in {0, 1, 2} -> ``(N, n_cells * 3)`` float32 one-hot."""
    flat = np.asarray(polar).reshape(len(polar), -1).astype(np.int64)
    if flat.size and (flat.min() < 0 or flat.max() > 2):
        raise ValueError("polar grids must hold 0 (unknown), 1 (empty) or 2 (occupied)")
    return np.eye(3, dtype=np.float32)[flat].reshape(len(flat), -1)


def polar_spectrum(polar: np.ndarray) -> np.ndarray:
    """Rotation-invariant features of polar grids ``(N, rings, angles)``.

    For every ring and state (one-hot), the magnitudes of the DFT along the angle axis:
    turning the robot rolls the angle axis, which leaves these magnitudes unchanged.
    ``(N, rings * (angles // 2 + 1) * 3)`` float32.
    """
    g = np.asarray(polar)
    if g.ndim != 3:
        raise ValueError(f"polar grids must have shape (N, rings, angles); got {g.shape}")
    one_hot = np.eye(3, dtype=np.float32)[g.astype(np.int64)]
    return np.abs(np.fft.rfft(one_hot, axis=2)).astype(np.float32).reshape(len(g), -1)


def _row(method, selection, y_true, y_pred, classes, params, seconds, note) -> dict[str, Any]:
    rate, recalls, cm = classification_rate(y_true, y_pred, classes)
    return {
        "method": method,
        "selection": selection,
        "classification_rate": rate,
        "per_class_recall": recalls,
        "confusion": cm.tolist(),
        "classes": list(classes),
        "params": params,
        "seconds": seconds,
        "note": note,
    }


def _svc(c: float, gamma: float, seed: int):
    return make_pipeline(
        StandardScaler(),
        SVC(C=c, gamma=gamma, kernel="rbf", class_weight="balanced", random_state=seed),
    )


# ------------------------------------------------------------------------ classification
def run_classification_baselines(
    train_ds: Any,
    test_ds: Any,
    seed: int = 0,
    quick: bool = False,
    classes: Sequence[str] | None = None,
    methods: Sequence[str] = DEFAULT_CLASSIFICATION_METHODS,
) -> list[dict[str, Any]]:
    """Fit the classification baselines on ``train_ds``, evaluate on ``test_ds``.

    Methods:

    - ``svm_geometric``: RBF SVM (balanced class weights) on standardised geometric
      features; C x gamma grid chosen on the test floor (``selection="test_floor"``,
      the paper's optimistic protocol) and by leave-one-floor-out CV on the training
      floors (``selection="cv_train_floors"``).
    - ``hgb_polar`` (not run by default: minutes per fold on 2 cores): histogram
      gradient boosting on the polar cell values (balanced
      class weights, early stopping on a 10% split of the training data; fixed
      hyper-parameters, so ``selection="fixed"``).
    - ``mlp_polar``: a one-hidden-layer MLP (128 ReLU units, L2 1e-3, early stopping on
      10% of the training data) on the one-hot polar cells. Not rotation invariant:
      it fails when floors are seen at other headings than the training floors.
    - ``mlp_polar_spectrum``: the same MLP (L2 1e-2) on standardised
      :func:`polar_spectrum` features (rotation invariant).

    ``classes`` defaults to the known classes present in ``train_ds``; samples of
    other classes are ignored. Each row: ``method``, ``selection``,
    ``classification_rate`` (mean per-class recall), ``per_class_recall``,
    ``confusion`` (counts, rows true class in ``classes`` order), ``classes``,
    ``params``, ``seconds`` (fit + predict + selection) and ``note``.
    """
    for name, ds in (("train_ds", train_ds), ("test_ds", test_ds)):
        check_dataset(ds, name, ["scan", "polar", "label", "floor"])
    unknown = set(methods) - set(CLASSIFICATION_METHODS)
    if unknown:
        raise ValueError(f"unknown classification baselines {sorted(unknown)}")
    classes = tuple(classes) if classes is not None else default_classes(train_ds.label)
    tr, te = select_classes(train_ds, classes), select_classes(test_ds, classes)
    y_tr = np.asarray(train_ds.label).astype(str)[tr]
    y_te = np.asarray(test_ds.label).astype(str)[te]
    if len(np.unique(y_tr)) < 2:
        raise ValueError(f"training data needs at least 2 classes, got {sorted(set(y_tr))}")
    rows: list[dict[str, Any]] = []

    if "svm_geometric" in methods:
        rows += _svm_rows(train_ds, test_ds, tr, te, y_tr, y_te, classes, seed, quick)
    if "hgb_polar" in methods or "mlp_polar" in methods:
        x_tr = _one_hot_polar(np.asarray(train_ds.polar)[tr])
        x_te = _one_hot_polar(np.asarray(test_ds.polar)[te])
        if "hgb_polar" in methods:
            t0 = time.perf_counter()
            params = {
                "max_iter": 60 if quick else 200,
                "learning_rate": 0.1,
                "max_leaf_nodes": 15,
                "l2_regularization": 1.0,
                "class_weight": "balanced",
                "early_stopping": True,
                "validation_fraction": 0.1,
                "n_iter_no_change": 15,
                "random_state": seed,
            }
            cells_tr = np.asarray(train_ds.polar)[tr].reshape(int(tr.sum()), -1)
            cells_te = np.asarray(test_ds.polar)[te].reshape(int(te.sum()), -1)
            clf = HistGradientBoostingClassifier(**params).fit(cells_tr, y_tr)
            pred = clf.predict(cells_te)
            params["n_iter_run"] = int(clf.n_iter_)
            rows.append(
                _row(
                    "gradient boosting (polar cells)",
                    "fixed",
                    y_te,
                    pred,
                    classes,
                    params,
                    time.perf_counter() - t0,
                    "HistGradientBoosting, fixed hyper-parameters, early stopping on 10% of "
                    "the training floors",
                )
            )
        if "mlp_polar" in methods:
            rows.append(
                _mlp_row(
                    "MLP (one-hot polar cells)",
                    x_tr,
                    y_tr,
                    x_te,
                    y_te,
                    classes,
                    seed,
                    quick,
                    alpha=1e-3,
                    note="128 ReLU units, fixed hyper-parameters, early stopping on 10% of the "
                    "training floors",
                )
            )
    if "mlp_polar_spectrum" in methods:
        s_tr = polar_spectrum(np.asarray(train_ds.polar)[tr])
        s_te = polar_spectrum(np.asarray(test_ds.polar)[te])
        rows.append(
            _mlp_row(
                "MLP (rotation-invariant polar spectrum)",
                s_tr,
                y_tr,
                s_te,
                y_te,
                classes,
                seed,
                quick,
                alpha=1e-2,
                note="|DFT| over angle of each ring's one-hot cells, standardised; 128 ReLU "
                "units, fixed hyper-parameters, early stopping on 10% of the training floors",
            )
        )
    if "nb_mixture" in methods:
        t0 = time.perf_counter()
        model, info = fit_selected_mixture(train_ds, classes, seed=seed, quick=quick)
        rows.append(_row(
            "mixture of naive Bayes (spnkit, soft EM)", "cv_train_floors", y_te,
            model.predict(np.asarray(test_ds.polar)[te]), classes, info,
            time.perf_counter() - t0,
            "per class a sum over K products of per-cell categorical sums (a shallow SPN), "
            "soft EM; K chosen on a held-out training floor"))
        rows[-1]["how_chosen"] = NB_HOW_CHOSEN
    return rows


def _mlp_row(method, x_tr, y_tr, x_te, y_te, classes, seed, quick, alpha, note) -> dict:
    t0 = time.perf_counter()
    params = {
        "hidden_layer_sizes": (128,),
        "alpha": alpha,
        "learning_rate_init": 1e-3,
        "max_iter": 60 if quick else 200,
        "early_stopping": True,
        "validation_fraction": 0.1,
        "n_iter_no_change": 10,
        "random_state": seed,
    }
    clf = make_pipeline(StandardScaler(), MLPClassifier(**params)).fit(x_tr, y_tr)
    pred = clf.predict(x_te)
    params["hidden_layer_sizes"] = list(params["hidden_layer_sizes"])
    params["n_iter_run"] = int(clf[-1].n_iter_)
    return _row(method, "fixed", y_te, pred, classes, params, time.perf_counter() - t0, note)


def _svm_rows(train_ds, test_ds, tr, te, y_tr, y_te, classes, seed, quick) -> list[dict]:
    t0 = time.perf_counter()
    f_tr = dataset_features(train_ds)[tr]
    f_te = dataset_features(test_ds)[te]
    t_feat = time.perf_counter() - t0
    n_feat = f_tr.shape[1]
    c_grid = QUICK_C_GRID if quick else SVM_C_GRID
    g_grid = [g / n_feat for g in (QUICK_GAMMA_GRID if quick else SVM_GAMMA_GRID)]
    grid = [(c, g) for c in c_grid for g in g_grid]

    # (a) paper: best grid point on the test floor
    t0 = time.perf_counter()
    best = None
    for c, g in grid:
        pred = _svc(c, g, seed).fit(f_tr, y_tr).predict(f_te)
        score = _balanced_recall(y_te, pred)
        if best is None or score > best[0]:
            best = (score, c, g, pred)
    _, c_best, g_best, pred_best = best
    rows = [
        _row(
            "SVM (geometric features)",
            "test_floor",
            y_te,
            pred_best,
            classes,
            {"C": c_best, "gamma": g_best, "n_features": n_feat, "grid": len(grid)},
            time.perf_counter() - t0 + t_feat,
            "RBF SVM; C and gamma chosen on the test floor (the paper's protocol; optimistic)",
        )
    ]

    # (b) honest: leave-one-floor-out CV on the training floors
    t0 = time.perf_counter()
    floors = np.asarray(train_ds.floor)[tr]
    splits = floor_splits(floors, y_tr, seed)
    best = None
    for c, g in grid:
        scores = []
        for i_fit, i_val in splits:
            if len(np.unique(y_tr[i_fit])) < 2:
                continue
            pred = _svc(c, g, seed).fit(f_tr[i_fit], y_tr[i_fit]).predict(f_tr[i_val])
            scores.append(_balanced_recall(y_tr[i_val], pred))
        score = float(np.mean(scores)) if scores else -1.0
        if best is None or score > best[0]:
            best = (score, c, g)
    cv_score, c_cv, g_cv = best
    pred = _svc(c_cv, g_cv, seed).fit(f_tr, y_tr).predict(f_te)
    rows.append(
        _row(
            "SVM (geometric features)",
            "cv_train_floors",
            y_te,
            pred,
            classes,
            {
                "C": c_cv,
                "gamma": g_cv,
                "cv_rate": cv_score,
                "n_features": n_feat,
                "grid": len(grid),
            },
            time.perf_counter() - t0 + t_feat,
            "RBF SVM; C and gamma chosen by leave-one-floor-out CV on the training floors",
        )
    )
    return rows


# ---------------------------------------------------------------------------- novelty
def feature_list() -> list[str]:
    """The geometric feature names used by the SVM baselines."""
    return feature_names()
