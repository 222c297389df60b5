"""Additive smoothing (a symmetric Dirichlet prior) and its decay over iterations.

The M step sets the weights of a sum node proportional to ``counts + s_t`` where
``s_t`` is the smoothing at iteration ``t`` (0-based). Adding ``s`` to every count
is the MAP estimate under a symmetric Dirichlet prior with concentration ``s + 1``;
``s = 0`` is plain maximum likelihood.

Decay schedules (``decay = 0`` keeps ``s`` constant):

- ``"inverse"``:     ``s_t = max(s / (1 + decay * t), minimum)``
- ``"exponential"``: ``s_t = max(s * exp(-decay * t), minimum)`` (the DGSM authors'
  code decayed the smoothing with the iteration number in this spirit)
- ``"none"``:        ``s_t = s``
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["DECAY_KINDS", "normalize_segments", "smoothing_at"]

DECAY_KINDS = ("inverse", "exponential", "none")


def check_smoothing(smoothing: float, decay: float, kind: str, minimum: float) -> None:
    """Raise a clear ValueError for a bad smoothing configuration."""
    for name, v in (("smoothing", smoothing), ("smoothing_decay", decay),
                    ("smoothing_min", minimum)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise TypeError(f"{name}: expected a non-negative float, got {v!r}")
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name}: expected a finite non-negative float, got {v!r}")
    if kind not in DECAY_KINDS:
        raise ValueError(f"smoothing_schedule: expected one of {DECAY_KINDS}, got {kind!r}")


def smoothing_at(
    iteration: int,
    smoothing: float,
    decay: float = 0.0,
    kind: str = "inverse",
    minimum: float = 0.0,
) -> float:
    """Smoothing value used by the M step of ``iteration`` (0-based)."""
    if kind == "none" or decay == 0.0:
        return float(smoothing)
    if kind == "inverse":
        s = smoothing / (1.0 + decay * iteration)
    else:
        s = smoothing * math.exp(-decay * iteration)
    return float(max(s, minimum))


def normalize_segments(
    counts: np.ndarray, ptr: np.ndarray, smoothing: float, old: np.ndarray | None = None
) -> np.ndarray:
    """Per segment ``ptr[i]:ptr[i+1]`` return ``(counts + smoothing) / total``.

    A segment whose total is zero (a sum node no row reached, with no smoothing)
    keeps its ``old`` values (uniform if ``old`` is None).
    """
    c = np.asarray(counts, dtype=np.float64) + smoothing
    ptr = np.asarray(ptr, dtype=np.int64)
    lengths = np.diff(ptr)
    if c.size == 0:
        return c
    totals = np.add.reduceat(c, ptr[:-1]) if lengths.min() > 0 else _segment_sums(c, ptr)
    per_edge_total = np.repeat(totals, lengths)
    out = np.empty_like(c)
    ok = per_edge_total > 0
    out[ok] = c[ok] / per_edge_total[ok]
    if not ok.all():
        if old is None:
            out[~ok] = np.repeat(1.0 / np.maximum(lengths, 1), lengths)[~ok]
        else:
            out[~ok] = np.asarray(old, dtype=np.float64)[~ok]
    return out


def _segment_sums(c: np.ndarray, ptr: np.ndarray) -> np.ndarray:
    cs = np.concatenate([[0.0], np.cumsum(c)])
    return cs[ptr[1:]] - cs[ptr[:-1]]
