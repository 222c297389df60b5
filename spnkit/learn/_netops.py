"""The thin layer between the learning algorithms and the compiled network.

Every call learning makes on a network goes through here, so the algorithms
stay independent of the compiled layout: flat per-edge weights with per-sum
edge ranges, the E-step kernels (expected counts, MPE counts) and leaf groups.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "check_data",
    "edge_ptr",
    "get_params",
    "get_weights",
    "hard_counts",
    "init_params",
    "leaf_groups",
    "num_vars",
    "set_leaf_params",
    "set_params",
    "set_weights",
    "soft_counts",
]


def num_vars(net: Any) -> int:
    return int(net.num_vars)


def check_data(net: Any, X: Any) -> np.ndarray:
    """2-D float array with the network's number of columns (clear errors otherwise)."""
    arr = np.asarray(X)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number)
                                   or arr.dtype == bool):
        raise TypeError(f"X: expected a numeric array of shape (n, {num_vars(net)}), got "
                        f"dtype {arr.dtype}")
    if arr.ndim != 2:
        raise ValueError(f"X: expected a 2-D array of shape (n, {num_vars(net)}), got shape "
                         f"{arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError("X: expected at least one row of training data, got 0 rows")
    if arr.shape[1] != num_vars(net):
        raise ValueError(f"X: expected {num_vars(net)} columns (one per variable), got "
                         f"{arr.shape[1]}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def edge_ptr(net: Any) -> np.ndarray:
    """``ptr`` such that sum node i owns ``weights[ptr[i]:ptr[i+1]]``."""
    return np.asarray(net.edge_ptr, dtype=np.int64)


def get_weights(net: Any) -> np.ndarray:
    """Flat linear weights of all sum edges (a copy)."""
    return np.array(net.weights, dtype=np.float64)


def set_weights(net: Any, w: np.ndarray) -> None:
    net.set_weights(np.asarray(w, dtype=np.float64))


def soft_counts(net: Any, X: np.ndarray, learn_leaves: bool):
    """(expected edge counts summed over rows, total log-likelihood, leaf stats)."""
    if learn_leaves:
        counts, ll, leaf = net.expected_counts(X, leaf_stats=True)
        return counts, ll, _flatten_leaf_stats(leaf)
    counts, ll = net.expected_counts(X)
    return counts, ll, {}


def hard_counts(net: Any, X: np.ndarray, upward: str, weighted: bool, learn_leaves: bool):
    """(hard edge counts, total log-likelihood, leaf stats) of one hard E step."""
    kw = {"upward": upward, "weighted": weighted}
    if learn_leaves:
        out = net.mpe_counts(X, leaf_stats=True, **kw)
    else:
        out = net.mpe_counts(X, **kw)
    leaf: dict = {}
    ll = None
    if isinstance(out, tuple):
        counts = out[0]
        if len(out) > 1:
            ll = out[1]
        if len(out) > 2:
            leaf = _flatten_leaf_stats(out[2])
    else:
        counts = out
    if ll is None or upward != "sum":
        ll = float(np.sum(net.log_likelihood(X)))
    return counts, float(ll), leaf


def _flatten_leaf_stats(leaf: Any) -> dict[str, np.ndarray]:
    """Leaf statistics as ``{"<group>:<name>": array}`` (from a list of dicts per group)."""
    if isinstance(leaf, dict):
        return {str(k): np.asarray(v) for k, v in leaf.items()}
    out = {}
    for gi, st in enumerate(leaf):
        for k, v in (st or {}).items():
            out[f"{gi}:{k}"] = np.asarray(v)
    return out


def leaf_groups(net: Any) -> list[tuple[str, type, dict[str, np.ndarray]]]:
    """``(kind, leaf class, packed parameters)`` for every leaf group of the network."""
    groups = getattr(net, "leaf_groups", None)
    if groups is None:
        return []
    out = []
    for g in groups:
        out.append((g.kind, g.cls, {k: np.asarray(v) for k, v in g.params.items()}))
    return out


def set_leaf_params(net: Any, group: int, params: dict[str, np.ndarray]) -> None:
    net.set_leaf_params(group, params)


def get_params(net: Any) -> dict[str, np.ndarray]:
    """All learnable parameters as a flat dict of arrays (a copy)."""
    out = {"weights": get_weights(net)}
    for gi, (_, _, params) in enumerate(leaf_groups(net)):
        for k, v in params.items():
            out[f"leaf{gi}_{k}"] = np.array(v)
    return out


def set_params(net: Any, params: dict[str, np.ndarray]) -> None:
    """Inverse of :func:`get_params`."""
    w = np.asarray(params["weights"], dtype=np.float64)
    if w.shape != get_weights(net).shape:
        raise ValueError(f"parameters: expected {get_weights(net).size} weights, got {w.size}")
    set_weights(net, w)
    for gi, (_, _, old) in enumerate(leaf_groups(net)):
        new = {k: np.asarray(params[f"leaf{gi}_{k}"]) for k in old
               if f"leaf{gi}_{k}" in params}
        if new:
            set_leaf_params(net, gi, dict(old, **new))


def init_params(net: Any, init: str, rng: np.random.Generator, learn_leaves: bool) -> None:
    """Reset weights to uniform, or to uniform(0, 1) draws normalised (``"random"``).

    With ``learn_leaves`` and ``"random"``, categorical/Bernoulli leaves get random
    probabilities (Dirichlet(2)) and Gaussian means a jitter of one std, so that
    identical components can separate.
    """
    ptr = edge_ptr(net)
    lengths = np.diff(ptr)
    if init == "uniform":
        w = np.repeat(1.0 / lengths, lengths)
    else:
        u = rng.uniform(0.0, 1.0, ptr[-1])
        u = np.maximum(u, 1e-12)
        tot = np.add.reduceat(u, ptr[:-1]) if len(u) else u
        w = u / np.repeat(tot, lengths)
    set_weights(net, w)
    if init != "random" or not learn_leaves:
        return
    for gi, (kind, _, params) in enumerate(leaf_groups(net)):
        if kind == "categorical":
            k = params["num_states"]
            probs = np.zeros_like(params["probs"])
            for j, kj in enumerate(k):
                probs[j, :kj] = rng.dirichlet(np.full(int(kj), 2.0))
            set_leaf_params(net, gi, dict(params, probs=probs))
        elif kind == "bernoulli":
            set_leaf_params(net, gi, dict(params, p=rng.uniform(0.2, 0.8, params["p"].shape)))
        elif kind == "gaussian":
            mean = params["mean"] + params["std"] * rng.standard_normal(params["mean"].shape)
            set_leaf_params(net, gi, dict(params, mean=mean))
