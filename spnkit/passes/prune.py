"""Prune small sum weights, drop unreachable nodes, collapse, renormalise.

:func:`prune` removes every sum edge whose weight is below ``threshold`` (absolute,
or relative to the largest weight of that sum with ``relative=True``), never the
largest edge of a sum, renormalises the remaining weights, drops the nodes that
are no longer reachable from the root and (by default) collapses the result with
:func:`spnkit.passes.collapse`. Removing sum edges keeps completeness and
decomposability, so the result is valid; it is checked with :func:`spnkit.validate`.
A threshold of 0 removes nothing and changes no probability.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..structure.nodes import Node, Sum, topological_order
from .simplify import CollapseReport, collapse

__all__ = ["PruneReport", "prune", "prune_edges"]


def _kind_counts(root: Node) -> dict[str, int]:
    nodes = topological_order(root)
    c = Counter(n.kind for n in nodes)
    c["edges"] = sum(len(n.children) for n in nodes)
    c["nodes"] = len(nodes)
    return dict(c)


@dataclass
class PruneReport:
    """What :func:`prune` removed (``before``/``after`` hold counts by node kind)."""

    threshold: float
    relative: bool
    edges_removed: int
    sums_changed: int
    before: dict[str, int]
    after: dict[str, int]
    collapse: CollapseReport | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def nodes_removed(self) -> int:
        return self.before.get("nodes", 0) - self.after.get("nodes", 0)

    def removed_by_kind(self) -> dict[str, int]:
        """Nodes removed per kind (sum, product, indicator, ...)."""
        kinds = (set(self.before) | set(self.after)) - {"edges", "nodes"}
        return {k: self.before.get(k, 0) - self.after.get(k, 0) for k in sorted(kinds)}

    def __str__(self) -> str:
        mode = "relative" if self.relative else "absolute"
        by_kind = ", ".join(f"{k} {v}" for k, v in self.removed_by_kind().items() if v)
        text = (f"pruned sum edges with weight < {self.threshold:g} ({mode}): "
                f"{self.edges_removed} edges removed from {self.sums_changed} sums; "
                f"{self.nodes_removed} nodes removed ({by_kind or 'none'}); "
                f"{self.before.get('nodes', 0)} -> {self.after.get('nodes', 0)} nodes")
        if self.collapse is not None and self.collapse.total:
            c = self.collapse
            text += (f"; collapsed {c.single_child_sums} single-child sums, "
                     f"{c.single_child_products} single-child products, merged "
                     f"{c.merged_sums} sum and {c.merged_products} product chains")
        return text


def prune_edges(root: Node, threshold: float, relative: bool = False
                ) -> tuple[Node, int, int]:
    """Only the edge removal step: ``(new_root, edges_removed, sums_changed)``."""
    t = float(threshold)
    if not np.isfinite(t) or t < 0:
        raise ValueError(f"threshold: expected a finite number >= 0, got {threshold!r}")
    if relative and t > 1:
        raise ValueError(f"threshold: a relative threshold must be in [0, 1], got {threshold!r}")
    new: dict[int, Node] = {}
    removed = changed = 0
    for node in topological_order(root):
        ch = node.children
        if not ch:
            new[id(node)] = node
            continue
        kids = [new[id(c)] for c in ch]
        same = all(a is b for a, b in zip(kids, ch))
        if isinstance(node, Sum):
            w = np.asarray(node.weights, dtype=np.float64)
            cut = t * w.max() if relative else t
            keep = w >= cut
            keep[int(np.argmax(w))] = True
            n_drop = int((~keep).sum())
            if n_drop == 0 and same:
                new[id(node)] = node
                continue
            if n_drop:
                removed += n_drop
                changed += 1
            kw = w[keep]
            new[id(node)] = Sum([k for k, m in zip(kids, keep) if m], kw, name=node.name,
                                normalize=True)
        else:
            new[id(node)] = node if same else type(node)(kids, name=node.name)
    return new[id(root)], removed, changed


def prune(root: Node, threshold: float = 0.0, *, relative: bool = False,
          collapse_chains: bool = True, check: bool = True) -> tuple[Node, PruneReport]:
    """Prune sum edges below ``threshold``; returns ``(new_root, report)``.

    ``relative=True`` compares each weight with the largest weight of its sum.
    ``collapse_chains`` runs :func:`collapse` afterwards; ``check`` validates the result.
    """
    before = _kind_counts(root)
    out, removed, changed = prune_edges(root, threshold, relative)
    creport = None
    if collapse_chains:
        out, creport = collapse(out)
    if check:
        from ..structure import validate

        validate(out)
    return out, PruneReport(float(threshold), relative, removed, changed, before,
                            _kind_counts(out), creport)
