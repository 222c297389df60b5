"""Shared pieces of the structure generators: input groups, weights, random splits."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from ..options import Choice
from ..structure.nodes import Node, Sum

__all__ = ["WEIGHTS_OPTION", "InputGroup", "count_partitions", "distinct_partitions", "make_sum", "random_partition"]

WEIGHTS_OPTION = Choice(
    ("random", "uniform"),
    default="random",
    doc='initial sum weights: "random" (uniform(0,1) draws, normalised) or "uniform" (1/n)',
)


class InputGroup(tuple):
    """The nodes that stand for one input of a generator, all over the same scope.

    For a variable: its leaves (e.g. one indicator per state). For a part of
    another block: that part's output nodes. ``var`` is the variable index when the
    group represents a single variable, else ``None``.
    """

    var: int | None

    def __new__(cls, nodes: Iterable[Node], var: int | None = None) -> InputGroup:  # noqa: PYI034
        self = super().__new__(cls, tuple(nodes))
        if not self:
            raise ValueError("an input group needs at least one node")
        mask = self[0].scope_mask
        for n in self:
            if n.scope_mask != mask:
                raise ValueError("all nodes of an input group must have the same scope")
        self.var = var
        return self

    @property
    def scope_mask(self) -> int:
        return self[0].scope_mask


def make_sum(children: Sequence[Node], rng: np.random.Generator, mode: str,
             name: str | None = None) -> Sum:
    """A sum over ``children`` with weights drawn as ``mode`` ("random" or "uniform")."""
    n = len(children)
    if mode == "uniform" or n == 1:
        return Sum(children, name=name)
    w = rng.uniform(0.0, 1.0, n) + 1e-12
    return Sum(children, w / w.sum(), name=name)


def random_partition(items: Sequence[Any], k: int, rng: np.random.Generator,
                     balanced: bool = True) -> tuple[tuple[Any, ...], ...]:
    """Split ``items`` into ``k`` non-empty parts at random (sizes differ by <= 1 if balanced).

    Parts are returned sorted (canonical form), so equal partitions compare equal.
    """
    n = len(items)
    perm = rng.permutation(n)
    if balanced:
        chunks = np.array_split(perm, k)
    else:
        cuts = np.sort(rng.choice(np.arange(1, n), size=k - 1, replace=False))
        chunks = np.split(perm, cuts)
    parts = [tuple(items[i] for i in sorted(c.tolist())) for c in chunks]
    parts.sort()
    return tuple(parts)


def count_partitions(n: int, k: int, balanced: bool = True, cap: int | None = None) -> int:
    """Distinct partitions of ``n`` labelled items into ``k`` non-empty parts (balanced:
    sizes from ``np.array_split``; else a Stirling number of the second kind).

    With ``cap``, any value >= ``cap`` may be returned as ``cap`` (cheap for large n).
    """
    if k <= 1 or k >= n:
        return 1
    if balanced:
        sizes = [len(c) for c in np.array_split(np.arange(n), k)]
        total = math.factorial(n)
        for z in sizes:
            total //= math.factorial(z)
        for z in set(sizes):
            total //= math.factorial(sizes.count(z))
        return total if cap is None else min(total, cap)
    row = [1] + [0] * k  # Stirling numbers S(m, j), j = 0..k, for growing m
    for m in range(1, n + 1):
        for j in range(min(m, k), 0, -1):
            row[j] = j * row[j] + row[j - 1]
        row[0] = 0
        if cap is not None and row[k] >= cap:
            return cap
    return row[k] if cap is None else min(row[k], cap)


def distinct_partitions(items: Sequence[Any], k: int, count: int, rng: np.random.Generator,
                        balanced: bool = True) -> list[tuple[tuple[Any, ...], ...]]:
    """Up to ``count`` distinct random partitions of ``items`` into ``k`` parts.

    Fewer are returned only when the set has fewer distinct partitions (e.g. two
    items into two parts has exactly one); up to ``50 * count`` draws are tried.
    """
    n = len(items)
    if k <= 1 or k >= n:
        return [random_partition(items, min(k, n), rng, balanced)] if n else []
    count = min(count, count_partitions(n, k, balanced, cap=count))
    out: list[tuple[tuple[Any, ...], ...]] = []
    seen: set[tuple[tuple[Any, ...], ...]] = set()
    for _ in range(50 * count):
        p = random_partition(items, k, rng, balanced)
        if p not in seen:
            seen.add(p)
            out.append(p)
            if len(out) == count:
                break
    return out


class BuildContext:
    """Extra information for generators that ask for it (a ``context`` parameter).

    ``registry`` (the plugin registry), ``path`` (the config key path of the
    generator table, for error messages), ``variables`` (variable name -> index) and
    ``states`` (variable index -> declared number of states, ``None`` if real-valued).
    """

    def __init__(self, registry: Any, path: str, variables: dict[str, int],
                 states: dict[int, int | None] | None = None) -> None:
        self.registry = registry
        self.path = path
        self.variables = variables
        self.states = states or {}
