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
    "Bernoulli",
    "Categorical",
    "Gaussian",
    "Indicator",
    "Leaf",
    "Node",
    "Product",
    "Sum",
    "mask_to_scope",
    "topological_order",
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
    _check_size("variable index {n} needs more variables than allowed", var, "max_variables")
    return int(var)


def _check_size(what: str, value: int, limit: str, count: bool = False) -> None:
    """Refuse an index >= the limit (a count > the limit when ``count``)."""
    from ..limits import get_limits, refuse

    if value + (0 if count else 1) > getattr(get_limits(), limit):
        raise InvalidStructureError(refuse(what, int(value), limit))


class Node:
    """Base class of all structure nodes (immutable, identity-hashed)."""

    __slots__ = ("_frozen", "name", "scope_mask")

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
    """A univariate distribution (or indicator) over variable ``var``.

    **Leaf protocol.** Every leaf type carries its own *vectorised* evaluator as
    class-level methods, so :func:`spnkit.compile` can evaluate all leaves of one type
    with a single call per batch (never one Python call per node). A third-party leaf
    type subclasses :class:`Leaf`, sets ``kind`` (a unique registry name) and
    ``value_type`` and implements:

    - ``num_states`` (instance attribute/property): K for categorical leaves, ``None``
      for real ones (or when unknown, as for an :class:`Indicator` without it).
    - ``check_params(self)``: raise :class:`InvalidStructureError` (naming
      ``self.label()``) when a parameter is out of range.
    - ``pack(cls, leaves) -> dict[str, np.ndarray]``: parameters of ``m`` leaves as
      numeric arrays whose first axis has length ``m`` (saved as-is in model files).
    - ``unpack(cls, params, i, var, name) -> Leaf``: rebuild leaf ``i`` from packed
      parameters (used by ``CompiledSPN.to_ir`` and loading).
    - ``log_prob(values, params) -> (n, m)``: ``values[:, j]`` is the data column of
      leaf ``j``'s variable (float64; missing = NaN for real and -1 for categorical
      variables); missing entries must give 0 (marginalised).
    - ``max_log_prob(params) -> (m,)``: log density at the mode (used by MPE for a
      missing variable).
    - ``mode(params) -> (m,)``: the most probable value of each leaf.
    - ``sample(params, idx, rng) -> (r,)``: one draw from leaf ``idx[t]`` for each ``t``.
    - ``suff_stats(values, resp, params) -> dict[str, np.ndarray]`` (optional, for
      EM): responsibility-weighted sufficient statistics summed over the batch
      (``resp[:, j]`` is P(leaf j used | x) or 0/1 for hard EM; missing values excluded).
    - ``state_table(params) -> (m, K) | None`` (optional, categorical leaves): the
      linear probability of every state (0 beyond a leaf's states). A leaf type that
      gives it is evaluated inside the compiled kernels by table look-up (the fast
      path of indicators: no ``log_prob`` call, no ``exp``); ``None`` (the default)
      means ``log_prob`` is called once per batch.
    """

    __slots__ = ("var",)
    kind = "leaf"
    #: "categorical" (integer states 0..K-1, missing = -1) or "real" (missing = NaN)
    value_type: str = "categorical"

    def __init__(self, var: int, name: str | None = None) -> None:
        super().__init__(name)
        v = _check_var(var)
        object.__setattr__(self, "var", v)
        object.__setattr__(self, "scope_mask", 1 << v)

    def label(self) -> str:
        base = super().label()
        return f"{base} (var {self.var})"

    num_states: int | None = None

    def check_params(self) -> None:
        """Raise :class:`InvalidStructureError` if a parameter is out of range."""

    @classmethod
    def pack(cls, leaves: Sequence[Leaf]) -> dict[str, np.ndarray]:
        raise NotImplementedError(f"{cls.__name__}.pack")

    @classmethod
    def unpack(cls, params: dict[str, np.ndarray], i: int, var: int, name: str | None) -> Leaf:
        raise NotImplementedError(f"{cls.__name__}.unpack")

    @staticmethod
    def log_prob(values: np.ndarray, params: dict[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError("log_prob")

    @staticmethod
    def max_log_prob(params: dict[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError("max_log_prob")

    @staticmethod
    def mode(params: dict[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError("mode")

    @staticmethod
    def sample(
        params: dict[str, np.ndarray], idx: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        raise NotImplementedError("sample")

    @staticmethod
    def suff_stats(
        values: np.ndarray, resp: np.ndarray, params: dict[str, np.ndarray]
    ) -> dict[str, np.ndarray]:
        return {}

    @staticmethod
    def state_table(params: dict[str, np.ndarray]) -> np.ndarray | None:
        return None


def _categorical_index(values: np.ndarray, k: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
    """Integer states and an 'observed and in range' mask for categorical columns."""
    v = np.nan_to_num(values, nan=-1.0)
    obs = v >= 0
    idx = np.where(obs, v, 0).astype(np.int64)
    inr = obs & (idx < k)
    return np.where(inr, idx, 0), inr


class Indicator(Leaf):
    """lambda[X_var = state]: 1 when the variable takes ``state`` (or is missing)."""

    __slots__ = ("num_states", "state")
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
        _check_size("Indicator state {n} needs more states than allowed", state, "max_states")
        if num_states is not None:
            _check_size("Indicator num_states = {n}", num_states, "max_states", count=True)
        object.__setattr__(self, "state", int(state))
        object.__setattr__(self, "num_states", None if num_states is None else int(num_states))
        self._freeze()

    def _repr(self) -> str:
        return f"Indicator(var={self.var}, state={self.state}, name={self.name!r})"

    def check_params(self) -> None:
        if self.state < 0:
            raise InvalidStructureError(
                f"{self.label()}: state must be >= 0, got {self.state}"
            )
        if self.num_states is not None:
            if self.num_states < 1:
                raise InvalidStructureError(
                    f"{self.label()}: num_states must be >= 1, got {self.num_states}"
                )
            if self.state >= self.num_states:
                raise InvalidStructureError(
                    f"{self.label()}: state must be in [0, {self.num_states}), got {self.state}"
                )

    @classmethod
    def pack(cls, leaves: Sequence[Leaf]) -> dict[str, np.ndarray]:
        return {
            "state": np.array([lf.state for lf in leaves], dtype=np.int64),
            "num_states": np.array(
                [-1 if lf.num_states is None else lf.num_states for lf in leaves], dtype=np.int64
            ),
        }

    @classmethod
    def unpack(cls, params, i, var, name):
        k = int(params["num_states"][i])
        return cls(var, int(params["state"][i]), None if k < 0 else k, name=name)

    @staticmethod
    def log_prob(values, params):
        v = np.nan_to_num(values, nan=-1.0)
        ok = (v < 0) | (v == params["state"][None, :])
        return np.where(ok, 0.0, -np.inf)

    @staticmethod
    def max_log_prob(params):
        return np.zeros(params["state"].shape[0])

    @staticmethod
    def mode(params):
        return params["state"].astype(np.float64)

    @staticmethod
    def sample(params, idx, rng):
        return params["state"][idx].astype(np.float64)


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

    def check_params(self) -> None:
        p = self.probs
        if not np.all(np.isfinite(p)) or np.any(p < 0) or np.any(p > 1):
            raise InvalidStructureError(
                f"{self.label()}: probs must be finite and in [0, 1], got {p.tolist()[:10]}"
            )
        if abs(p.sum() - 1.0) > 1e-6:
            raise InvalidStructureError(
                f"{self.label()}: probs must sum to 1, got sum {p.sum():.9g}"
            )

    @classmethod
    def pack(cls, leaves):
        k = max(lf.num_states for lf in leaves)
        probs = np.zeros((len(leaves), k))
        for j, lf in enumerate(leaves):
            probs[j, : lf.num_states] = lf.probs
        return {
            "probs": probs,
            "num_states": np.array([lf.num_states for lf in leaves], dtype=np.int64),
        }

    @classmethod
    def unpack(cls, params, i, var, name):
        k = int(params["num_states"][i])
        return cls(var, params["probs"][i, :k], name=name)

    @staticmethod
    def log_prob(values, params):
        probs = params["probs"]
        m, k = probs.shape
        # log table with two extra columns: "missing" (log 1) and "out of range" (log 0)
        with np.errstate(divide="ignore"):
            lt = np.concatenate([np.log(probs), np.zeros((m, 1)), np.full((m, 1), -np.inf)],
                                axis=1)
        for j, kj in enumerate(params["num_states"]):
            lt[j, kj:k] = -np.inf
        v = np.nan_to_num(values, nan=-1.0)
        idx = np.where(v < 0, k, np.where(v < k, v, k + 1)).astype(np.intp)
        return lt.ravel()[idx + (np.arange(m) * (k + 2))[None, :]]

    @staticmethod
    def state_table(params):
        probs = np.array(params["probs"], dtype=np.float64)
        for j, kj in enumerate(params["num_states"]):
            probs[j, kj:] = 0.0
        return probs

    @staticmethod
    def max_log_prob(params):
        with np.errstate(divide="ignore"):
            return np.log(params["probs"].max(axis=1))

    @staticmethod
    def mode(params):
        return params["probs"].argmax(axis=1).astype(np.float64)

    @staticmethod
    def sample(params, idx, rng):
        p = params["probs"][idx]
        c = np.cumsum(p, axis=1)
        u = rng.random(len(idx)) * c[:, -1]
        return (u[:, None] >= c).sum(axis=1).clip(0, p.shape[1] - 1).astype(np.float64)

    @staticmethod
    def suff_stats(values, resp, params):
        """``counts[j, k]`` = sum of responsibilities of leaf j where the value is k."""
        m, k = params["probs"].shape
        idx, inr = _categorical_index(values, params["num_states"][None, :])
        counts = np.zeros((m, k))
        cols = np.broadcast_to(np.arange(m)[None, :], idx.shape)
        np.add.at(counts, (cols[inr], idx[inr]), resp[inr])
        return {"counts": counts}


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

    def check_params(self) -> None:
        if not (0.0 <= self.p <= 1.0):
            raise InvalidStructureError(f"{self.label()}: p must be in [0, 1], got {self.p}")

    @classmethod
    def pack(cls, leaves):
        return {"p": np.array([lf.p for lf in leaves], dtype=np.float64)}

    @classmethod
    def unpack(cls, params, i, var, name):
        return cls(var, float(params["p"][i]), name=name)

    @staticmethod
    def log_prob(values, params):
        p = params["p"][None, :]
        v = np.nan_to_num(values, nan=-1.0)
        with np.errstate(divide="ignore"):
            lp = np.where(v == 1, np.log(p), np.where(v == 0, np.log1p(-p), -np.inf))
        return np.where(v < 0, 0.0, lp)

    @staticmethod
    def max_log_prob(params):
        p = params["p"]
        return np.log(np.maximum(p, 1 - p))

    @staticmethod
    def state_table(params):
        p = np.asarray(params["p"], dtype=np.float64)
        return np.stack([1.0 - p, p], axis=1)

    @staticmethod
    def mode(params):
        return (params["p"] > 0.5).astype(np.float64)

    @staticmethod
    def sample(params, idx, rng):
        return (rng.random(len(idx)) < params["p"][idx]).astype(np.float64)

    @staticmethod
    def suff_stats(values, resp, params):
        """``counts[j, k]`` for k in {0, 1}."""
        v = np.nan_to_num(values, nan=-1.0)
        return {
            "counts": np.stack(
                [(resp * (v == 0)).sum(axis=0), (resp * (v == 1)).sum(axis=0)], axis=1
            )
        }


class Gaussian(Leaf):
    """Univariate normal distribution N(mean, std**2) over a real-valued variable."""

    __slots__ = ("mean", "std")
    kind = "gaussian"
    value_type = "real"
    num_states = None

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

    def check_params(self) -> None:
        if not math.isfinite(self.mean):
            raise InvalidStructureError(f"{self.label()}: mean must be finite, got {self.mean}")
        if not (math.isfinite(self.std) and self.std > 0):
            raise InvalidStructureError(
                f"{self.label()}: std must be finite and > 0, got {self.std}"
            )

    @classmethod
    def pack(cls, leaves):
        return {
            "mean": np.array([lf.mean for lf in leaves], dtype=np.float64),
            "std": np.array([lf.std for lf in leaves], dtype=np.float64),
        }

    @classmethod
    def unpack(cls, params, i, var, name):
        return cls(var, float(params["mean"][i]), float(params["std"][i]), name=name)

    @staticmethod
    def log_prob(values, params):
        mu, sd = params["mean"][None, :], params["std"][None, :]
        z = (values - mu) / sd
        lp = -0.5 * z * z - np.log(sd) - _HALF_LOG_2PI
        return np.where(np.isnan(values), 0.0, lp)

    @staticmethod
    def max_log_prob(params):
        return -np.log(params["std"]) - _HALF_LOG_2PI

    @staticmethod
    def mode(params):
        return params["mean"].copy()

    @staticmethod
    def sample(params, idx, rng):
        return params["mean"][idx] + params["std"][idx] * rng.standard_normal(len(idx))

    @staticmethod
    def suff_stats(values, resp, params):
        """``moments[j]`` = (sum r, sum r x, sum r x^2) over observed values."""
        obs = ~np.isnan(values)
        r = np.where(obs, resp, 0.0)
        x = np.where(obs, values, 0.0)
        return {"moments": np.stack([r.sum(0), (r * x).sum(0), (r * x * x).sum(0)], axis=1)}


_HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)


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
    state: dict[int, int] = {}  # id -> 1 expanded (on the current path), 2 done
    get = state.get
    stack: list[Node] = [root]
    push = stack.append
    while stack:
        node = stack[-1]
        nid = id(node)
        st = get(nid)
        if st is None:
            state[nid] = 1
            ch = node.children
            for i in range(len(ch) - 1, -1, -1):
                c = ch[i]
                cs = get(id(c))
                if cs is None:
                    push(c)
                elif cs == 1:
                    raise InvalidStructureError(
                        f"cycle: {c.label()} is reachable from its descendant {node.label()}"
                    )
        else:
            stack.pop()
            if st == 1:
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
