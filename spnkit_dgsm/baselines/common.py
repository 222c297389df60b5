"""The dataset contract and helpers shared by the classification and novelty baselines.

Datasets follow the DGSM contract: ``.scan`` (N, 360) float, ``.polar`` (N, 21, 56)
int8, ``.label`` (N,) str, ``.floor`` (N,) int and ``.metadata["scan_max_range"]``.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..geometry import KNOWN_CLASSES
from .features import feature_names, geometric_features

__all__ = ["QUICK_GAMMA_GRID", "check_dataset", "dataset_features", "default_classes",
           "floor_splits", "select_classes", "subsample"]

#: gamma grid of the quick runs (relative to 1 / n_features), shared by SVM and OC-SVM
QUICK_GAMMA_GRID: tuple[float, ...] = (0.1, 0.3, 1.0)


def check_dataset(ds: Any, name: str, fields: Sequence[str]) -> None:
    """A TypeError naming ``name`` and the first missing attribute of ``fields``."""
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
    check_dataset(ds, "dataset", ["scan"])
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


def default_classes(labels: np.ndarray) -> tuple[str, ...]:
    present = set(map(str, labels))
    known = tuple(c for c in KNOWN_CLASSES if c in present)
    return known + tuple(sorted(present - set(known)))


def select_classes(ds: Any, classes: Sequence[str]) -> np.ndarray:
    return np.isin(np.asarray(ds.label).astype(str), list(classes))


def floor_splits(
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



def subsample(idx: np.ndarray, limit: int, rng: np.random.Generator) -> np.ndarray:
    """``idx`` itself, or a sorted random subset of ``limit`` of its entries."""
    return idx if len(idx) <= limit else np.sort(rng.choice(idx, size=limit, replace=False))
