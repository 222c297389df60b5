"""Fixtures for DGSM tests: a toy labelled grid set and a small trained model."""

from __future__ import annotations

import numpy as np
import pytest

from spnkit_dgsm import DGSM

CLASSES = ("corridor", "doorway", "small_office", "large_office")
#: a smaller structure for tests that only need a network, not a good model
SMALL = {"views": 4, "view_mixtures": 2, "view_top_sums": 3, "class_decompositions": 1,
             "class_subsets": 2, "class_mixtures": 2}


def toy_grid(kind: str, rng: np.random.Generator, noise: float = 0.03) -> np.ndarray:
    """A (21, 56) grid with an obvious class signature plus cell noise."""
    g = np.zeros((21, 56), dtype=np.int64)  # unknown
    if kind == "corridor":  # free along the axis (bins around 0 and 180 deg), walls at the sides
        g[:, :] = 0
        g[:10, :] = 1
        g[10, :] = 2
        g[:, 0:6] = 1
        g[:, 25:31] = 1
    elif kind == "doorway":
        g[:4, :] = 1
        g[4, :] = 2
        g[:, 10:18] = 1
        g[:, 38:46] = 1
    elif kind == "small_office":
        r = int(rng.integers(7, 9))
        g[:r, :] = 1
        g[r, :] = 2
    elif kind == "large_office":
        r = int(rng.integers(13, 15))
        g[:r, :] = 1
        g[r, :] = 2
    elif kind == "novel":  # cluttered: occupied blobs everywhere
        g[:, :] = rng.integers(0, 3, size=(21, 56))
    else:
        raise ValueError(kind)
    flip = rng.random(g.shape) < noise
    g[flip] = rng.integers(0, 3, size=int(flip.sum()))
    return g


def toy_set(n_per_class: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    grids, labels = [], []
    for c in CLASSES:
        for _ in range(n_per_class):
            grids.append(toy_grid(c, rng))
            labels.append(c)
    return np.stack(grids), np.array(labels)


@pytest.fixture(scope="session")
def toy_data():
    return toy_set(20, seed=1), toy_set(8, seed=2)


@pytest.fixture(scope="session")
def small_model(toy_data):
    (X, y), _ = toy_data
    # the paper's structure (packaged config); a few hard-EM iterations suffice here
    # shared views keep the tests fast; the per-class default is tested separately
    return DGSM(architecture="dense", max_iter=6, tol=1e-3, shared_views=True, refine_iter=2,
                seed=3).fit(X, y)


@pytest.fixture(scope="session")
def mixture_model(toy_data):
    """The default architecture (bagged mixtures), small: 2 members of 2 components."""
    (X, y), _ = toy_data
    return DGSM(members=2, components=2, seed=3).fit(X, y)
