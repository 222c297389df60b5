"""Completion baselines: fill masked cells of occupancy grids.

A completion baseline is any object with

``fit(train_grids) -> self``
    ``train_grids``: int array ``(N, *shape)`` with values 0 (unknown), 1 (empty),
    2 (occupied).
``complete(grids) -> filled``
    ``grids``: the same shape with ``-1`` in the cells to fill; returns an int8 array in
    which every ``-1`` cell holds 0, 1 or 2 and every other cell is unchanged.

plus the attributes ``name`` and ``representations`` (a subset of ``("polar",
"cartesian")``). Built-in baselines are registered through the
``spnkit_dgsm_register_completion_baselines`` hook (:mod:`.plugin`), as a third-party
plugin (e.g. ``spnkit-dcgan``) would register its own.

Masks: :func:`make_view_masks` is the paper's DGSM mask (14 consecutive angle bins x
all 21 rings); :func:`make_edge_square_masks` the paper's GAN mask (a square of 25% of
the Cartesian grid at a random position along the edges).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..geometry import N_ANGLES, N_RINGS

MASKED = -1

__all__ = [
    "KNNCompletion",
    "ModeCompletion",
    "apply_mask",
    "check_completion",
    "completion_accuracy",
    "make_edge_square_masks",
    "make_view_masks",
    "run_completion_baselines",
]


# ------------------------------------------------------------------------------ masks
def make_view_masks(
    n: int, seed: int, bins: int = 14, n_rings: int = N_RINGS, n_angles: int = N_ANGLES,
    max_start: int = N_ANGLES - 14
) -> np.ndarray:
    """Boolean masks ``(n, n_rings, n_angles)``: ``bins`` consecutive angle bins, all rings.

    The start bin is uniform in ``[0, max_start)`` (no wrap-around), one per sample, drawn
    from ``numpy.random.default_rng(seed)``. True marks a masked cell.
    """
    if n < 0 or bins <= 0 or max_start <= 0 or max_start + bins - 1 > n_angles:
        raise ValueError(
            f"need n >= 0, bins > 0 and 0 < max_start <= n_angles - bins + 1; got n={n}, "
            f"bins={bins}, max_start={max_start}, n_angles={n_angles}"
        )
    starts = np.random.default_rng(seed).integers(0, max_start, size=n)
    masks = np.zeros((n, n_rings, n_angles), dtype=bool)
    for i, s in enumerate(starts):
        masks[i, :, s : s + bins] = True
    return masks


def make_edge_square_masks(n: int, seed: int, size: int = 36, fraction: float = 0.25) -> np.ndarray:
    """Boolean masks ``(n, size, size)``: a square of ``fraction`` of the grid touching an edge.

    The side is ``round(size * sqrt(fraction))`` (18 for a 36 x 36 grid); the edge
    (north, east, south, west) is uniform and the position along it uniform.
    """
    side = round(size * np.sqrt(fraction))
    if n < 0 or not 0 < side <= size:
        raise ValueError(f"need n >= 0 and 0 < fraction <= 1; got n={n}, fraction={fraction}")
    rng = np.random.default_rng(seed)
    edges = rng.integers(0, 4, size=n)
    offsets = rng.integers(0, size - side + 1, size=n)
    masks = np.zeros((n, size, size), dtype=bool)
    far = size - side
    for i, (e, o) in enumerate(zip(edges, offsets)):
        r, c = [(0, o), (o, far), (far, o), (o, 0)][e]
        masks[i, r : r + side, c : c + side] = True
    return masks


def apply_mask(grids: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """Copy of ``grids`` (int8) with ``-1`` where ``masks`` is True."""
    grids = np.asarray(grids)
    masks = np.asarray(masks, dtype=bool)
    if grids.shape != masks.shape:
        raise ValueError(f"grids {grids.shape} and masks {masks.shape} must have the same shape")
    out = grids.astype(np.int8, copy=True)
    out[masks] = MASKED
    return out


def completion_accuracy(filled: np.ndarray, truth: np.ndarray, masks: np.ndarray) -> float:
    """Fraction of masked cells whose filled value equals the truth (unknown is a value)."""
    masks = np.asarray(masks, dtype=bool)
    if not masks.any():
        raise ValueError("masks select no cell")
    return float(np.mean(np.asarray(filled)[masks] == np.asarray(truth)[masks]))


def check_completion(masked: np.ndarray, filled: np.ndarray) -> None:
    """Raise ``ValueError`` unless ``filled`` keeps known cells and fills every masked one."""
    if filled.shape != masked.shape:
        raise ValueError(f"completion returned shape {filled.shape}, expected {masked.shape}")
    known = masked != MASKED
    if np.any(filled[known] != masked[known]):
        raise ValueError("completion changed known (unmasked) cells")
    if np.any((filled[~known] < 0) | (filled[~known] > 2)):
        raise ValueError("completion left masked cells outside {0, 1, 2}")


def _check_train(grids: np.ndarray) -> np.ndarray:
    g = np.asarray(grids)
    if g.ndim < 2 or len(g) == 0:
        raise ValueError(f"training grids must be a non-empty array (N, ...); got shape {g.shape}")
    if g.min() < 0 or g.max() > 2:
        raise ValueError("training grids must hold only 0 (unknown), 1 (empty), 2 (occupied)")
    return g.astype(np.int8)


def _check_masked(grids: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    g = np.asarray(grids)
    if g.shape[1:] != shape:
        raise ValueError(f"grids to complete must have shape (N, {shape}); got {g.shape}")
    if g.size and (g.min() < MASKED or g.max() > 2):
        raise ValueError("grids to complete must hold -1 (masked), 0, 1 or 2")
    return g.astype(np.int8)


# -------------------------------------------------------------------------- baselines
class ModeCompletion:
    """Fill each masked cell with that cell's most frequent training value."""

    name = "mode"
    representations = ("polar", "cartesian")

    def __init__(self) -> None:
        self.mode_: np.ndarray | None = None

    def __repr__(self) -> str:
        return "ModeCompletion()"

    def fit(self, train_grids: np.ndarray) -> ModeCompletion:
        g = _check_train(train_grids)
        counts = np.stack([(g == v).sum(axis=0) for v in range(3)])
        self.mode_ = counts.argmax(axis=0).astype(np.int8)
        return self

    def complete(self, grids: np.ndarray) -> np.ndarray:
        if self.mode_ is None:
            raise RuntimeError("ModeCompletion.complete called before fit")
        g = _check_masked(grids, self.mode_.shape)
        return np.where(g == MASKED, self.mode_[None], g).astype(np.int8)


class KNNCompletion:
    """k-nearest-neighbour imputation on one-hot cells (``KNNImputer`` semantics, fast).

    Each cell is three indicator columns; masked cells are missing. Neighbours are the
    training grids closest in ``nan_euclidean`` distance over the known columns; a
    masked cell takes the value with the largest (``weights="distance"``: inverse
    distance weighted) share among the ``n_neighbors`` neighbours. This is exactly what
    scikit-learn's ``KNNImputer(weights=...)`` followed by an argmax over the three
    indicators does (up to ties); squared distances are mismatch counts, computed
    with one matrix product, so it scales to thousands of grids. ``max_train`` caps the
    donor grids (random subset).
    """

    name = "knn"
    representations = ("polar", "cartesian")

    def __init__(
        self,
        n_neighbors: int = 10,
        weights: str = "distance",
        max_train: int = 20000,
        batch_size: int = 512,
        seed: int = 0,
    ) -> None:
        if n_neighbors < 1:
            raise ValueError(f"n_neighbors must be >= 1; got {n_neighbors}")
        if weights not in ("uniform", "distance"):
            raise ValueError(f'weights must be "uniform" or "distance"; got {weights!r}')
        self.n_neighbors = n_neighbors
        self.weights = weights
        self.max_train = max_train
        self.batch_size = batch_size
        self.seed = seed
        self.shape_: tuple[int, ...] | None = None
        self.train_: np.ndarray | None = None
        self.params_ = {"n_neighbors": n_neighbors, "weights": weights}

    def __repr__(self) -> str:
        return f"KNNCompletion(n_neighbors={self.n_neighbors}, weights={self.weights!r})"

    def fit(self, train_grids: np.ndarray) -> KNNCompletion:
        g = _check_train(train_grids)
        if len(g) > self.max_train:
            idx = np.random.default_rng(self.seed).choice(len(g), self.max_train, replace=False)
            g = g[np.sort(idx)]
        self.shape_ = g.shape[1:]
        flat = g.reshape(len(g), -1).astype(np.int64)
        self.train_ = flat.astype(np.int8)
        self._onehot = np.eye(3, dtype=np.float32)[flat].reshape(len(g), -1)
        return self

    def complete(self, grids: np.ndarray) -> np.ndarray:
        if self.train_ is None:
            raise RuntimeError("KNNCompletion.complete called before fit")
        g = _check_masked(grids, self.shape_)
        flat = g.reshape(len(g), -1)
        out = flat.copy()
        n_train, n_cells = self.train_.shape
        k = min(self.n_neighbors, n_train)
        for lo in range(0, len(flat), self.batch_size):
            chunk = flat[lo : lo + self.batch_size]
            known = chunk != MASKED
            onehot = np.eye(3, dtype=np.float32)[np.clip(chunk, 0, 2)]
            onehot[~known] = 0.0
            matches = onehot.reshape(len(chunk), -1) @ self._onehot.T  # (b, n_train)
            n_known = known.sum(axis=1, keepdims=True)
            # nan_euclidean: sqrt(total / present * squared distance on present columns)
            sq = 2.0 * (n_known - matches)
            dist = np.sqrt(np.maximum(sq, 0.0) * n_cells / np.maximum(n_known, 1))
            nn = np.argpartition(dist, k - 1, axis=1)[:, :k] if k < n_train else None
            if nn is None:
                nn = np.broadcast_to(np.arange(n_train), (len(chunk), n_train))
            d_nn = np.take_along_axis(dist, nn, axis=1)
            if self.weights == "uniform":
                w = np.ones_like(d_nn)
            else:
                zero = d_nn == 0
                w = np.where(
                    zero.any(axis=1, keepdims=True),
                    zero.astype(float),
                    1.0 / np.where(zero, 1.0, d_nn),
                )
            values = self.train_[nn]  # (b, k, cells)
            votes = np.stack([np.sum(w[:, :, None] * (values == v), axis=1) for v in range(3)])
            best = votes.argmax(axis=0).astype(np.int8)
            out[lo : lo + self.batch_size] = np.where(known, chunk, best)
        return out.reshape(g.shape)


# ------------------------------------------------------------------------------ runner
def _grids(ds: Any, representation: str) -> np.ndarray:
    if not hasattr(ds, representation):
        raise TypeError(f"dataset has no .{representation} grids")
    return np.asarray(getattr(ds, representation))


def run_completion_baselines(
    train_ds: Any,
    test_ds: Any,
    masks: np.ndarray,
    seed: int = 0,
    quick: bool = False,
    cartesian_masks: np.ndarray | None = None,
    methods: Sequence[str] | None = None,
    registry: Any = None,
    max_test: int | None = None,
    include_slow: bool = False,
    method_options: dict[str, dict[str, Any]] | None = None,
) -> list[dict[str, Any]]:
    """Run every registered completion baseline and score it on ``test_ds``.

    - Polar baselines get ``test_ds.polar`` masked with ``masks`` (``(N_test, 21, 56)``
      bool, the same masks DGSM sees; make them with :func:`make_view_masks`).
    - Cartesian baselines (the DCGAN plugin; mode and KNN too, for a like-for-like
      comparison) get ``test_ds.cartesian`` masked with ``cartesian_masks``
      (default :func:`make_edge_square_masks` with ``seed``).

    ``methods`` restricts to these registered names (default: all registered, i.e.
    the built-ins plus installed plugins, without those flagged ``slow=True`` unless
    ``include_slow``; naming a slow method in ``methods`` runs it). ``max_test``
    (default: all, 200 when ``quick``) limits the test samples of slow methods.
    ``method_options`` maps a method name to extra keywords for its factory (e.g.
    ``{"dcgan": {"width": 16, "epochs": 15}}``).
    ``quick`` is also passed to each factory that accepts it. ``registry``: a
    :class:`spnkit.plugins.Registry` to take the baselines from (default: installed plugins).

    Each row: ``method`` (``"<name> (<representation>)"``), ``name``, ``representation``,
    ``mask`` (``"view 90deg"`` or ``"edge square 25%"``), ``accuracy`` (fraction of
    masked cells correct), ``seconds_per_completion`` (completion time / samples),
    ``fit_seconds``, ``n_test``, ``params``, ``note``.
    """
    from .registry import completion_baselines

    masks = np.asarray(masks, dtype=bool)
    polar = _grids(test_ds, "polar")
    if masks.shape != polar.shape:
        raise ValueError(f"masks {masks.shape} must match test_ds.polar {polar.shape}")
    table = completion_baselines(registry)
    if methods is None:
        names = [n for n, e in table.items() if include_slow or not e.slow]
    else:
        names = list(methods)
    missing = [n for n in names if n not in table]
    if missing:
        raise ValueError(f"unknown completion baselines {missing}; registered: {sorted(table)}")
    rows: list[dict[str, Any]] = []
    for name in names:
        entry = table[name]
        for rep in entry.representations:
            if not hasattr(test_ds, rep) or not hasattr(train_ds, rep):
                continue
            truth = _grids(test_ds, rep)
            if rep == "polar":
                m, mask_name = masks, "view 90deg"
            else:
                m = cartesian_masks
                if m is None:
                    m = make_edge_square_masks(len(truth), seed, size=truth.shape[-1])
                m = np.asarray(m, dtype=bool)
                mask_name = "edge square 25%"
            if entry.slow:
                limit = max_test if max_test is not None else (200 if quick else None)
                if limit is not None and len(truth) > limit:
                    keep = np.sort(np.random.default_rng(seed).choice(len(truth), limit, False))
                    truth, m = truth[keep], m[keep]
            extra = dict((method_options or {}).get(name, {}))
            model = entry.create(seed=seed, quick=quick, **extra)
            t0 = time.perf_counter()
            model.fit(_grids(train_ds, rep))
            fit_s = time.perf_counter() - t0
            masked = apply_mask(truth, m)
            t0 = time.perf_counter()
            filled = np.asarray(model.complete(masked))
            seconds = time.perf_counter() - t0
            check_completion(masked, filled)
            rows.append(
                {
                    "method": f"{entry.name} ({rep})",
                    "name": entry.name,
                    "representation": rep,
                    "mask": mask_name,
                    "accuracy": completion_accuracy(filled, truth, m),
                    "seconds_per_completion": seconds / max(len(truth), 1),
                    "fit_seconds": fit_s,
                    "n_test": len(truth),
                    "params": dict(getattr(model, "params_", {}) or {}),
                    "note": f"{entry.description} [{mask_name} mask]",
                }
            )
    return rows
