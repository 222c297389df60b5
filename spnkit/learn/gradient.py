"""Gradients of the log-likelihood w.r.t. log-weights, and the Adam optimiser.

With every sum node's weights a softmax of free parameters ``theta`` (``w = softmax
(theta_k)``), the derivative of ``log S(x)`` is exact and cheap from the derivative
pass: ``d log S / d theta_kc = n_kc(x) - w_kc * sum_c' n_kc'(x)`` where
``n_kc(x) = w_kc S_c(x) (dS(x)/dS_k) / S(x)`` is the expected count of edge (k, c)
that the kernels compute (``net.expected_counts``). The discriminative objective
``log P(y | x) = log S(x, y) - log S(x)`` has the difference of two such gradients.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _netops

__all__ = ["Adam", "log_weight_gradient", "segment_softmax"]


def _segment_sums(v: np.ndarray, ptr: np.ndarray) -> np.ndarray:
    cs = np.concatenate([[0.0], np.cumsum(v)])
    return cs[ptr[1:]] - cs[ptr[:-1]]


def segment_softmax(theta: np.ndarray, ptr: np.ndarray) -> np.ndarray:
    """Softmax of ``theta`` within every segment ``ptr[i]:ptr[i+1]``."""
    lengths = np.diff(ptr)
    mx = np.maximum.reduceat(theta, ptr[:-1])
    e = np.exp(theta - np.repeat(mx, lengths))
    return e / np.repeat(_segment_sums(e, ptr), lengths)


def _softmax_grad(counts: np.ndarray, w: np.ndarray, ptr: np.ndarray) -> np.ndarray:
    return counts - w * np.repeat(_segment_sums(counts, ptr), np.diff(ptr))


def log_weight_gradient(
    net: Any,
    X: np.ndarray,
    objective: str = "generative",
    class_var: int | None = None,
    ptr: np.ndarray | None = None,
) -> tuple[np.ndarray, float]:
    """Mean gradient over the rows of ``X`` w.r.t. the softmax parameters of the weights.

    Returns ``(gradient per sum edge, objective summed over rows)``; the objective is
    ``log S(x)`` (generative) or ``log S(x, y) - log S(x)`` with ``y = x[class_var]``
    (discriminative).
    """
    X = _netops.check_data(net, X)
    if ptr is None:
        ptr = _netops.edge_ptr(net)
    w = _netops.get_weights(net)
    counts, ll, _ = _netops.soft_counts(net, X, False)
    grad = _softmax_grad(counts, w, ptr)
    if objective == "discriminative":
        y = X[:, class_var].astype(np.float64)
        if np.any(np.isnan(y)) or np.any(y < 0):
            raise ValueError(f"class_var {class_var}: every row needs an observed class for "
                             "discriminative training, got missing values")
        Xm = X.copy()
        Xm[:, class_var] = -1
        counts_m, ll_m, _ = _netops.soft_counts(net, Xm, False)
        grad = grad - _softmax_grad(counts_m, w, ptr)
        ll = ll - ll_m
    elif objective != "generative":
        raise ValueError(f"objective: expected 'generative' or 'discriminative', got "
                         f"{objective!r}")
    return grad / len(X), float(ll)


class Adam:
    """Adam (Kingma & Ba) ascending the objective over the softmax parameters.

    The parameters are ``theta = log w``; since the softmax is shift invariant
    they are recovered from the network's weights at every step, so the only
    state is the moment estimates and the step count (saved in checkpoints).
    """

    def __init__(self, m: np.ndarray, v: np.ndarray, t: int, lr: float,
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.m, self.v, self.t = m, v, int(t)
        self.lr, self.betas, self.eps = float(lr), (float(betas[0]), float(betas[1])), eps

    @classmethod
    def for_net(cls, net: Any, lr: float, betas: tuple[float, float] = (0.9, 0.999)) -> Adam:
        n = len(_netops.get_weights(net))
        if not (isinstance(lr, (int, float)) and lr > 0):
            raise ValueError(f"learning_rate: expected a positive float, got {lr!r}")
        if not (0 <= betas[0] < 1 and 0 <= betas[1] < 1):
            raise ValueError(f"betas: expected two floats in [0, 1), got {betas!r}")
        return cls(np.zeros(n), np.zeros(n), 0, lr, betas)

    def step(self, net: Any, grad: np.ndarray, ptr: np.ndarray) -> None:
        """One ascent step on the weights of ``net`` (in place)."""
        b1, b2 = self.betas
        self.t += 1
        self.m = b1 * self.m + (1 - b1) * grad
        self.v = b2 * self.v + (1 - b2) * grad * grad
        mhat = self.m / (1 - b1**self.t)
        vhat = self.v / (1 - b2**self.t)
        with np.errstate(divide="ignore"):
            theta = np.log(_netops.get_weights(net))
        theta = theta + self.lr * mhat / (np.sqrt(vhat) + self.eps)
        _netops.set_weights(net, segment_softmax(theta, ptr))

    def to_state(self) -> dict:
        return {"m": self.m, "v": self.v, "t": self.t, "lr": self.lr,
                "betas": list(self.betas), "eps": self.eps}

    @classmethod
    def from_state(cls, d: dict) -> Adam:
        return cls(np.asarray(d["m"], dtype=np.float64), np.asarray(d["v"], dtype=np.float64),
                   int(d["t"]), float(d["lr"]), tuple(d["betas"]), float(d["eps"]))
