"""Soft-EM pieces of mixtures of factorised components over one-hot cells.

Shared by the bagged mixture (:mod:`spnkit_dgsm.mixture`) and the local patterns
(:mod:`spnkit_dgsm.patterns`), whose outer cells are the same per-cell factors.
"""

from __future__ import annotations

import numpy as np

from .geometry import N_STATES

__all__ = ["component_log_likelihood", "factorised_m_step", "missing_cells", "one_hot",
           "stopped"]


def one_hot(grids: np.ndarray, n_states: int = N_STATES) -> np.ndarray:
    """(N, ...) integer states -> (N, cells * n_states) float32; -1 (missing) -> all 0.

    A missing cell adds 0 to ``X @ log theta``: it is summed out (its states'
    probabilities sum to 1).
    """
    flat = np.asarray(grids).reshape(len(grids), -1)
    return (flat[..., None] == np.arange(n_states)).astype(np.float32).reshape(len(flat), -1)


def missing_cells(X: np.ndarray, n_states: int = N_STATES) -> np.ndarray | None:
    """(N, cells) float32 mask of the missing cells of one-hot rows, or None if none is."""
    miss = X.reshape(len(X), -1, n_states).sum(axis=-1) == 0
    return miss.astype(np.float32) if miss.any() else None


def factorised_m_step(X: np.ndarray, resp: np.ndarray, n_states: int, smoothing: float,
            log_theta: np.ndarray | None = None,
            missing: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(log weights, log theta) from responsibilities (N, K); Dirichlet ``smoothing`` on
    every sum, as spnkit's M step (counts + smoothing, normalised). A missing cell
    (all-zero one-hot) counts its states in proportion to the current ``log_theta``
    (its posterior given the component), as the soft-EM expected counts do."""
    k = resp.shape[1]
    counts = (resp.T @ X).astype(np.float64).reshape(k, -1, n_states)
    if log_theta is not None and missing is not None:
        counts += (resp.T @ missing).astype(np.float64)[..., None] * np.exp(log_theta)
    counts += smoothing
    log_theta = np.log(counts / counts.sum(axis=-1, keepdims=True))
    w = resp.sum(axis=0, dtype=np.float64) + smoothing
    return np.log(w / w.sum()), log_theta


def component_log_likelihood(X: np.ndarray, log_weights: np.ndarray,
                             log_theta: np.ndarray) -> np.ndarray:
    """log w_k + log P(x | k): (N, K) for one-hot rows ``X`` (:func:`one_hot`)."""
    k = log_theta.shape[0]
    return X @ log_theta.reshape(k, -1).T.astype(np.float32) + log_weights


def stopped(history: list[float], tol: float) -> bool:
    """EM's stopping rule: the mean log-likelihood per row moved less than ``tol``."""
    return len(history) > 1 and abs(history[-1] - history[-2]) < tol
