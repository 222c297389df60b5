"""Dense random SPN generator with LibSPN ``DenseSPNGenerator`` semantics.

Over a set of inputs (variables, or parts of another block): make ``mixtures``
sums over it; for each of ``decompositions`` random partitions of the set into
``subsets`` parts (balanced: sizes differ by at most one), build the same
recursively for each part, add one product for every combination of one node per
part, and connect all products of all decompositions of the set to each of its
sums. A part with a single input is represented by ``input_mixtures`` sums over
that input's nodes (``input_dist = "mixture"``, shared by every parent) or by the
input's nodes themselves (``"raw"``). The top set gets ``top_sums`` sums; they are
the block's outputs.

Differences from LibSPN, on purpose: decompositions of one set are drawn until
``decompositions`` *distinct* ones are found (LibSPN may silently keep
duplicates), so the node counts of a structure do not depend on the seed.
The construction is iterative (no recursion limit) and works on scope bitmasks.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..options import Bool, Choice, Int
from ..structure.nodes import Node, Product
from .common import WEIGHTS_OPTION, InputGroup, count_partitions, distinct_partitions, make_sum

__all__ = ["DENSE_OPTIONS", "dense_size", "generate_dense"]

DENSE_OPTIONS = {
    "decompositions": Int(default=1, min=1, doc="random decompositions of each set"),
    "subsets": Int(default=2, min=2, doc="parts per decomposition"),
    "mixtures": Int(default=4, min=1, doc="sums per intermediate set"),
    "top_sums": Int(default=1, min=1, doc="sums at the top (the block's outputs)"),
    "input_dist": Choice(("mixture", "raw"), default="mixture",
                         doc='single inputs as "mixture" sums over their nodes, or "raw"'),
    "input_mixtures": Int(default=None, min=1,
                          doc='sums per single input when input_dist = "mixture" '
                              '(default: mixtures)'),
    "balanced": Bool(default=True, doc="balanced splits (else random part sizes)"),
    "weights": WEIGHTS_OPTION,
}


def generate_dense(inputs: Sequence[InputGroup], options: dict[str, Any],
                   rng: np.random.Generator) -> tuple[Node, ...]:
    """Build a dense SPN over ``inputs``; returns the ``top_sums`` output sums."""
    n_decomp = options.get("decompositions", 1)
    n_sub = options.get("subsets", 2)
    n_mix = options.get("mixtures", 4)
    top = options.get("top_sums", 1)
    input_dist = options.get("input_dist", "mixture")
    n_in_mix = options.get("input_mixtures") or n_mix
    balanced = options.get("balanced", True)
    wmode = options.get("weights", "random")
    if not inputs:
        raise ValueError("the dense generator needs at least one input")

    # Phase 1 (top-down): the tree of sets and their decompositions.
    sets: list[tuple[int, ...]] = [tuple(range(len(inputs)))]
    decomps: list[list[tuple[tuple[int, ...], ...]]] = []
    children_ids: list[list[list[int | None]]] = []
    i = 0
    while i < len(sets):
        s = sets[i]
        ds = distinct_partitions(s, min(n_sub, len(s)), n_decomp, rng, balanced) \
            if len(s) > 1 else []
        decomps.append(ds)
        ids: list[list[int | None]] = []
        for d in ds:
            row: list[int | None] = []
            for part in d:
                if len(part) == 1:
                    row.append(None)
                else:
                    row.append(len(sets))
                    sets.append(part)
            ids.append(row)
        children_ids.append(ids)
        i += 1

    # Phase 2 (bottom-up): nodes.
    single: dict[int, tuple[Node, ...]] = {}

    def single_nodes(k: int) -> tuple[Node, ...]:
        got = single.get(k)
        if got is None:
            group = tuple(inputs[k])
            if input_dist == "raw":
                got = group
            else:
                got = tuple(make_sum(group, rng, wmode) for _ in range(n_in_mix))
            single[k] = got
        return got

    built: list[tuple[Node, ...] | None] = [None] * len(sets)
    for sid in range(len(sets) - 1, -1, -1):
        n_out = top if sid == 0 else n_mix
        if len(sets[sid]) == 1:  # only possible for the top set
            base = single_nodes(sets[sid][0])
            built[sid] = tuple(make_sum(base, rng, wmode) for _ in range(n_out))
            continue
        products: list[Node] = []
        for d, row in zip(decomps[sid], children_ids[sid]):
            parts = [single_nodes(p[0]) if cid is None else built[cid]
                     for p, cid in zip(d, row)]
            products.extend(Product(combo) for combo in itertools.product(*parts))
        built[sid] = tuple(make_sum(products, rng, wmode) for _ in range(n_out))
    return built[0]  # type: ignore[return-value]


def dense_size(input_sizes: Sequence[int], options: dict[str, Any]) -> dict[str, int]:
    """Nodes, edges and sum weights :func:`generate_dense` makes over inputs of these sizes.

    Computed on set sizes (memoised), without building: exact for balanced splits
    whose sets have at least ``decompositions`` distinct partitions, an upper bound
    otherwise (fewer distinct decompositions exist). Unbalanced splits are counted
    as balanced (an estimate). Used by the DSL to refuse oversized networks.
    """
    n_decomp = options.get("decompositions", 1)
    n_sub = options.get("subsets", 2)
    n_mix = options.get("mixtures", 4)
    top = options.get("top_sums", 1)
    raw = options.get("input_dist", "mixture") == "raw"
    n_in_mix = options.get("input_mixtures") or n_mix
    n = len(input_sizes)
    if n == 0:
        return {"nodes": 0, "edges": 0, "weights": 0}
    widest = max(input_sizes)
    single_out = widest if raw else n_in_mix
    # every input becomes a single part once (shared), as mixtures over its nodes
    nodes = 0 if raw else n * n_in_mix
    edges = 0 if raw else n_in_mix * sum(input_sizes)
    weights = edges
    if n == 1:
        return {"nodes": nodes + top, "edges": edges + top * single_out,
                "weights": weights + top * single_out}
    memo: dict[tuple[int, int], tuple[int, int]] = {}

    def subtree(s: int, n_out: int) -> tuple[int, int]:
        """(nodes, edges) of a set of size s > 1 with n_out sums, its products and subsets."""
        key = (s, n_out)
        if key in memo:
            return memo[key]
        k = min(n_sub, s)
        sizes = [len(c) for c in np.array_split(np.arange(s), k)]
        d = 1 if k >= s else min(n_decomp, count_partitions(s, k))
        prods = 1
        sub_nodes = sub_edges = 0
        for z in sizes:
            prods *= n_mix if z > 1 else single_out
            if z > 1:
                a, b = subtree(z, n_mix)
                sub_nodes += a
                sub_edges += b
        out = (n_out + d * (prods + sub_nodes), n_out * d * prods + d * (prods * k + sub_edges))
        memo[key] = out
        return out

    t_nodes, t_edges = subtree(n, top)
    # sum edges: every edge out of a sum node; products have prods * k edges each level
    return {"nodes": nodes + t_nodes, "edges": edges + t_edges,
            "weights": weights + _sum_edges(n, top, n_sub, n_decomp, n_mix, single_out)}


def _sum_edges(s: int, n_out: int, n_sub: int, n_decomp: int, n_mix: int,
               single_out: int) -> int:
    k = min(n_sub, s)
    sizes = [len(c) for c in np.array_split(np.arange(s), k)]
    d = 1 if k >= s else min(n_decomp, count_partitions(s, k))
    prods = 1
    for z in sizes:
        prods *= n_mix if z > 1 else single_out
    below = sum(_sum_edges(z, n_mix, n_sub, n_decomp, n_mix, single_out) for z in sizes if z > 1)
    return n_out * d * prods + d * below


generate_dense.estimate_size = dense_size  # type: ignore[attr-defined]
