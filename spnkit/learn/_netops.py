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


def check_data(net: Any, X: Any) -> Any:
    """``X`` checked by the network's own checks, plus: not empty.

    A network with ``prepare`` (``CompiledSPN``) returns checked rows its queries
    take without checking again (``spnkit.CheckedData``, already checked rows pass
    straight through); others a validated float64 copy.
    """
    arr = np.asarray(X)
    if arr.ndim == 2 and arr.shape[0] == 0:
        raise ValueError("X: expected at least one row of training data, got 0 rows")
    prepare = getattr(net, "prepare", None)
    return prepare(X) if prepare is not None else net.check_data(arr)


def edge_ptr(net: Any) -> np.ndarray:
    """``ptr`` such that sum node i owns ``weights[ptr[i]:ptr[i+1]]``."""
    ptr = getattr(net, "sum_edge_ptr", None)
    if ptr is None:
        ptr = net.edge_ptr
    return np.asarray(ptr, dtype=np.int64)


def get_weights(net: Any) -> np.ndarray:
    """Flat linear weights of all sum edges (a copy)."""
    return np.array(net.weights, dtype=np.float64)


def set_weights(net: Any, w: np.ndarray) -> None:
    net.set_weights(np.asarray(w, dtype=np.float64))


def soft_counts(net: Any, X: np.ndarray, learn_leaves: bool):
    """(expected edge counts summed over rows, total log-likelihood, leaf stats)."""
    if hasattr(net, "soft_em_statistics"):
        # the network's own backward pass (spnkit.kernels.flow): the counts of
        # net.expected_counts, on the scaled upward pass of net.log_likelihood
        counts, ll, resp = net.soft_em_statistics(X, learn_leaves and _has_leaves(net))
        leaf = _stats_from_resp(net, X, resp) if resp is not None else {}
        return counts, float(np.sum(ll)), leaf
    counts, ll = net.expected_counts(X)
    leaf = _leaf_stats(net, X, soft=True) if learn_leaves else {}
    return counts, ll, leaf


def hard_counts(net: Any, X: np.ndarray, upward: str, weighted: bool, learn_leaves: bool):
    """(hard edge counts, total log-likelihood, leaf stats) of one hard E step."""
    if hasattr(net, "hard_em_statistics"):
        # the network's own MPE kernel: the same counts and tie-breaks as net.mpe_counts
        want = learn_leaves and _has_leaves(net)
        counts, val, resp = net.hard_em_statistics(X, upward, weighted, want)
        log_sum = float(np.sum(val))
        leaf = _stats_from_resp(net, X, resp) if resp is not None else {}
    else:
        counts, log_sum = net.mpe_counts(X, upward=upward, weighted=weighted)
        leaf = (_leaf_stats(net, X, soft=False, upward=upward, weighted=weighted)
                if learn_leaves else {})
    ll = log_sum if upward == "sum" else float(np.sum(net.log_likelihood(X)))
    return counts, float(ll), leaf


def _has_leaves(net: Any) -> bool:
    return bool(getattr(net, "leaf_types", None))


def _stats_from_resp(net: Any, X: np.ndarray, resp: np.ndarray) -> dict[str, np.ndarray]:
    """Leaf sufficient statistics from per-leaf responsibilities (columns = leaf_col)."""
    out = {}
    for kind, t in net.leaf_types.items():
        cols = net.leaf_col[t["nodes"]]
        st = t["cls"].suff_stats(X[:, t["vars"]], resp[:, cols], t["params"])
        for k, v in st.items():
            out[f"{kind}:{k}"] = np.asarray(v)
    return out


def _leaf_stats(net: Any, X: np.ndarray, **kw: Any) -> dict[str, np.ndarray]:
    """Leaf statistics flattened to ``{"<kind>:<name>": array}``."""
    if not leaf_groups(net):
        return {}
    stats, _ = net.leaf_stats(X, **kw)
    return {f"{kind}:{k}": np.asarray(v) for kind, st in stats.items() for k, v in st.items()}


def leaf_groups(net: Any) -> list[tuple[str, type, dict[str, np.ndarray]]]:
    """``(kind, leaf class, packed parameters)`` for every non-indicator leaf type."""
    types = getattr(net, "leaf_types", None) or {}
    return [(kind, t["cls"], {k: np.asarray(v) for k, v in t["params"].items()})
            for kind, t in types.items()]


def set_leaf_params(net: Any, kind: str, params: dict[str, np.ndarray]) -> None:
    net.set_leaf_params(kind, params)


def get_params(net: Any) -> dict[str, np.ndarray]:
    """All learnable parameters as a flat dict of arrays (a copy)."""
    out = {"weights": get_weights(net)}
    for kind, _, params in leaf_groups(net):
        for k, v in params.items():
            out[f"leaf.{kind}.{k}"] = np.array(v)
    return out


def set_params(net: Any, params: dict[str, np.ndarray]) -> None:
    """Inverse of :func:`get_params`."""
    w = np.asarray(params["weights"], dtype=np.float64)
    if w.shape != get_weights(net).shape:
        raise ValueError(f"parameters: expected {get_weights(net).size} weights, got {w.size}")
    set_weights(net, w)
    for kind, _, old in leaf_groups(net):
        new = {k: np.asarray(params[f"leaf.{kind}.{k}"]) for k in old
               if f"leaf.{kind}.{k}" in params}
        if new:
            set_leaf_params(net, kind, dict(old, **new))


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
    for kind, _, params in leaf_groups(net):
        gi = kind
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
