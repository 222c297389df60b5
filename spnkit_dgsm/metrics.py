"""Evaluation metrics of the DGSM experiments: one source of truth.

- :func:`classification_rate`: the paper's metric, the mean per-class recall (with the
  per-class recalls and the confusion counts);
- :func:`mean_per_class_recall`: the same number alone;
- :func:`accuracy`: the plain rate, the fraction of samples classified correctly;
- :func:`roc` / :func:`auc`: ROC curve and area of a novelty score, known samples
  positive (high score), novel samples negative.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["accuracy", "auc", "classification_rate", "mean_per_class_recall", "roc"]


def _labels(y: Any) -> np.ndarray:
    return np.asarray(y).astype(str)


def classification_rate(
    y_true: Any, y_pred: Any, classes: Sequence[str]
) -> tuple[float, dict[str, float], np.ndarray]:
    """Mean per-class recall over the classes of ``classes`` present in ``y_true``.

    Returns ``(rate, {class: recall}, confusion counts (rows true, columns predicted,
    in ``classes`` order))``.
    """
    y_true, y_pred = _labels(y_true), _labels(y_pred)
    if y_true.shape != y_pred.shape:
        raise ValueError(f"y_pred: expected shape {y_true.shape} (one per y_true), got {y_pred.shape}")
    recalls = {c: float(np.mean(y_pred[y_true == c] == c)) for c in classes if np.any(y_true == c)}
    if not recalls:
        raise ValueError(f"no test sample belongs to the classes {list(classes)}")
    index = {c: i for i, c in enumerate(classes)}
    cm = np.zeros((len(classes), len(classes)), dtype=np.int64)
    for t, p in zip(y_true, y_pred):
        if t in index and p in index:
            cm[index[t], index[p]] += 1
    return float(np.mean(list(recalls.values()))), recalls, cm


def mean_per_class_recall(y_true: Any, y_pred: Any) -> float:
    """Mean over the classes present in ``y_true`` of the fraction predicted correctly."""
    y_true = _labels(y_true)
    return classification_rate(y_true, y_pred, sorted(set(y_true.tolist())))[0]


def accuracy(y_true: Any, y_pred: Any) -> float:
    """Fraction of samples whose prediction equals the true label."""
    y_true, y_pred = _labels(y_true), _labels(y_pred)
    if y_true.shape != y_pred.shape or y_true.size == 0:
        raise ValueError(f"expected equal, non-empty label arrays, got shapes {y_true.shape} and "
                         f"{y_pred.shape}")
    return float(np.mean(y_true == y_pred))


def _scores(known_score: Any, novel_score: Any) -> tuple[np.ndarray, np.ndarray]:
    known_score = np.asarray(known_score, dtype=np.float64).ravel()
    novel_score = np.asarray(novel_score, dtype=np.float64).ravel()
    if known_score.size == 0 or novel_score.size == 0:
        raise ValueError(f"ROC needs known and novel scores, got {known_score.size} known and "
                         f"{novel_score.size} novel")
    y = np.r_[np.ones(known_score.size), np.zeros(novel_score.size)]
    return y, np.r_[known_score, novel_score]


def auc(known_score: Any, novel_score: Any) -> float:
    """Area under the ROC curve: P(a known sample scores above a novel one), ties 1/2."""
    from sklearn.metrics import roc_auc_score

    return float(roc_auc_score(*_scores(known_score, novel_score)))


def roc(known_score: Any, novel_score: Any) -> dict[str, Any]:
    """ROC of a novelty score: known samples are positives (high score), novel negatives.

    Returns ``{"fpr", "tpr", "auc"}`` (lists and a float).
    """
    from sklearn.metrics import roc_curve

    y, s = _scores(known_score, novel_score)
    fpr, tpr, _ = roc_curve(y, s)
    return {"fpr": fpr.tolist(), "tpr": tpr.tolist(), "auc": auc(known_score, novel_score)}
