"""Naive-Bayes mixture: ``components`` fully factorised products under ``top_sums`` sums.

Each component is the product over all inputs of a univariate distribution (a sum
with its own weights over the input's nodes, or the node itself when the input has
one node): a mixture of independent categoricals for indicator variables.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..options import Int
from ..structure.nodes import Node, Product
from .common import WEIGHTS_OPTION, InputGroup, make_sum

__all__ = ["NAIVE_BAYES_OPTIONS", "generate_naive_bayes"]

NAIVE_BAYES_OPTIONS = {
    "components": Int(default=2, min=1, doc="mixture components"),
    "top_sums": Int(default=1, min=1, doc="sums over the components (outputs)"),
    "weights": WEIGHTS_OPTION,
}


def generate_naive_bayes(inputs: Sequence[InputGroup], options: dict[str, Any],
                         rng: np.random.Generator) -> tuple[Node, ...]:
    """Build a naive-Bayes mixture over ``inputs``; returns the ``top_sums`` sums."""
    k = options.get("components", 2)
    top = options.get("top_sums", 1)
    wmode = options.get("weights", "random")
    if not inputs:
        raise ValueError("the naive_bayes generator needs at least one input")
    comps: list[Node] = []
    for _ in range(k):
        factors = [g[0] if len(g) == 1 else make_sum(tuple(g), rng, wmode) for g in inputs]
        comps.append(factors[0] if len(factors) == 1 else Product(factors))
    return tuple(make_sum(comps, rng, wmode) for _ in range(top))


def naive_bayes_size(input_sizes: Sequence[int], options: dict[str, Any]) -> dict[str, int]:
    """Nodes, edges and sum weights :func:`generate_naive_bayes` makes (exact, no building)."""
    k = options.get("components", 2)
    top = options.get("top_sums", 1)
    n = len(input_sizes)
    wide = [z for z in input_sizes if z > 1]
    sums = k * len(wide)
    sum_edges = k * sum(wide)
    prods = k if n > 1 else 0
    return {"nodes": sums + prods + top, "edges": sum_edges + prods * n + top * k,
            "weights": sum_edges + top * k}


generate_naive_bayes.estimate_size = naive_bayes_size  # type: ignore[attr-defined]
