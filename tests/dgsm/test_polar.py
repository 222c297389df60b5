"""The polar region-graph generator: valid, normalised, neighbours meet low, clear errors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import spnkit
from spnkit.dsl import build
from spnkit.structure.nodes import topological_order
from spnkit_dgsm.generators.polar import adjacent_meeting_sizes


def grid_config(rings: int, angles: int, states: int = 2, views: int | None = None,
                **polar) -> dict:
    gen = {"kind": "polar", "rings": rings, "angles": angles, **polar}
    if views is None:
        blocks = [{"name": "grid", "over": "cells", "generator": gen}]
    else:
        gen["top_sums"] = 2
        blocks = [{"name": "views", "over": "cells", "generator": gen,
                   "partition": {"kind": "polar_views", "rings": rings, "angles": angles,
                                 "views": views}},
                  {"name": "top", "over": "views",
                   "generator": {"kind": "dense", "input_dist": "raw", "mixtures": 2}}]
    return {"variables": {"cells": {"count": rings * angles, "states": states}},
            "blocks": blocks}


def all_states(n_vars: int, states: int) -> np.ndarray:
    return np.array(list(itertools.product(range(states), repeat=n_vars)), dtype=np.float64)


@pytest.mark.parametrize("views", [None, 2])
def test_polar_network_is_valid_and_normalised(views):
    built = build(grid_config(2, 4, views=views, leaf_angles=1, sums=2), seed=3)
    spnkit.validate(built.root)
    net = spnkit.compile(built.root)
    ll = net.log_likelihood(all_states(8, 2), method="log")  # float64 pass
    assert np.exp(ll).sum() == pytest.approx(1.0, abs=1e-12)
    assert np.ptp(ll) > 1e-3  # random weights: not a uniform distribution


def smallest_shared_sum(root, u: int, v: int) -> int | None:
    """Brute force: the smallest scope of a sum node over both variables."""
    sizes = [len(n.scope) for n in topological_order(root)
             if n.kind == "sum" and u in n.scope and v in n.scope]
    return min(sizes) if sizes else None


def neighbour_pairs(rings: int, angles: int, wrap: bool):
    for r, a in itertools.product(range(rings), range(angles)):
        if a + 1 < angles or wrap:
            yield r * angles + a, r * angles + (a + 1) % angles
        if r + 1 < rings:
            yield r * angles + a, (r + 1) * angles + a


def test_adjacent_cells_share_a_sum_at_the_leaf_patch_level():
    rings, angles = 3, 8
    # leaf patches of 1 ring x 2 bins: every neighbour pair meets in a sum over <= 2 cells
    built = build(grid_config(rings, angles, leaf_rings=1, leaf_angles=2, sums=1, cuts=2),
                  seed=0)
    for u, v in neighbour_pairs(rings, angles, wrap=True):
        assert smallest_shared_sum(built.root, u, v) == 2, (u, v)
    assert adjacent_meeting_sizes(built.root, rings, angles) == {
        p: 2 for p in neighbour_pairs(rings, angles, wrap=True)}
    # one cut point per axis breaks the promise for the pairs on the middle lines
    coarse = build(grid_config(rings, angles, leaf_rings=1, leaf_angles=2, sums=1, cuts=1),
                   seed=0)
    worst = max(smallest_shared_sum(coarse.root, u, v)
                for u, v in neighbour_pairs(rings, angles, wrap=True))
    assert worst > 2


def test_views_keep_neighbours_together_within_each_view():
    rings, angles = 3, 8
    built = build(grid_config(rings, angles, views=2, leaf_rings=1, leaf_angles=2, sums=1),
                  seed=0)
    sizes = adjacent_meeting_sizes(built.root, rings, angles)
    for (u, v), size in sizes.items():
        same_view = (u % angles) // 4 == (v % angles) // 4
        assert (size == 2) == same_view, (u, v, size)


def test_polar_rejects_inputs_that_are_not_a_rectangle():
    cfg = grid_config(2, 4)
    cfg["blocks"][0]["partition"] = {"kind": "index_lists", "groups": [[0, 2, 4, 6], [1, 3, 5, 7]]}
    cfg["blocks"].append({"name": "top", "over": "grid", "generator": {"kind": "dense"}})
    with pytest.raises(spnkit.ConfigError, match=r"blocks\[0\]\.generator: polar: .*contiguous"):
        build(cfg, seed=0)


def test_shipped_polar_configs_load_and_unknown_names_are_named():
    from spnkit.dsl import load_config
    from spnkit_dgsm.plugin import dgsm_config_path

    kinds = {name: [b.generator.kind for b in load_config(dgsm_config_path(name)).blocks]
             for name in ("dgsm_polar", "dgsm_polar_grid")}
    assert kinds == {"dgsm_polar": ["polar", "dense"], "dgsm_polar_grid": ["polar"]}
    with pytest.raises(ValueError, match="no shipped config 'nope'; expected one of .*dgsm_polar"):
        dgsm_config_path("nope")
