"""Per-class mixture of naive-Bayes components, built with spnkit as a shallow SPN.

The network over the cells and the class variable ``Y`` (the last variable)::

    root = sum_c P(y=c) * Product([Y = c], Sum_k w_ck * Product_v Sum_s theta_ckvs [x_v = s])

i.e. per class a sum over K products of per-cell categorical sums over the cell's
state indicators. Trained with spnkit's soft EM (:meth:`spnkit.CompiledSPN.fit`,
``method="soft_em"``) on labelled rows: ``Y`` is observed, so each class's mixture
is fitted on its class's samples only, exactly as K-component naive-Bayes mixtures
per class fitted one by one. It is the shallow model that shows what the depth of
DGSM adds: no cell ever meets another cell below the component sum.

:func:`select_components` chooses K on the training floors only: fit on all
training floors but one, score the mean per-class recall on the held-out training
floor, keep the best K (ties: the smaller K).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Any

import numpy as np

import spnkit
from spnkit import Indicator, Product, Sum

from ..geometry import N_STATES
from ..metrics import mean_per_class_recall

__all__ = ["NB_COMPONENT_GRID", "NB_HOW_CHOSEN", "NBMixture", "QUICK_NB_COMPONENT_GRID",
           "fit_selected_mixture", "select_components"]

#: K values tried on the training floors (the full run and ``quick=True``)
NB_COMPONENT_GRID: tuple[int, ...] = (1, 2, 4)
QUICK_NB_COMPONENT_GRID: tuple[int, ...] = (1, 2)
#: the report's "how chosen" for the mixture's rows
NB_HOW_CHOSEN = "K on a held-out training floor"


class NBMixture:
    """Per-class mixture of ``n_components`` naive-Bayes components (one spnkit SPN).

    ``fit(cells, labels)`` takes integer cell states ``(N, ...)`` in ``0 ..
    n_states - 1`` (any trailing shape, e.g. polar grids (N, 21, 56)); -1 marks a
    missing cell (marginalised). Soft EM runs at most ``max_iter`` iterations and
    stops when the mean training log-likelihood changes by less than ``tol``;
    ``smoothing`` is the M step's additive pseudo-count (Laplace for 1.0).
    """

    def __init__(self, n_components: int = 4, *, n_states: int = N_STATES,
                 smoothing: float = 1.0, max_iter: int = 50, tol: float = 1e-2,
                 seed: int = 0) -> None:
        if int(n_components) < 1:
            raise ValueError(f"n_components: expected an integer >= 1, got {n_components!r}")
        self.n_components = int(n_components)
        self.n_states = int(n_states)
        self.smoothing = float(smoothing)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.seed = int(seed)

    # ------------------------------------------------------------------ structure
    def _build(self, n_vars: int, n_classes: int) -> spnkit.CompiledSPN:
        ind = [[Indicator(v, s, self.n_states) for s in range(self.n_states)]
               for v in range(n_vars)]
        uniform = [1.0 / self.n_states] * self.n_states
        class_nodes = []
        for c in range(n_classes):
            comps = [Product([Sum(ind[v], uniform) for v in range(n_vars)])
                     for _ in range(self.n_components)]
            mix = Sum(comps, [1.0 / self.n_components] * self.n_components)
            class_nodes.append(Product([Indicator(n_vars, c, n_classes), mix], name=f"class:{c}"))
        return spnkit.compile(Sum(class_nodes, [1.0 / n_classes] * n_classes))

    def _rows(self, cells: Any, y: np.ndarray | None = None) -> np.ndarray:
        a = np.asarray(cells)
        if a.ndim < 2 or a.shape[0] == 0:
            raise ValueError(f"cells: expected an array (N, ...) with N >= 1, got shape {a.shape}")
        flat = a.reshape(a.shape[0], -1)
        if hasattr(self, "n_vars_") and flat.shape[1] != self.n_vars_:
            raise ValueError(f"cells: expected {self.n_vars_} cells per sample, got {flat.shape[1]}")
        if flat.size and (flat.min() < -1 or flat.max() >= self.n_states):
            raise ValueError(f"cells: expected states in -1 (missing) .. {self.n_states - 1}, got "
                             f"values from {flat.min()} to {flat.max()}")
        X = np.empty((flat.shape[0], flat.shape[1] + 1), dtype=np.float64)
        X[:, :-1] = flat
        X[:, -1] = -1 if y is None else y
        return X

    # ------------------------------------------------------------------ training
    def fit(self, cells: Any, labels: Sequence[Any]) -> NBMixture:
        """Build the SPN and train it with soft EM from random weights (seeded)."""
        labels = np.asarray(labels).astype(str)
        self.classes_ = sorted(set(labels.tolist()))
        if len(self.classes_) < 2:
            raise ValueError(f"labels: expected at least 2 classes, got {self.classes_}")
        X = self._rows(cells, np.searchsorted(self.classes_, labels).astype(np.float64))
        if X.shape[0] != labels.shape[0]:
            raise ValueError(f"labels: expected {X.shape[0]} labels, got {labels.shape[0]}")
        self.n_vars_ = X.shape[1] - 1
        net = self._build(self.n_vars_, len(self.classes_))
        self.history_ = net.fit(X, method="soft_em", max_iter=self.max_iter, tol=self.tol,
                                smoothing=self.smoothing, init="random", seed=self.seed)
        self.network_ = net
        self.class_nodes_ = np.array([net.index_of(f"class:{c}")
                                      for c in range(len(self.classes_))])
        self.train_log_likelihood_ = self.score_samples(cells)
        return self

    # ------------------------------------------------------------------ queries
    def _check_fitted(self) -> None:
        if not hasattr(self, "network_"):
            raise RuntimeError("this NBMixture is not fitted yet: call fit(cells, labels) first")

    def class_log_likelihood(self, cells: Any) -> np.ndarray:
        """log P(x, y) for every class y: (N, n_classes), one upward pass."""
        self._check_fitted()
        return self.network_.node_log_values(self._rows(cells), self.class_nodes_) + np.log(
            self._prior())

    def _prior(self) -> np.ndarray:
        net = self.network_
        pos = int(np.searchsorted(net.sum_nodes, int(net.root_index)))
        lo, hi = int(net.sum_edge_ptr[pos]), int(net.sum_edge_ptr[pos + 1])
        return np.asarray(net.weights[lo:hi], dtype=np.float64)

    def predict_proba(self, cells: Any) -> np.ndarray:
        """P(y | x): (N, n_classes)."""
        joint = self.class_log_likelihood(cells)
        joint -= joint.max(axis=1, keepdims=True)
        p = np.exp(joint)
        return p / p.sum(axis=1, keepdims=True)

    def predict(self, cells: Any) -> np.ndarray:
        """argmax_y log P(x | y) + log P(y), as label strings."""
        return np.asarray(self.classes_)[np.argmax(self.class_log_likelihood(cells), axis=1)]

    def score_samples(self, cells: Any) -> np.ndarray:
        """log P(x) = log sum_y P(y) P(x | y) per sample (the novelty score)."""
        self._check_fitted()
        return self.network_.log_likelihood(self._rows(cells))


def select_components(cells: np.ndarray, labels: np.ndarray, floors: np.ndarray,
                      grid: Sequence[int] = NB_COMPONENT_GRID, seed: int = 0,
                      **options: Any) -> tuple[int, dict[int, float]]:
    """K with the best mean per-class recall on a held-out training floor.

    The held-out floor is the last training floor; with one floor, every third
    sample (a fixed split). Returns ``(K, {K: held-out rate})``.
    """
    labels = np.asarray(labels).astype(str)
    floors = np.asarray(floors)
    uniq = np.unique(floors)
    held = floors == uniq[-1] if len(uniq) >= 2 else (np.arange(len(labels)) % 3 == 2)
    if len(set(labels[~held].tolist())) < 2 or not held.any():
        return int(min(grid)), {}
    scores = {}
    for k in grid:
        model = NBMixture(k, seed=seed, **options).fit(cells[~held], labels[~held])
        scores[int(k)] = mean_per_class_recall(labels[held], model.predict(cells[held]))
    best = max(scores, key=lambda k: (scores[k], -k))
    return best, scores


_FITTED: dict[bytes, tuple[NBMixture, dict[str, Any]]] = {}


def fit_selected_mixture(train_ds: Any, classes: Sequence[str], seed: int = 0,
                         quick: bool = False) -> tuple[NBMixture, dict[str, Any]]:
    """The mixture with K chosen on ``train_ds``'s floors (:func:`select_components`),
    refitted on all of ``train_ds``'s places of ``classes``; ``(model, info)``.

    Memoised by the training data's content, so the classification and novelty rows of
    a fold share one model (the last 4 fits are kept).
    """
    labels = np.asarray(train_ds.label).astype(str)
    keep = np.isin(labels, list(classes))
    polar = np.asarray(train_ds.polar)[keep]
    floors = np.asarray(train_ds.floor)[keep]
    key = hashlib.blake2b(polar.tobytes() + labels[keep].tobytes() + floors.tobytes()
                          + repr((seed, quick)).encode(), digest_size=16).digest()
    if key not in _FITTED:
        grid = QUICK_NB_COMPONENT_GRID if quick else NB_COMPONENT_GRID
        k, scores = select_components(polar, labels[keep], floors, grid, seed=seed)
        model = NBMixture(k, seed=seed).fit(polar, labels[keep])
        info = {"K": k, "K_grid": list(grid), "held_out_rate": {str(a): b for a, b in scores.items()},
                "em_iterations": len(model.history_) - 1, "smoothing": model.smoothing}
        while len(_FITTED) >= 4:
            _FITTED.pop(next(iter(_FITTED)))
        _FITTED[key] = (model, info)
    return _FITTED[key]
