"""RAT-SPN generator (Peharz et al. 2019): random region graph, repetitions, sums per region.

For each of ``repetitions``: split the set of inputs recursively into two random
balanced halves, ``depth`` times (or until a region holds one input). A leaf region
gets ``input_distributions`` factorised distributions, each the product over the
region's inputs of a univariate distribution (a sum over that input's nodes, or the
node itself when an input has a single node). An inner region gets one product for
every pair of its children's nodes and ``sums`` sums over them. The root region
collects the products of all repetitions under ``top_sums`` sums (the outputs).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..options import Int
from ..structure.nodes import Node, Product
from .common import WEIGHTS_OPTION, InputGroup, make_sum, random_partition

__all__ = ["RATSPN_OPTIONS", "generate_ratspn"]

RATSPN_OPTIONS = {
    "depth": Int(default=2, min=1, doc="number of binary splits from the root region"),
    "repetitions": Int(default=2, min=1, doc="independent random region trees"),
    "sums": Int(default=2, min=1, doc="sums per inner region"),
    "input_distributions": Int(default=2, min=1, doc="distributions per leaf region"),
    "top_sums": Int(default=1, min=1, doc="sums at the root region (outputs)"),
    "weights": WEIGHTS_OPTION,
}


def generate_ratspn(inputs: Sequence[InputGroup], options: dict[str, Any],
                    rng: np.random.Generator) -> tuple[Node, ...]:
    """Build a RAT-SPN over ``inputs``; returns the ``top_sums`` root sums."""
    depth = options.get("depth", 2)
    reps = options.get("repetitions", 2)
    n_sums = options.get("sums", 2)
    n_dist = options.get("input_distributions", 2)
    top = options.get("top_sums", 1)
    wmode = options.get("weights", "random")
    if not inputs:
        raise ValueError("the RAT-SPN generator needs at least one input")

    def univariate(k: int) -> Node:
        group = inputs[k]
        return group[0] if len(group) == 1 else make_sum(tuple(group), rng, wmode)

    def leaf_region(region: tuple[int, ...]) -> list[Node]:
        out = []
        for _ in range(n_dist):
            factors = [univariate(k) for k in region]
            out.append(factors[0] if len(factors) == 1 else Product(factors))
        return out

    root_products: list[Node] = []
    root_leaf_nodes: list[Node] = []
    for _ in range(reps):
        # Region tree top-down, then nodes bottom-up (iterative).
        regions: list[tuple[int, ...]] = [tuple(range(len(inputs)))]
        level: list[int] = [0]
        kids: list[tuple[int, int] | None] = []
        i = 0
        while i < len(regions):
            r = regions[i]
            if level[i] < depth and len(r) > 1:
                a, b = random_partition(r, 2, rng)
                kids.append((len(regions), len(regions) + 1))
                regions.extend([a, b])
                level.extend([level[i] + 1, level[i] + 1])
            else:
                kids.append(None)
            i += 1
        nodes: list[list[Node]] = [[] for _ in regions]
        for rid in range(len(regions) - 1, -1, -1):
            k = kids[rid]
            if k is None:
                nodes[rid] = leaf_region(regions[rid])
                if rid == 0:
                    root_leaf_nodes.extend(nodes[rid])
                continue
            prods = [Product([x, y]) for x in nodes[k[0]] for y in nodes[k[1]]]
            if rid == 0:
                root_products.extend(prods)
            else:
                nodes[rid] = [make_sum(prods, rng, wmode) for _ in range(n_sums)]
    children = root_products or root_leaf_nodes
    return tuple(make_sum(children, rng, wmode) for _ in range(top))


def ratspn_size(input_sizes: Sequence[int], options: dict[str, Any]) -> dict[str, int]:
    """An upper bound on the nodes, edges and sum weights :func:`generate_ratspn` makes."""
    depth = options.get("depth", 2)
    reps = options.get("repetitions", 2)
    n_sums = options.get("sums", 2)
    n_dist = options.get("input_distributions", 2)
    top = options.get("top_sums", 1)
    n = len(input_sizes)
    wide = sum(z for z in input_sizes if z > 1)
    n_wide = sum(1 for z in input_sizes if z > 1)
    internal = min((1 << min(depth, 62)) - 1, max(n - 1, 0))
    leaf_regions = internal + 1
    per = max(n_sums, n_dist) ** 2
    nodes = reps * (n_dist * (leaf_regions + n_wide) + internal * (per + n_sums))
    sum_edges = reps * (n_dist * wide + internal * n_sums * per)
    edges = sum_edges + reps * (n_dist * n + internal * 2 * per)
    return {"nodes": nodes + top, "edges": edges + top * reps * per,
            "weights": sum_edges + top * reps * per}


generate_ratspn.estimate_size = ratspn_size  # type: ignore[attr-defined]
