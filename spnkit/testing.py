"""Slow, obvious reference implementations for tests (brute force; small networks only).

Everything here walks the :mod:`spnkit.structure` IR directly in Python float64 and
shares no code with the compiled kernels, so tests can use it as independent truth:

- :func:`naive_value` evaluates one assignment (sum or max-product semantics), with
  optional overrides of node values or sum weights;
- :func:`naive_log_likelihood` per row, :func:`joint_states` / :func:`naive_joint`
  enumerate all joint states of the categorical variables;
- :func:`naive_marginal` sums over all completions of the missing categorical
  variables (instead of relying on the "missing leaf = 1" trick);
- :func:`naive_mpe` maximises the max-product network over completions,
  :func:`naive_true_mpe` maximises the SPN's own probability;
- :func:`naive_edge_posteriors` gives P(sum edge used | x) from node-value overrides;
- :func:`random_spn` generates random valid networks with mixed leaf types.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence

import numpy as np

from .structure.nodes import (
    Bernoulli,
    Categorical,
    Gaussian,
    Indicator,
    Leaf,
    Node,
    Product,
    Sum,
    topological_order,
)
from .structure.nodes import Product as _Product
from .structure.nodes import Sum as _Sum

__all__ = [
    "categorical_vars",
    "joint_states",
    "naive_edge_posteriors",
    "naive_joint",
    "naive_log_likelihood",
    "naive_marginal",
    "naive_mpe",
    "naive_sum_max_down",
    "naive_true_mpe",
    "naive_value",
    "random_evidence",
    "random_spn",
]


def _leaf_value(leaf: Leaf, x: float, mode: str) -> float:
    """Linear leaf value at x (missing: 1 for sum semantics, max density for max)."""
    missing = math.isnan(x) or (leaf.value_type == "categorical" and x < 0)
    if isinstance(leaf, Indicator):
        return 1.0 if missing or int(x) == leaf.state else 0.0
    if isinstance(leaf, Categorical):
        if missing:
            return 1.0 if mode == "sum" else float(leaf.probs.max())
        k = int(x)
        return float(leaf.probs[k]) if k < leaf.probs.size else 0.0
    if isinstance(leaf, Bernoulli):
        if missing:
            return 1.0 if mode == "sum" else max(leaf.p, 1 - leaf.p)
        return leaf.p if int(x) == 1 else (1 - leaf.p if int(x) == 0 else 0.0)
    if isinstance(leaf, Gaussian):
        if missing:
            return 1.0 if mode == "sum" else 1.0 / (leaf.std * math.sqrt(2 * math.pi))
        z = (x - leaf.mean) / leaf.std
        return math.exp(-0.5 * z * z) / (leaf.std * math.sqrt(2 * math.pi))
    # plugin leaf: use its own vectorised protocol on one value
    params = type(leaf).pack([leaf])
    if missing:
        lp = 0.0 if mode == "sum" else float(type(leaf).max_log_prob(params)[0])
    else:
        lp = float(type(leaf).log_prob(np.array([[x]], dtype=np.float64), params)[0, 0])
    return math.exp(lp)


def naive_value(
    root: Node,
    x: Sequence[float],
    mode: str = "sum",
    override: Mapping[Node, float] | None = None,
    weights: Mapping[Node, Sequence[float]] | None = None,
) -> float:
    """Linear value of ``root`` at one assignment ``x`` (float64, Python recursion-free).

    ``mode="max"`` evaluates the max-product network (sums become weighted maxima).
    ``override`` replaces the value of given nodes; ``weights`` replaces the
    weights of given sum nodes (they need not be normalised).
    """
    val: dict[int, float] = {}
    override = override or {}
    weights = weights or {}
    for node in topological_order(root):
        if node in override:
            v = float(override[node])
        elif isinstance(node, Leaf):
            v = _leaf_value(node, float(x[node.var]), mode)
        elif isinstance(node, Product):
            v = 1.0
            for c in node.children:
                v *= val[id(c)]
        elif isinstance(node, Sum):
            w = weights.get(node, node.weights)
            terms = [float(wi) * val[id(c)] for wi, c in zip(w, node.children)]
            v = sum(terms) if mode == "sum" else max(terms)
        else:
            raise TypeError(f"unknown node {node!r}")
        val[id(node)] = v
    return val[id(root)]


def naive_log_likelihood(root: Node, X: np.ndarray, mode: str = "sum") -> np.ndarray:
    """log of :func:`naive_value` for every row of ``X``."""
    X = np.asarray(X, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return np.log(np.array([naive_value(root, row, mode) for row in X]))


def categorical_vars(root: Node) -> dict[int, int]:
    """var -> number of states for the categorical variables of ``root``."""
    out: dict[int, int] = {}
    for node in topological_order(root):
        if isinstance(node, Leaf) and node.value_type == "categorical":
            k = node.num_states
            if k is None:
                k = node.state + 1
            out[node.var] = max(out.get(node.var, 0), int(k))
    return out


def joint_states(root: Node, num_vars: int | None = None) -> np.ndarray:
    """All joint states of the categorical variables (other columns NaN), one per row."""
    cv = categorical_vars(root)
    n = num_vars if num_vars is not None else max(root.scope) + 1
    vs = sorted(cv)
    rows = []
    for combo in itertools.product(*[range(cv[v]) for v in vs]):
        r = np.full(n, np.nan)
        r[vs] = combo
        rows.append(r)
    return np.array(rows)


def naive_joint(root: Node) -> tuple[np.ndarray, np.ndarray]:
    """(states, probabilities) over all joint states of the categorical variables."""
    S = joint_states(root)
    return S, np.array([naive_value(root, r) for r in S])


def _completions(root: Node, x: np.ndarray) -> list[np.ndarray]:
    cv = categorical_vars(root)
    miss = [v for v in sorted(cv) if v < len(x) and (np.isnan(x[v]) or x[v] < 0)]
    out = []
    for combo in itertools.product(*[range(cv[v]) for v in miss]):
        r = x.astype(np.float64).copy()
        r[miss] = combo
        out.append(r)
    return out


def naive_marginal(root: Node, x: Sequence[float]) -> float:
    """P(observed part of x): explicit sum over completions of missing categorical vars.

    Real-valued variables must be observed (their integral is not enumerated).
    """
    x = np.asarray(x, dtype=np.float64)
    return float(sum(naive_value(root, r) for r in _completions(root, x)))


def naive_mpe(root: Node, x: Sequence[float]) -> tuple[float, list[np.ndarray]]:
    """Brute-force maximum of the max-product network over completions of ``x``.

    Returns (max value, list of all maximising completions).
    """
    x = np.asarray(x, dtype=np.float64)
    scored = [(naive_value(root, r, "max"), r) for r in _completions(root, x)]
    best = max(v for v, _ in scored)
    return best, [r for v, r in scored if math.isclose(v, best, rel_tol=1e-9)]


def naive_true_mpe(root: Node, x: Sequence[float]) -> tuple[float, list[np.ndarray]]:
    """Brute-force argmax of the SPN probability (sum semantics) over completions."""
    x = np.asarray(x, dtype=np.float64)
    scored = [(naive_value(root, r, "sum"), r) for r in _completions(root, x)]
    best = max(v for v, _ in scored)
    return best, [r for v, r in scored if math.isclose(v, best, rel_tol=1e-9)]


def naive_edge_posteriors(root: Node, x: Sequence[float]) -> dict[tuple[Node, int], float]:
    """P(edge (sum, i) is used | x) = w_i * S_child * dS/dS_sum / S for every sum edge.

    dS/dS_sum is exact: in a valid SPN the root is affine in each node's value, so
    it equals S(value := 1) - S(value := 0).
    """
    s = naive_value(root, x)
    out: dict[tuple[Node, int], float] = {}
    val: dict[int, float] = {}
    for node in topological_order(root):
        val[id(node)] = naive_value(node, x)
    for node in topological_order(root):
        if isinstance(node, Sum):
            d = naive_value(root, x, override={node: 1.0}) - naive_value(
                root, x, override={node: 0.0}
            )
            for i, c in enumerate(node.children):
                out[(node, i)] = float(node.weights[i]) * val[id(c)] * d / s
    return out


def random_spn(
    rng: np.random.Generator,
    num_vars: int = 4,
    leaf_kinds: Sequence[str] = ("indicator", "categorical", "bernoulli", "gaussian"),
    max_states: int = 3,
    depth: int = 3,
    max_children: int = 3,
    selective: bool = False,
) -> Node:
    """A random valid SPN over variables 0..num_vars-1 with mixed leaf types.

    Every sum and product gets a unique name (``s<i>`` / ``p<i>``).

    Each variable gets one leaf kind from ``leaf_kinds``; "indicator" variables get a
    random number of states in [2, max_states]. ``selective=True`` builds a network
    whose sums split on one indicator variable each (deterministic), so the
    max-product MPE equals the true MPE.
    """
    kinds = {v: leaf_kinds[int(rng.integers(len(leaf_kinds)))] for v in range(num_vars)}
    counter = itertools.count()

    def Sum(kids, w):
        return _Sum(kids, w, name=f"s{next(counter)}")

    def Product(kids):
        return _Product(kids, name=f"p{next(counter)}")

    if selective:
        kinds = {v: "indicator" for v in range(num_vars)}
    nstates = {v: int(rng.integers(2, max_states + 1)) for v in range(num_vars)}

    def dirichlet(k: int) -> np.ndarray:
        w = rng.dirichlet(np.ones(k))
        return w / w.sum()

    def leaf_dist(v: int) -> Node:
        kind = kinds[v]
        if kind == "indicator":
            k = nstates[v]
            return Sum([Indicator(v, s, k) for s in range(k)], dirichlet(k))
        if kind == "categorical":
            return Categorical(v, dirichlet(nstates[v]))
        if kind == "bernoulli":
            return Bernoulli(v, float(rng.uniform(0.05, 0.95)))
        return Gaussian(v, float(rng.normal()), float(rng.uniform(0.5, 2.0)))

    def build(vs: list[int], d: int) -> Node:
        if len(vs) == 1:
            return leaf_dist(vs[0])
        if selective:
            v = vs[0]
            rest = vs[1:]
            k = nstates[v]
            kids = [Product([Indicator(v, s, k), build(rest, d - 1)]) for s in range(k)]
            return Sum(kids, dirichlet(k))
        nchild = int(rng.integers(1, max_children + 1)) if d > 0 else 1
        kids: list[Node] = []
        for _ in range(nchild):
            perm = list(rng.permutation(vs))
            nparts = int(rng.integers(2, min(len(vs), 3) + 1))
            cuts = sorted(rng.choice(np.arange(1, len(vs)), nparts - 1, replace=False))
            parts = np.split(np.array(perm), cuts)
            kids.append(Product([build(sorted(map(int, p)), d - 1) for p in parts]))
        if len(kids) == 1:
            return kids[0]
        return Sum(kids, dirichlet(len(kids)))

    root = build(list(range(num_vars)), depth)
    if not isinstance(root, _Sum):
        root = Sum([root, build(list(range(num_vars)), depth)], dirichlet(2))
    return root


def naive_sum_max_down(
    root: Node, x: Sequence[float], weighted: bool = True, upward: str = "sum",
    return_ties: bool = False,
):
    """Reference for "upward pass, max downward": returns (completion, chosen edges).

    With ``return_ties=True`` a third value says whether some reached sum had two
    children within a relative 1e-6 of the best score (the choice is then arbitrary).

    Node values come from :func:`naive_value` (``upward`` semantics); from the root
    down, each reached sum picks the first child maximising w_c * S_c (or S_c when
    not ``weighted``), products visit all children; a missing variable takes the
    state of the reached indicator (or the mode of the reached leaf).
    """
    x = np.asarray(x, dtype=np.float64)
    out = x.copy()
    val = {id(n): naive_value(n, x, upward) for n in topological_order(root)}
    chosen: list[tuple[Node, int]] = []
    ties = False
    stack = [root]
    while stack:
        n = stack.pop()
        if isinstance(n, Sum):
            scores = [
                (float(w) * val[id(c)] if weighted else val[id(c)])
                for w, c in zip(n.weights, n.children)
            ]
            i = int(np.argmax(scores))
            top = sorted(scores)[-2:]
            if len(top) == 2 and top[0] >= top[1] * (1 - 1e-6):
                ties = True
            chosen.append((n, i))
            stack.append(n.children[i])
        elif isinstance(n, Product):
            stack.extend(n.children)
        else:
            missing = math.isnan(x[n.var]) or (n.value_type == "categorical" and x[n.var] < 0)
            if missing:
                if isinstance(n, Indicator):
                    out[n.var] = n.state
                elif isinstance(n, Gaussian):
                    out[n.var] = n.mean
                elif isinstance(n, Categorical):
                    out[n.var] = int(np.argmax(n.probs))
                elif isinstance(n, Bernoulli):
                    out[n.var] = 1.0 if n.p > 0.5 else 0.0
    if return_ties:
        return out, chosen, ties
    return out, chosen


def random_evidence(
    root: Node, rng: np.random.Generator, n: int, p_missing: float = 0.3
) -> np.ndarray:
    """Random rows for ``root``'s variables with some entries missing (-1 / NaN)."""
    kinds: dict[int, tuple[str, int | None]] = {}
    for node in topological_order(root):
        if isinstance(node, Leaf):
            k = node.num_states if node.value_type == "categorical" else None
            if isinstance(node, Indicator) and k is None:
                k = node.state + 1
            prev = kinds.get(node.var)
            if prev is None or (k is not None and prev[1] is not None and k > prev[1]):
                kinds[node.var] = (node.value_type, k)
    nv = max(kinds) + 1
    X = np.zeros((n, nv))
    for v, (vt, k) in kinds.items():
        if vt == "categorical":
            X[:, v] = rng.integers(0, k, n)
            X[rng.random(n) < p_missing, v] = -1
        else:
            X[:, v] = rng.normal(size=n)
            X[rng.random(n) < p_missing, v] = np.nan
    return X


