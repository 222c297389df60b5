"""The E step and M step shared by hard and soft EM (pure functions over a network).

``e_step(net, X_chunk, ...)`` returns additive :class:`EMStats`; summing the
statistics of all chunks and calling ``m_step(net, stats, ...)`` is one EM
iteration. Because the statistics are additive, the E step can be mapped over
chunks or workers (Dask) and reduced with ``+``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _netops
from .smoothing import normalize_segments
from .stats import EMStats

__all__ = ["UPWARD_KINDS", "e_step", "m_step"]

UPWARD_KINDS = ("sum", "max")


def e_step(
    net: Any,
    X: np.ndarray,
    hard: bool = False,
    upward: str = "sum",
    weighted: bool = True,
    learn_leaves: bool = False,
) -> EMStats:
    """Statistics of one E step over the rows ``X`` (missing values allowed).

    Soft (``hard=False``): exact expected counts of every sum edge from the
    derivative pass, ``sum_x w_kc S_c(x) dS(x)/dS_k / S(x)``.

    Hard (``hard=True``): one MPE-style pass per row, upward with sums
    (``upward="sum"``, the DGSM paper's best) or maxes (``"max"``, Poon & Domingos),
    then downward from the root choosing at each reached sum node the child with
    the largest ``w_c * S_c`` (or ``S_c`` when ``weighted=False``); each row adds 1
    to every chosen edge (counted per node, not per path).

    ``learn_leaves=True`` also gathers leaf statistics (see :mod:`spnkit.learn.leaves`).
    ``loglik`` is always the true log-likelihood (sum upward) of the rows.
    """
    X = _netops.check_data(net, X)
    if hard:
        if upward not in UPWARD_KINDS:
            raise ValueError(f"upward: expected one of {UPWARD_KINDS}, got {upward!r}")
        counts, ll, leaf = _netops.hard_counts(net, X, upward, weighted, learn_leaves)
    else:
        counts, ll, leaf = _netops.soft_counts(net, X, learn_leaves)
    return EMStats(len(X), float(ll), np.asarray(counts, dtype=np.float64), leaf)


def m_step(
    net: Any,
    stats: EMStats,
    smoothing: float = 0.0,
    prior_counts: np.ndarray | float = 0.0,
    leaf_smoothing: float | None = None,
    var_floor: float = 1e-6,
) -> None:
    """Set the weights (and leaf parameters if ``stats`` has leaf statistics) in place.

    Each sum node's weights become ``(prior_counts + edge_counts + smoothing)``
    normalised over its children; a node no row reached and with nothing to
    smooth keeps its weights. ``prior_counts`` carries hard EM's initial/accumulated
    counts. Leaves: see :func:`spnkit.learn.leaves.leaf_m_step`.
    """
    from .leaves import leaf_m_step

    ptr = _netops.edge_ptr(net)
    old = _netops.get_weights(net)
    counts = stats.edge_counts + prior_counts
    _netops.set_weights(net, normalize_segments(counts, ptr, smoothing, old))
    if stats.leaf:
        leaf_m_step(net, stats.leaf, smoothing if leaf_smoothing is None else leaf_smoothing,
                    var_floor)
