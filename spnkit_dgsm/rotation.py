"""An exactly rotation-invariant DGSM: a sum over cyclically shifted copies with tied weights.

A polar grid turns by ``360 / angles`` degrees when its angle bins shift cyclically
by one. For a class network ``f`` over the cells and ``S`` dividing ``angles``, let
``f_k`` be a copy of ``f`` whose leaf on cell ``(r, a)`` is moved to cell
``(r, (a + k d) mod angles)``, ``d = angles / S``, with the *same* weights (tied), so
``f_k(x) = f(x turned by k d bins)``. Then

    R(x) = 1/S  sum_k f_k(x)

is a valid SPN (a sum over complete, decomposable copies with one scope) and
``R(shift_d x) = R(x)`` exactly: shifting ``x`` by ``d`` permutes the copies. The
mixture weights must stay ``1/S`` and the copies' weights equal, so training pools
the EM counts of every tied group (:class:`TiedWeights`, :func:`fit_tied`): the M
step of tied parameters is the normalised sum of their counts, so tied weights stay
exactly equal and the mixture weights stay ``1/S``.

:func:`rotation_invariant_dgsm` applies this to every class network of a built DGSM
(``DGSMNetwork``): ``P(x, y) = prior_y R_y(x)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import spnkit
from spnkit.learn import EMStats, e_step, m_step
from spnkit.learn.smoothing import normalize_segments
from spnkit.structure.nodes import Indicator, Leaf, Node, Product, Sum, topological_order

__all__ = ["TiedWeights", "fit_tied", "rotation_invariant_dgsm", "shifted_mixture"]


def _moved_leaf(leaf: Leaf, var: int) -> Leaf:
    if type(leaf) is Indicator:
        return Indicator(var, leaf.state, leaf.num_states)
    cls = type(leaf)
    return cls.unpack(cls.pack([leaf]), 0, var, None)


def shifted_mixture(root: Node, rings: int, angles: int, shifts: int, origin: int = 0,
                    tag: str = "rot") -> Sum:
    """``1/shifts * sum_k f_k``: ``root`` and its copies turned by ``k * angles / shifts`` bins.

    Sum node ``j`` (topological order of ``root``) of copy ``k`` is named
    ``f"{tag}{k}/{j}"`` and the mixture ``f"{tag}/mix"``, so :func:`tie_groups` can
    find them in the compiled network. Variables outside the grid are not moved.
    """
    if shifts < 1 or angles % shifts:
        raise ValueError(f"shifts: expected a divisor of angles = {angles}, got {shifts}")
    step = angles // shifts
    order = topological_order(root)
    ncell = rings * angles
    copies = []
    for k in range(shifts):
        new: dict[int, Node] = {}
        j = 0
        for n in order:
            if isinstance(n, Leaf):
                c = n.var - origin
                if 0 <= c < ncell:
                    r, a = divmod(c, angles)
                    new[id(n)] = _moved_leaf(n, origin + r * angles + (a + k * step) % angles)
                else:
                    new[id(n)] = n
            elif isinstance(n, Sum):
                new[id(n)] = Sum([new[id(c)] for c in n.children], n.weights,
                                 name=f"{tag}{k}/{j}")
                j += 1
            else:
                new[id(n)] = Product([new[id(c)] for c in n.children])
        copies.append(new[id(root)])
    return Sum(copies, name=f"{tag}/mix")


@dataclass
class TiedWeights:
    """Groups of sum edges of a compiled network whose weights are one parameter.

    ``group[e]`` is the group of weight ``e`` (in ``net.weights`` order), ``-1`` for
    a free weight.
    """

    group: np.ndarray

    def pool(self, counts: np.ndarray) -> np.ndarray:
        """Counts with every tied edge given the total count of its group."""
        out = np.array(counts, dtype=np.float64)
        tied = self.group >= 0
        totals = np.bincount(self.group[tied], weights=out[tied])
        out[tied] = totals[self.group[tied]]
        return out

    def tie(self, weights: np.ndarray) -> np.ndarray:
        """Weights with every tied edge set to the mean of its group."""
        out = np.array(weights, dtype=np.float64)
        tied = self.group >= 0
        sums = np.bincount(self.group[tied], weights=out[tied])
        sizes = np.bincount(self.group[tied])
        out[tied] = (sums / np.maximum(sizes, 1))[self.group[tied]]
        return out


def tie_groups(net: Any, tags: Sequence[str], shifts: int) -> TiedWeights:
    """The tied groups of a compiled network holding :func:`shifted_mixture` s."""
    index = {name: i for i, name in enumerate(net.node_names) if name is not None}
    sum_nodes = np.asarray(net.sum_nodes)
    ptr = np.asarray(net.sum_edge_ptr)
    group = np.full(int(ptr[-1]), -1, dtype=np.int64)
    next_id = 0

    def edges(name: str) -> np.ndarray:
        p = int(np.searchsorted(sum_nodes, index[name]))
        return np.arange(ptr[p], ptr[p + 1])

    for tag in tags:
        group[edges(f"{tag}/mix")] = next_id
        next_id += 1
        j = 0
        while f"{tag}0/{j}" in index:
            first = edges(f"{tag}0/{j}")
            ids = np.arange(next_id, next_id + first.size)
            for k in range(shifts):
                e = edges(f"{tag}{k}/{j}")
                if e.size != first.size:
                    raise ValueError(f"sum {tag}{k}/{j} has {e.size} children, its copy 0 "
                                     f"{first.size}: not a shifted copy")
                group[e] = ids
            next_id += first.size
            j += 1
    return TiedWeights(group)


def rotation_invariant_dgsm(network: Any, shifts: int = 8, rings: int = 21, angles: int = 56):
    """A rotation-invariant copy of a built ``DGSMNetwork`` and its tied groups.

    Every class network ``f_c`` becomes ``1/shifts sum_k f_c`` turned by ``k * angles /
    shifts`` bins (tied weights); the root stays ``sum_c prior_c [Y = c] R_c``.
    Returns ``(DGSMNetwork, TiedWeights)``; train with :func:`fit_tied`.
    """
    from .structure import DGSMNetwork

    built = network.built
    k = len(built.class_names)
    classes = [shifted_mixture(f, rings, angles, shifts, tag=f"rot{c}.")
               for c, f in enumerate(built.class_blocks)]
    prior = np.asarray(built.class_prior, dtype=np.float64)
    prods = [Product([Indicator(network.class_var, c, k, name=f"class={name}"), classes[c]],
                     name=f"class {name}") for c, name in enumerate(built.class_names)]
    root = Sum(prods, prior / prior.sum(), name="root")
    net = spnkit.compile(root)
    ties = tie_groups(net, [f"rot{c}." for c in range(k)], shifts)
    return DGSMNetwork(net, network.class_var, tuple(built.class_names), built), ties


def fit_tied(net: Any, X: np.ndarray, ties: TiedWeights, method: str = "hard_em", *,
             max_iter: int = 100, tol: float = 1e-4, smoothing: float = 1.0,
             initial_count: float = 0.0, accumulate: bool = False, upward: str = "sum",
             weighted: bool = True, init: str | None = None, seed: int | None = None,
             **ignored: Any) -> list[float]:
    """Hard or soft EM with tied weights; returns the mean log-likelihood per iteration.

    The same options as :meth:`spnkit.CompiledSPN.fit` for ``"hard_em"`` /
    ``"soft_em"`` (``smoothing_decay``, ``verbose`` and others are accepted and
    ignored). The E step's counts are pooled over each tied group before the M step.
    """
    if method not in ("hard_em", "soft_em"):
        raise ValueError(f"method: expected 'hard_em' or 'soft_em', got {method!r}")
    ptr = np.asarray(net.sum_edge_ptr)
    if init in ("random", "uniform"):
        rng = np.random.default_rng(seed)
        raw = rng.uniform(0.0, 1.0, ptr[-1]) if init == "random" else np.ones(ptr[-1])
        net.set_weights(normalize_segments(ties.pool(raw), ptr, 0.0, raw))
    else:
        net.set_weights(ties.tie(net.weights))
    accum: np.ndarray | float = float(initial_count)
    history: list[float] = []
    for _ in range(max_iter):
        stats = e_step(net, X, hard=method == "hard_em", upward=upward, weighted=weighted)
        ll = stats.mean_loglik
        if not math.isfinite(ll):
            raise ValueError(f"training data has zero probability (mean log-likelihood {ll})")
        if history and abs(ll - history[-1]) < tol:
            history.append(ll)
            return history
        history.append(ll)
        pooled = EMStats(stats.n, stats.loglik, ties.pool(stats.edge_counts))
        prior = accum
        if accumulate:
            accum = prior + pooled.edge_counts
        m_step(net, pooled, smoothing=smoothing, prior_counts=prior)
    history.append(float(np.mean(net.log_likelihood(X))))
    return history
