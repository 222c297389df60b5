"""Collapse redundant structure without changing the distribution.

- a sum or product with a single child is replaced by that child;
- a sum child of a sum is merged into its parent (weights multiplied), a product
  child of a product is flattened into its parent; by default only when the child
  has no other parent (so shared sub-networks are not copied);
- a child reached twice by the same sum after merging gets one edge with the
  summed weight.

Every rewrite is exact: the network polynomial, hence every probability, is unchanged.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from ..structure.nodes import Node, Product, Sum, topological_order

__all__ = ["CollapseReport", "collapse", "parent_counts"]


@dataclass
class CollapseReport:
    """What :func:`collapse` did."""

    single_child_sums: int = 0
    single_child_products: int = 0
    merged_sums: int = 0
    merged_products: int = 0
    duplicate_edges_merged: int = 0

    @property
    def total(self) -> int:
        return (self.single_child_sums + self.single_child_products + self.merged_sums
                + self.merged_products + self.duplicate_edges_merged)


def parent_counts(root: Node) -> Counter:
    """Number of parents (edges in) of every reachable node, keyed by ``id``."""
    counts: Counter = Counter()
    for n in topological_order(root):
        for c in n.children:
            counts[id(c)] += 1
    return counts


def collapse(root: Node, *, merge_shared: bool = False) -> tuple[Node, CollapseReport]:
    """Collapse single-child nodes and same-kind chains; returns ``(new_root, report)``.

    ``merge_shared=True`` also merges chains whose child has several parents (the
    child's children are then referenced from each parent; the size may grow).
    """
    report = CollapseReport()
    parents = parent_counts(root)
    new: dict[int, Node] = {}
    for node in topological_order(root):
        if not node.children:
            new[id(node)] = node
            continue
        kids = [new[id(c)] for c in node.children]
        mergeable = [merge_shared or parents[id(c)] == 1 for c in node.children]
        if isinstance(node, Product):
            flat: list[Node] = []
            for k, ok in zip(kids, mergeable):
                if ok and isinstance(k, Product):
                    flat.extend(k.children)
                    report.merged_products += 1
                else:
                    flat.append(k)
            if len(flat) == 1:
                report.single_child_products += 1
                new[id(node)] = flat[0]
            elif len(flat) == len(node.children) and all(
                    a is b for a, b in zip(flat, node.children)):
                new[id(node)] = node
            else:
                new[id(node)] = Product(flat, name=node.name)
            continue
        if not isinstance(node, Sum):  # an unknown inner node type: keep it
            new[id(node)] = node
            continue
        w = np.asarray(node.weights, dtype=np.float64)
        w = w / w.sum() if w.sum() > 0 else w
        children: list[Node] = []
        weights: list[float] = []
        for k, ok, wi in zip(kids, mergeable, w):
            if ok and isinstance(k, Sum):
                cw = np.asarray(k.weights, dtype=np.float64)
                cw = cw / cw.sum() if cw.sum() > 0 else cw
                children.extend(k.children)
                weights.extend((wi * cw).tolist())
                report.merged_sums += 1
            else:
                children.append(k)
                weights.append(float(wi))
        index: dict[int, int] = {}
        uniq: list[Node] = []
        uw: list[float] = []
        for c, wi in zip(children, weights):
            j = index.get(id(c))
            if j is None:
                index[id(c)] = len(uniq)
                uniq.append(c)
                uw.append(wi)
            else:
                uw[j] += wi
                report.duplicate_edges_merged += 1
        if len(uniq) == 1:
            report.single_child_sums += 1
            new[id(node)] = uniq[0]
        elif len(uniq) == len(node.children) and all(
                a is b for a, b in zip(uniq, node.children)):
            new[id(node)] = node
        else:
            new[id(node)] = Sum(uniq, uw, name=node.name, normalize=True)
    return new[id(root)], report
