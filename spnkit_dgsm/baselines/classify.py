"""Classification and novelty baselines: SVMs on geometric features, a modern classifier.

Every function takes datasets with the DGSM data contract (``.scan`` (N, 360) float,
``.polar`` (N, 21, 56) int8, ``.label`` (N,) str, ``.floor`` (N,) int and
``.metadata["scan_max_range"]``) and returns plain JSON-serialisable rows, one per
(method, hyper-parameter selection) pair, for the report.

Hyper-parameters are chosen two ways where the paper tuned on the test set:

``test_floor``
    the best grid point measured on the test floor itself, as the paper did: an
    optimistic upper bound, not an achievable number.
``cv_train_floors``
    leave-one-floor-out cross-validation on the training floors only (the honest
    number). For the one-class SVM, which has no novel samples to validate on, each
    known class in turn plays the novel class on the held-out training floor.
"""

from __future__ import annotations

import hashlib
import time
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC, OneClassSVM

from ..geometry import KNOWN_CLASSES, NOVEL_CLASSES
from ..metrics import auc as _auc
from ..metrics import classification_rate, roc
from ..metrics import mean_per_class_recall as _balanced_recall
from .features import feature_names, geometric_features


#: Grids (gamma is relative to 1 / n_features, scikit-learn's "scale" for standardised data).
SVM_C_GRID: tuple[float, ...] = (0.1, 1.0, 10.0, 100.0, 1000.0)
SVM_GAMMA_GRID: tuple[float, ...] = (0.03, 0.1, 0.3, 1.0, 3.0)
OCSVM_NU_GRID: tuple[float, ...] = (0.01, 0.05, 0.1, 0.3, 0.5)
OCSVM_GAMMA_GRID: tuple[float, ...] = (0.03, 0.1, 0.3, 1.0, 3.0)
QUICK_C_GRID: tuple[float, ...] = (1.0, 10.0, 100.0)
QUICK_GAMMA_GRID: tuple[float, ...] = (0.1, 0.3, 1.0)
QUICK_NU_GRID: tuple[float, ...] = (0.05, 0.2)

__all__ = [
    "KNOWN_CLASSES",
    "NOVEL_CLASSES",
    "classification_rate",
    "dataset_features",
    "polar_spectrum",
    "run_classification_baselines",
    "run_novelty_baselines",
]


# ----------------------------------------------------------------------------- helpers
def _check_dataset(ds: Any, name: str, fields: Sequence[str]) -> None:
    for f in fields:
        if not hasattr(ds, f):
            raise TypeError(f"{name} must have a .{f} attribute (the DGSM Dataset contract)")


def _scan_max_range(ds: Any) -> float:
    meta = getattr(ds, "metadata", None) or {}
    return float(meta.get("scan_max_range", 10.0))


_FEATURE_MEMO: OrderedDict[bytes, np.ndarray] = OrderedDict()
_FEATURE_MEMO_ROWS = 200_000


def dataset_features(ds: Any) -> np.ndarray:
    """Geometric features ``(N, F)`` of a dataset's virtual scans (see :mod:`.features`).

    Rows are memoised by content (scan bytes + max range), so the folds of a protocol,
    which see the same scans in different subsets, compute each scan's features once.
    """
    _check_dataset(ds, "dataset", ["scan"])
    scans = np.ascontiguousarray(ds.scan, dtype=np.float32)
    if scans.ndim != 2:
        raise ValueError(f"dataset.scan must have shape (N, n_beams); got {scans.shape}")
    max_range = _scan_max_range(ds)
    salt = np.float64(max_range).tobytes()
    keys = [hashlib.blake2b(row.tobytes() + salt, digest_size=16).digest() for row in scans]
    todo = [i for i, k in enumerate(keys) if k not in _FEATURE_MEMO]
    if todo:
        feats = geometric_features(scans[todo], max_range=max_range)
        for i, f in zip(todo, feats):
            _FEATURE_MEMO[keys[i]] = f
        while len(_FEATURE_MEMO) > _FEATURE_MEMO_ROWS:
            _FEATURE_MEMO.popitem(last=False)
    if not keys:
        return np.zeros((0, len(feature_names())))
    return np.stack([_FEATURE_MEMO[k] for k in keys])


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


def _default_classes(labels: np.ndarray) -> tuple[str, ...]:
    present = set(map(str, labels))
    known = tuple(c for c in KNOWN_CLASSES if c in present)
    return known + tuple(sorted(present - set(known)))


def _select(ds: Any, classes: Sequence[str]) -> np.ndarray:
    return np.isin(np.asarray(ds.label).astype(str), list(classes))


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


def _floor_splits(
    floors: np.ndarray, y: np.ndarray, seed: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Leave-one-floor-out splits; 3-fold stratified splits when there is one floor."""
    uniq = np.unique(floors)
    if len(uniq) >= 2:
        return [(np.flatnonzero(floors != f), np.flatnonzero(floors == f)) for f in uniq]
    from sklearn.model_selection import StratifiedKFold

    n_splits = int(min(3, np.min(np.unique(y, return_counts=True)[1])))
    if n_splits < 2:
        raise ValueError("cross-validation needs two floors or two samples of every class")
    return list(StratifiedKFold(n_splits, shuffle=True, random_state=seed).split(y, y))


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
    methods: Sequence[str] = ("svm_geometric", "mlp_polar", "mlp_polar_spectrum"),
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
        _check_dataset(ds, name, ["scan", "polar", "label", "floor"])
    unknown = set(methods) - {"svm_geometric", "hgb_polar", "mlp_polar", "mlp_polar_spectrum"}
    if unknown:
        raise ValueError(f"unknown classification baselines {sorted(unknown)}")
    classes = tuple(classes) if classes is not None else _default_classes(train_ds.label)
    tr, te = _select(train_ds, classes), _select(test_ds, classes)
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
    splits = _floor_splits(floors, y_tr, seed)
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
def _ocsvm(nu: float, gamma: float):
    return make_pipeline(StandardScaler(), OneClassSVM(nu=nu, gamma=gamma, kernel="rbf"))


def _subsample(idx: np.ndarray, limit: int, rng: np.random.Generator) -> np.ndarray:
    return idx if len(idx) <= limit else np.sort(rng.choice(idx, size=limit, replace=False))


def run_novelty_baselines(
    train_ds: Any,
    test_known_ds: Any,
    novel_ds: Any,
    seed: int = 0,
    quick: bool = False,
    classes: Sequence[str] | None = None,
    max_fit: int = 800,
) -> list[dict[str, Any]]:
    """One-class SVM novelty detection on the geometric features.

    The OC-SVM (RBF, standardised features) is fit on the known-class training samples;
    its decision function is the "known" score. Positives are ``test_known_ds``
    samples of the known classes, negatives all ``novel_ds`` samples. nu x gamma:

    - ``selection="test_floor"``: the grid point with the best test AUC (paper).
    - ``selection="cv_train_floors"``: honest; for every training floor and every known
      class, fit on the other floors without that class, and score the held-out
      floor's other-class samples (positives) against that class's samples
      (pseudo-novel negatives); the grid point with the best mean AUC wins.

    ``max_fit`` caps the samples per fit during the honest search (random subset).
    Each row: ``method``, ``selection``, ``auc``, ``fpr``, ``tpr``, ``known_scores``,
    ``novel_scores``, ``params``, ``seconds``, ``note``.
    """
    for name, ds in (
        ("train_ds", train_ds),
        ("test_known_ds", test_known_ds),
        ("novel_ds", novel_ds),
    ):
        _check_dataset(ds, name, ["scan", "label"])
    classes = tuple(classes) if classes is not None else _default_classes(train_ds.label)
    if len(novel_ds.label) == 0:
        raise ValueError("novel_ds is empty: novelty AUC needs novel (negative) samples")
    tr, te = _select(train_ds, classes), _select(test_known_ds, classes)
    if not te.any():
        raise ValueError("test_known_ds has no sample of the known classes")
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
    fit_idx = _subsample(np.arange(len(f_tr)), max(max_fit, 1), rng)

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
                tasks.append((_subsample(fit, max_fit, rng), pos, neg))
    if not tasks:  # one floor: hold out a class, score on the same floor (in-sample)
        for c in np.unique(y_tr):
            fit = np.flatnonzero(y_tr != c)
            tasks.append((_subsample(fit, max_fit, rng), fit, np.flatnonzero(y_tr == c)))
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


def feature_list() -> list[str]:
    """The geometric feature names used by the SVM baselines."""
    return feature_names()
