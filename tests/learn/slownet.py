"""A slow pure-Python stand-in for a compiled network, built on the IR references.

It implements the part of the compiled-network contract that learning uses
(``weights``/``set_weights``, ``edge_ptr``, ``log_likelihood``,
``expected_counts``, ``mpe_counts``, leaf groups), with every value computed by
:mod:`tests.learn.naive`. A full ``fit`` run on a ``SlowNet`` is therefore an
independent reference trajectory for ``fit`` on the real compiled network.
"""

from __future__ import annotations

import math

import numpy as np

from spnkit.structure.nodes import Leaf, Node, Product, Sum, topological_order
from spnkit.testing import naive_value

from . import naive


class SlowNet:
    def __init__(self, root: Node) -> None:
        self.root = root
        self._order = topological_order(root)
        self._sums = [n for n in self._order if isinstance(n, Sum)]
        lengths = [len(s.children) for s in self._sums]
        self.edge_ptr = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        self.num_vars = max(root.scope) + 1
        self.leaf_groups = []

    @property
    def weights(self) -> np.ndarray:
        return np.concatenate([s.weights for s in self._sums])

    def set_weights(self, w: np.ndarray) -> None:
        w = np.asarray(w, dtype=float)
        new = {id(s): w[self.edge_ptr[i] : self.edge_ptr[i + 1]] for i, s in enumerate(self._sums)}
        self._rebuild(new)

    def _rebuild(self, sum_weights: dict) -> None:
        mapping: dict[int, Node] = {}
        for n in self._order:
            if isinstance(n, Leaf):
                mapping[id(n)] = n
            elif isinstance(n, Product):
                mapping[id(n)] = Product([mapping[id(c)] for c in n.children], name=n.name)
            else:
                w = sum_weights.get(id(n), n.weights)
                mapping[id(n)] = Sum([mapping[id(c)] for c in n.children], w, name=n.name)
        self.__init__(mapping[id(self.root)])

    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        return naive.log_likelihood(self.root, X)

    def expected_counts(self, X: np.ndarray) -> tuple[np.ndarray, float]:
        counts = np.zeros(self.edge_ptr[-1])
        X = np.asarray(X, dtype=float)
        for x in X:
            post = _edge_posteriors(self.root, x)
            counts += np.concatenate([post[id(s)] for s in self._sums])
        return counts, float(self.log_likelihood(X).sum())

    def mpe_counts(self, X: np.ndarray, upward: str = "sum", weighted: bool = True):
        c = naive.hard_counts(self.root, X, upward, weighted)
        return np.concatenate([c[id(s)] for s in self._sums])


def _edge_posteriors(root: Node, x: np.ndarray) -> dict[int, np.ndarray]:
    """P(edge used | x) per sum node (dS/dS_k from value overrides; affine in S_k)."""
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


def mean_ll(root: Node, X: np.ndarray) -> float:
    return float(np.mean([math.log(naive_value(root, x)) for x in np.asarray(X, float)]))
