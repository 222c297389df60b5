"""Build a DGSM-size SPN with plain IR calls (independent of the config DSL).

1176 three-state variables on a 21 x 56 polar grid (var = ring * 56 + angle); 8
views of 7 consecutive angle bins x 21 rings (147 variables). Per view: recursive
random balanced binary split with 4 sums per part (a single variable's 4 sums sit
over its 3 indicators), products over every combination of the two halves' sums,
14 sums at the top of the view. Per class, over the 8 views (each view = its 14
top sums): 4 random decompositions into 4 parts of 2 views, 5 sums per part, each
part's sums over the 14 x 14 products of its two views, one class sum over the
4 * 5**4 products of the parts' sums; the root sums over 4 classes.

Expected counts: 3,528 indicators, 9,781 sums, 41,232 products, 162,868 weights.
"""

from __future__ import annotations

import itertools

import numpy as np

import spnkit as sk

RINGS, ANGLES, STATES = 21, 56, 3
VIEWS, VIEW_ANGLES = 8, 7


def _sum(rng: np.random.Generator, kids, name=None):
    w = rng.uniform(0.05, 1.0, len(kids))
    return sk.Sum(kids, w / w.sum(), name=name)


def _view(rng, vars_, indicators, mixtures=4, top=None):
    if len(vars_) == 1:
        return [_sum(rng, indicators[vars_[0]]) for _ in range(mixtures if top is None else top)]
    perm = list(rng.permutation(vars_))
    half = len(perm) // 2
    left = _view(rng, sorted(perm[:half]), indicators, mixtures)
    right = _view(rng, sorted(perm[half:]), indicators, mixtures)
    prods = [sk.Product([a, b]) for a in left for b in right]
    return [_sum(rng, prods) for _ in range(mixtures if top is None else top)]


def build_dgsm_net(seed: int = 0, classes: int = 4, decompositions: int = 4, parts: int = 4,
                   mixtures: int = 5, view_top: int = 14) -> sk.Node:
    """The benchmark network (deterministic for a given seed)."""
    rng = np.random.default_rng(seed)
    indicators = {
        v: [sk.Indicator(v, s, STATES) for s in range(STATES)] for v in range(RINGS * ANGLES)
    }
    views = []
    for k in range(VIEWS):
        vs = [r * ANGLES + a for r in range(RINGS)
              for a in range(k * VIEW_ANGLES, (k + 1) * VIEW_ANGLES)]
        views.append(_view(rng, vs, indicators, 4, view_top))
    class_roots = []
    for c in range(classes):
        prods = []
        for _ in range(decompositions):
            perm = rng.permutation(VIEWS)
            groups = np.array_split(perm, parts)
            part_sums = []
            for g in groups:
                combos = [sk.Product([views[i][j] for i, j in zip(g, js)])
                          for js in itertools.product(*[range(view_top)] * len(g))]
                part_sums.append([_sum(rng, combos) for _ in range(mixtures)])
            prods.extend(sk.Product(list(ps)) for ps in itertools.product(*part_sums))
        class_roots.append(_sum(rng, prods, name=f"class{c}"))
    return sk.Sum(class_roots, np.full(classes, 1.0 / classes), name="root")


def random_grids(n: int, seed: int = 1, missing: float = 0.0) -> np.ndarray:
    """Random 3-state grids (n, 1176); a fraction ``missing`` of cells set to -1."""
    rng = np.random.default_rng(seed)
    X = rng.integers(0, STATES, (n, RINGS * ANGLES)).astype(np.int64)
    if missing:
        X[rng.random(X.shape) < missing] = -1
    return X
