"""Immutable structure IR: sum, product and leaf nodes.

Nodes are small frozen objects compared by identity, so a sub-network can be
shared by several parents (a DAG). Every node knows its scope, stored as a Python
integer bitmask over variable indices (``scope_mask``) so that unions and
disjointness tests stay cheap on networks with thousands of variables; the
``scope`` property returns it as a ``frozenset``.

The constructors check types and shapes (a weight vector must match the children);
whether the network is a *valid* SPN (complete, decomposable, parameters in range)
is decided by :func:`spnkit.validate`, which runs before compilation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np

from ..errors import InvalidStructureError

__all__ = [
    "Node",
    "Leaf",
    "Indicator",
    "Categorical",
    "Bernoulli",
    "Gaussian",
    "Sum",
    "Product",
    "topological_order",
    "mask_to_scope",
]


def mask_to_scope(mask: int) -> frozenset[int]:
    """Turn a scope bitmask into the frozenset of variable indices it holds."""
    out = []
    i = 0
    while mask:
        low = mask & -mask
        i = low.bit_length() - 1
        out.append(i)
        mask ^= low
    return frozenset(out)


def _check_var(var: Any) -> int:
    if isinstance(var, bool) or not isinstance(var, (int, np.integer)):
        raise TypeError(f"variable index: expected a non-negative int, got {var!r}")
    if var < 0:
        raise InvalidStructureError(f"variable index: expected a non-negative int, got {var}")
    return int(var)


class Node:
    """Base class of all structure nodes (immutable, identity-hashed)."""

    __slots__ = ("name", "scope_mask", "_frozen")

    kind: str = "node"

    def __init__(self, name: str | None = None) -> None:
        if name is not None and not isinstance(name, str):
            raise TypeError(f"node name: expected a str or None, got {type(name).__name__}")
        object.__setattr__(self, "name", name)

    def _freeze(self) -> None:
        object.__setattr__(self, "_frozen", True)

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} nodes are immutable (tried to set {key!r})")

    def __delattr__(self, key: str) -> None:
        raise AttributeError(f"{type(self).__name__} nodes are immutable (tried to delete {key!r})")

    @property
    def scope(self) -> frozenset[int]:
        """The set of variable indices this node is a distribution over."""
        return mask_to_scope(self.scope_mask)

    @property
    def children(self) -> tuple[Node, ...]:
        return ()

    def label(self) -> str:
        """A short human-readable identifier used in error messages."""
        return f"{self.kind} {self.name!r}" if self.name else f"{self.kind} <{id(self):#x}>"

    def __repr__(self) -> str:  # pragma: no cover - cosmetic
        return self._repr()

    def _repr(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class Leaf(Node):
    """A univariate distribution (or indicator) over variable ``var``."""

    __slots__ = ("var",)
    kind = "leaf"

    def __init__(self, var: int, name: str | None = None) -> None:
        super().__init__(name)
        v = _check_var(var)
        object.__setattr__(self, "var", v)
        object.__setattr__(self, "scope_mask", 1 << v)

    def label(self) -> str:
        base = super().label()
        return f"{base} (var {self.var})"


class Indicator(Leaf):
    """lambda[X_var = state]: 1 when the variable takes ``state`` (or is missing)."""

    __slots__ = ("state", "num_states")
    kind = "indicator"

    def __init__(
        self, var: int, state: int, num_states: int | None = None, name: str | None = None
    ) -> None:
        super().__init__(var, name)
        if isinstance(state, bool) or not isinstance(state, (int, np.integer)):
            raise TypeError(f"Indicator state: expected an int, got {state!r}")
        if num_states is not None and (
            isinstance(num_states, bool) or not isinstance(num_states, (int, np.integer))
        ):
            raise TypeError(f"Indicator num_states: expected an int or None, got {num_states!r}")
        object.__setattr__(self, "state", int(state))
        object.__setattr__(self, "num_states", None if num_states is None else int(num_states))
        self._freeze()

    def _repr(self) -> str:
        return f"Indicator(var={self.var}, state={self.state}, name={self.name!r})"


class Categorical(Leaf):
    """Categorical distribution over K states with probabilities ``probs``."""

    __slots__ = ("probs",)
    kind = "categorical"

    def __init__(self, var: int, probs: Sequence[float], name: str | None = None) -> None:
        super().__init__(var, name)
        p = np.array(probs, dtype=np.float64).reshape(-1)
        if p.size < 1:
            raise InvalidStructureError(
                f"Categorical (var {var}): expected at least one probability, got none"
            )
        p.setflags(write=False)
        object.__setattr__(self, "probs", p)
        self._freeze()

    @property
    def num_states(self) -> int:
        return int(self.probs.size)

    def _repr(self) -> str:
        return f"Categorical(var={self.var}, probs={self.probs.tolist()}, name={self.name!r})"


class Bernoulli(Leaf):
    """Bernoulli distribution: P(X_var = 1) = p, P(X_var = 0) = 1 - p."""

    __slots__ = ("p",)
    kind = "bernoulli"
    num_states = 2

    def __init__(self, var: int, p: float, name: str | None = None) -> None:
        super().__init__(var, name)
        try:
            pv = float(p)
        except (TypeError, ValueError):
            raise TypeError(f"Bernoulli p: expected a float, got {p!r}") from None
        object.__setattr__(self, "p", pv)
        self._freeze()

    def _repr(self) -> str:
        return f"Bernoulli(var={self.var}, p={self.p}, name={self.name!r})"


class Gaussian(Leaf):
    """Univariate normal distribution N(mean, std**2) over a real-valued variable."""

    __slots__ = ("mean", "std")
    kind = "gaussian"

    def __init__(self, var: int, mean: float, std: float, name: str | None = None) -> None:
        super().__init__(var, name)
        try:
            m, s = float(mean), float(std)
        except (TypeError, ValueError):
            raise TypeError(
                f"Gaussian mean/std: expected floats, got {mean!r}, {std!r}"
            ) from None
        object.__setattr__(self, "mean", m)
        object.__setattr__(self, "std", s)
        self._freeze()

    def _repr(self) -> str:
        return f"Gaussian(var={self.var}, mean={self.mean}, std={self.std}, name={self.name!r})"


def _check_children(children: Iterable[Node], owner: str) -> tuple[Node, ...]:
    if isinstance(children, Node):
        raise TypeError(f"{owner} children: expected a sequence of nodes, got a single node")
    ch = tuple(children)
    if not ch:
        raise InvalidStructureError(f"{owner}: expected at least one child, got none")
    for i, c in enumerate(ch):
        if not isinstance(c, Node):
            raise TypeError(f"{owner} child {i}: expected a Node, got {type(c).__name__}")
    return ch


class Sum(Node):
    """Weighted mixture of children over the same scope.

    ``weights`` defaults to uniform. ``normalize=True`` divides the weights by their
    sum; otherwise :func:`spnkit.validate` requires them to sum to one.
    """

    __slots__ = ("_children", "weights")
    kind = "sum"

    def __init__(
        self,
        children: Sequence[Node],
        weights: Sequence[float] | None = None,
        name: str | None = None,
        normalize: bool = False,
    ) -> None:
        super().__init__(name)
        ch = _check_children(children, "Sum" + (f" {name!r}" if name else ""))
        if weights is None:
            w = np.full(len(ch), 1.0 / len(ch))
        else:
            w = np.array(weights, dtype=np.float64).reshape(-1)
            if w.size != len(ch):
                raise InvalidStructureError(
                    f"Sum{f' {name!r}' if name else ''}: expected {len(ch)} weights "
                    f"(one per child), got {w.size}"
                )
            if normalize:
                total = w.sum()
                if not (np.isfinite(total) and total > 0 and np.all(w >= 0)):
                    raise InvalidStructureError(
                        f"Sum{f' {name!r}' if name else ''}: cannot normalise weights "
                        f"{w.tolist()[:8]}: expected finite non-negative values with a "
                        "positive total"
                    )
                w = w / total
        w.setflags(write=False)
        mask = 0
        for c in ch:
            mask |= c.scope_mask
        object.__setattr__(self, "_children", ch)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "scope_mask", mask)
        self._freeze()

    @property
    def children(self) -> tuple[Node, ...]:
        return self._children

    def _repr(self) -> str:
        return f"Sum(<{len(self._children)} children>, name={self.name!r})"


class Product(Node):
    """Factorisation: the product of children over disjoint scopes."""

    __slots__ = ("_children",)
    kind = "product"

    def __init__(self, children: Sequence[Node], name: str | None = None) -> None:
        super().__init__(name)
        ch = _check_children(children, "Product" + (f" {name!r}" if name else ""))
        mask = 0
        for c in ch:
            mask |= c.scope_mask
        object.__setattr__(self, "_children", ch)
        object.__setattr__(self, "scope_mask", mask)
        self._freeze()

    @property
    def children(self) -> tuple[Node, ...]:
        return self._children

    def _repr(self) -> str:
        return f"Product(<{len(self._children)} children>, name={self.name!r})"


def iter_nodes(root: Node) -> Iterator[Node]:
    """Yield every node reachable from ``root`` once (children before parents)."""
    yield from topological_order(root)


def topological_order(root: Node) -> list[Node]:
    """Nodes reachable from ``root``, children before parents (iterative, no recursion).

    Raises :class:`InvalidStructureError` if a cycle is found.
    """
    if not isinstance(root, Node):
        raise TypeError(f"expected a spnkit Node as root, got {type(root).__name__}")
    order: list[Node] = []
    state: dict[int, int] = {}  # id -> 1 visiting, 2 done
    stack: list[tuple[Node, int]] = [(root, 0)]
    while stack:
        node, i = stack.pop()
        nid = id(node)
        if i == 0:
            st = state.get(nid)
            if st == 2:
                continue
            if st == 1:
                raise InvalidStructureError(f"cycle: {node.label()} is its own descendant")
            state[nid] = 1
        ch = node.children
        if i < len(ch):
            stack.append((node, i + 1))
            c = ch[i]
            cs = state.get(id(c))
            if cs == 1:
                raise InvalidStructureError(
                    f"cycle: {c.label()} is reachable from its descendant {node.label()}"
                )
            if cs is None:
                stack.append((c, 0))
        else:
            state[nid] = 2
            order.append(node)
    return order


def leaf_log_density(leaf: Leaf, value: float) -> float:
    """Log value of a leaf at one observation (NaN/-1 = missing gives 0). Slow reference."""
    if isinstance(leaf, Gaussian):
        if math.isnan(value):
            return 0.0
        z = (value - leaf.mean) / leaf.std
        return -0.5 * z * z - math.log(leaf.std) - 0.5 * math.log(2 * math.pi)
    if math.isnan(value) or value < 0:
        return 0.0
    k = int(value)
    if isinstance(leaf, Indicator):
        return 0.0 if k == leaf.state else -math.inf
    if isinstance(leaf, Categorical):
        return math.log(leaf.probs[k]) if k < leaf.probs.size else -math.inf
    if isinstance(leaf, Bernoulli):
        if k == 1:
            return math.log(leaf.p) if leaf.p > 0 else -math.inf
        if k == 0:
            return math.log1p(-leaf.p) if leaf.p < 1 else -math.inf
        return -math.inf
    raise TypeError(f"unknown leaf type {type(leaf).__name__}")
