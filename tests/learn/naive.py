"""Slow, obvious references for the learning tests, written over the structure IR.

Nothing here uses the compiled network or its kernels: values come from a plain
recursive evaluation of the IR (``leaf_log_density`` per leaf), induced trees are
enumerated explicitly, and expected counts are finite differences of the network
polynomial. Only suitable for tiny networks.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from spnkit.structure.nodes import Leaf, Node, Product, Sum, topological_order
from spnkit.testing import naive_value


def node_values(
    root: Node, x: np.ndarray, upward: str = "sum", weights: dict | None = None
) -> dict[int, float]:
    """Log value of every node at one row ``x`` (``upward`` "sum" or "max").

    Uses :func:`spnkit.testing.naive_value` on every sub-network (a missing leaf
    is 1 for sums and its maximum density for maxes). ``weights`` optionally maps
    sum nodes to replacement (unnormalised) weights.
    """
    out = {}
    with np.errstate(divide="ignore"):
        for node in topological_order(root):
            v = naive_value(node, x, upward, weights=weights)
            out[id(node)] = math.log(v) if v > 0 else -math.inf
    return out


def log_likelihood(root: Node, X: np.ndarray) -> np.ndarray:
    """Reference log-likelihood per row."""
    return np.array([math.log(naive_value(root, x)) for x in np.asarray(X, dtype=float)])


def sum_nodes(root: Node) -> list[Sum]:
    """Sum nodes of the network in topological order (children first)."""
    return [n for n in topological_order(root) if isinstance(n, Sum)]


def _downward(root: Node, x: np.ndarray, upward: str, weighted: bool):
    """(reached node ids, chosen child per reached sum) of the max downward pass."""
    vals = node_values(root, x, upward)
    reached = {id(root)}
    chosen = {}
    for node in reversed(topological_order(root)):
        if id(node) not in reached:
            continue
        if isinstance(node, Product):
            reached.update(id(c) for c in node.children)
        elif isinstance(node, Sum):
            scores = [
                ((math.log(w) if w > 0 else -math.inf) if weighted else 0.0) + vals[id(c)]
                for w, c in zip(node.weights, node.children)
            ]
            best = int(np.argmax(scores))
            chosen[id(node)] = best
            reached.add(id(node.children[best]))
    return reached, chosen


def hard_counts(
    root: Node, X: np.ndarray, upward: str = "sum", weighted: bool = True
) -> dict[int, np.ndarray]:
    """Hard-EM counts: per sum node, how many rows chose each child going down.

    Upward pass with sums or maxes, then from the root: a reached sum node picks
    the child maximising ``w_c * S_c`` (or ``S_c`` when not ``weighted``; first
    index on ties), a reached product reaches all its children.
    """
    counts = {id(s): np.zeros(len(s.children)) for s in sum_nodes(root)}
    for x in np.asarray(X, dtype=float):
        _, chosen = _downward(root, x, upward, weighted)
        for sid, c in chosen.items():
            counts[sid][c] += 1
    return counts


def hard_reached(root: Node, X: np.ndarray, upward: str = "sum", weighted: bool = True):
    """Per row, the set of node ids the max downward pass reaches."""
    return [_downward(root, x, upward, weighted)[0] for x in np.asarray(X, dtype=float)]


def induced_trees(root: Node):
    """Yield every induced tree as ``(reached node ids, chosen edges {sum id: child index})``.

    Enumerates one child choice for every sum node and keeps the distinct trees
    reached from the root.
    """
    sums = sum_nodes(root)
    seen = set()
    for choice in itertools.product(*[range(len(s.children)) for s in sums]):
        pick = {id(s): c for s, c in zip(sums, choice)}
        stack, reached, edges = [root], set(), {}
        while stack:
            node = stack.pop()
            if id(node) in reached:
                continue
            reached.add(id(node))
            if isinstance(node, Sum):
                edges[id(node)] = pick[id(node)]
                stack.append(node.children[pick[id(node)]])
            else:
                stack.extend(node.children)
        key = tuple(sorted(edges.items()))
        if key not in seen:
            seen.add(key)
            yield reached, edges


def best_tree_counts(root: Node, X: np.ndarray) -> dict[int, np.ndarray]:
    """Hard-EM counts for max upward + weighted max downward, by enumerating trees.

    For each row the induced tree with the largest value (product of its chosen
    weights and its leaves) is found by brute force and its edges are counted.
    """
    nodes = {id(n): n for n in topological_order(root)}
    trees = list(induced_trees(root))
    counts = {id(s): np.zeros(len(s.children)) for s in sum_nodes(root)}
    for x in np.asarray(X, dtype=float):
        best, best_edges = -math.inf, None
        for reached, edges in trees:
            v = 0.0
            for nid in reached:
                n = nodes[nid]
                if isinstance(n, Leaf):
                    lv = naive_value(n, x, "max")
                    v += math.log(lv) if lv > 0 else -math.inf
            for sid, c in edges.items():
                w = nodes[sid].weights[c]
                v += math.log(w) if w > 0 else -math.inf
            if v > best:
                best, best_edges = v, edges
        for sid, c in best_edges.items():
            counts[sid][c] += 1
    return counts


def expected_counts_fd(root: Node, X: np.ndarray, eps: float = 1e-5) -> dict[int, np.ndarray]:
    """Soft-EM expected counts by central finite differences.

    The expected count of edge (k, c) summed over rows equals
    ``sum_x d log S(x) / d log w_kc`` with the weights left unnormalised.
    """
    X = np.asarray(X, dtype=float)
    out = {}
    for s in sum_nodes(root):
        grads = np.zeros(len(s.children))
        for c in range(len(s.children)):
            up = np.array(s.weights, dtype=float)
            dn = up.copy()
            up[c] *= math.exp(eps)
            dn[c] *= math.exp(-eps)
            total = 0.0
            for x in X:
                vu = math.log(naive_value(root, x, "sum", weights={s: up}))
                vd = math.log(naive_value(root, x, "sum", weights={s: dn}))
                total += (vu - vd) / (2 * eps)
            grads[c] = total
        out[id(s)] = grads
    return out


def with_params(root: Node, weights: dict[int, np.ndarray]) -> Node:
    """A copy of ``root`` whose sum nodes (by ``id``) get new weights."""
    mapping: dict[int, Node] = {}
    for n in topological_order(root):
        if isinstance(n, Leaf):
            mapping[id(n)] = n
        elif isinstance(n, Product):
            mapping[id(n)] = Product([mapping[id(c)] for c in n.children])
        else:
            w = weights.get(id(n), n.weights)
            mapping[id(n)] = Sum([mapping[id(c)] for c in n.children], w, normalize=True)
    return mapping[id(root)]


def hard_em_step(root: Node, X: np.ndarray, prior: dict[int, np.ndarray] | float,
                 smoothing: float, upward: str = "sum", weighted: bool = True):
    """One reference hard-EM update: weights ~ prior + counts + smoothing.

    Returns ``(new root, counts)``; ``prior`` is a scalar or per-sum arrays.
    """
    counts = hard_counts(root, X, upward, weighted)
    new = {}
    for sid, c in counts.items():
        p = prior if np.isscalar(prior) else prior[sid]
        new[sid] = c + p + smoothing
    return with_params(root, new), counts


def edge_posteriors(root: Node, x: np.ndarray) -> dict[int, np.ndarray]:
    """P(edge used | x) per sum node (dS/dS_k from value overrides; S is affine in S_k)."""
    s = naive_value(root, x)
    out = {}
    for node in topological_order(root):
        if isinstance(node, Sum):
            d = naive_value(root, x, override={node: 1.0}) - naive_value(
                root, x, override={node: 0.0}
            )
            vals = np.array([naive_value(c, x) for c in node.children])
            out[id(node)] = node.weights * vals * d / s if s > 0 else np.zeros(len(vals))
    return out
