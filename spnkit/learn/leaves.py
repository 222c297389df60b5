"""Leaf parameter learning in EM (categorical, Bernoulli, Gaussian leaves).

The E step gathers, per leaf type, the responsibility-weighted sufficient
statistics of the leaf protocol (``Leaf.suff_stats``; missing values excluded,
which is exact EM because a marginalised leaf contributes a constant 1):
categorical/Bernoulli state counts and Gaussian moments (sum r, sum r x,
sum r x^2). The M step below turns them into parameters:

- Categorical: ``probs = (counts + s) / (total + K s)`` with ``s`` the leaf smoothing;
- Bernoulli: ``p = (c1 + s) / (c0 + c1 + 2 s)``;
- Gaussian: ``mean = sum r x / sum r``, ``var = max(sum r x^2 / sum r - mean^2, var_floor)``.

A leaf no row reached keeps its parameters. Indicator leaves have none. A
plugin leaf type may define ``m_step(params, stats, smoothing, var_floor) -> params``
to be learnt too; otherwise it is left as is.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _netops

__all__ = ["leaf_m_step", "update_leaf_params"]


def update_leaf_params(
    kind: str, cls: type, params: dict[str, np.ndarray], stats: dict[str, np.ndarray],
    smoothing: float, var_floor: float,
) -> dict[str, np.ndarray] | None:
    """New parameters of one leaf group from its statistics (None: nothing to learn)."""
    if kind == "categorical":
        counts = stats["counts"]
        k = params["num_states"]
        valid = np.arange(counts.shape[1])[None, :] < k[:, None]
        c = np.where(valid, counts + smoothing, 0.0)
        tot = c.sum(axis=1, keepdims=True)
        probs = np.where(tot > 0, c / np.where(tot > 0, tot, 1.0), params["probs"])
        return dict(params, probs=probs)
    if kind == "bernoulli":
        counts = stats["counts"]
        c1, tot = counts[:, 1] + smoothing, counts.sum(axis=1) + 2 * smoothing
        p = np.where(tot > 0, c1 / np.where(tot > 0, tot, 1.0), params["p"])
        return dict(params, p=p)
    if kind == "gaussian":
        r, sx, sxx = stats["moments"].T
        ok = r > 1e-12
        rs = np.where(ok, r, 1.0)
        mean = np.where(ok, sx / rs, params["mean"])
        var = np.where(ok, sxx / rs - mean * mean, params["std"] ** 2)
        std = np.sqrt(np.maximum(var, var_floor))
        return dict(params, mean=mean, std=std)
    m_step = getattr(cls, "m_step", None)
    if m_step is not None:
        return m_step(params, stats, smoothing, var_floor)
    return None


def leaf_m_step(net: Any, leaf_stats: dict[str, np.ndarray], smoothing: float,
                var_floor: float) -> None:
    """Update every learnable leaf group of ``net`` in place from E-step statistics.

    ``leaf_stats`` keys are ``"<leaf kind>:<statistic name>"``.
    """
    for kind, cls, params in _netops.leaf_groups(net):
        prefix = f"{kind}:"
        st = {k[len(prefix):]: v for k, v in leaf_stats.items() if k.startswith(prefix)}
        if not st:
            continue
        new = update_leaf_params(kind, cls, params, st, smoothing, var_floor)
        if new is not None:
            _netops.set_leaf_params(net, kind, new)
