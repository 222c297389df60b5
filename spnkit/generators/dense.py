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

from ..dsl.schema import Bool, Choice, Int
from ..structure.nodes import Node, Product
from .common import WEIGHTS_OPTION, InputGroup, distinct_partitions, make_sum

__all__ = ["DENSE_OPTIONS", "generate_dense"]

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
