"""Gradients of the log-likelihood w.r.t. log-weights, and the Adam optimiser.

With every sum node's weights a softmax of free parameters ``theta`` (``w = softmax
(theta_k)``), the derivative of ``log S(x)`` is exact and cheap from the derivative
pass: ``d log S / d theta_kc = n_kc(x) - w_kc * sum_c' n_kc'(x)`` where
``n_kc(x) = w_kc S_c(x) (dS(x)/dS_k) / S(x)`` is the expected count of edge (k, c)
that the kernels compute (``net.expected_counts``). The discriminative objective
``log P(y | x) = log S(x, y) - log S(x)`` has the difference of two such gradients,
and the hybrid objective ``log P(x, y) + lam * log P(y | x)`` (optionally with class-
balanced row weights) is ``(1 + lam) log S(x, y) - lam log S(x)``.

Only public :class:`~spnkit.CompiledSPN` queries are used (``expected_counts``,
``weights``, ``set_weights``, ``sum_edge_ptr``, ``log_likelihood``). The log-weights
are kept finite: a step never leaves a weight below ``exp(-LOG_WEIGHT_RANGE)`` times
the largest weight of its sum node, and non-finite gradient entries are dropped.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _netops

__all__ = ["Adam", "LOG_WEIGHT_RANGE", "class_balanced_weights", "fit_hybrid", "hybrid_gradient",
           "hybrid_objective",
           "log_weight_gradient", "segment_softmax"]

#: a weight is never smaller than exp(-LOG_WEIGHT_RANGE) times the largest of its node
LOG_WEIGHT_RANGE = 30.0


def _segment_sums(v: np.ndarray, ptr: np.ndarray) -> np.ndarray:
    if v.size and np.all(np.diff(ptr) > 0):  # per segment, no cancellation across segments
        return np.add.reduceat(v, ptr[:-1])
    cs = np.concatenate([[0.0], np.cumsum(v)])
    return cs[ptr[1:]] - cs[ptr[:-1]]


def segment_softmax(theta: np.ndarray, ptr: np.ndarray) -> np.ndarray:
    """Softmax of ``theta`` within every segment ``ptr[i]:ptr[i+1]``.

    Shifted by each segment's maximum and clipped to ``LOG_WEIGHT_RANGE`` below it, so
    the result is finite and positive for any input (``-inf`` and NaN entries become
    the smallest weight; a segment without any finite entry becomes uniform).
    """
    theta = np.asarray(theta, dtype=np.float64)
    lengths = np.diff(ptr)
    theta = np.where(np.isnan(theta), -np.inf, theta)
    theta = np.minimum(theta, np.finfo(np.float64).max)
    mx = np.maximum.reduceat(theta, ptr[:-1]) if theta.size else np.zeros(0)
    mx = np.where(np.isfinite(mx), mx, 0.0)
    z = np.clip(theta - np.repeat(mx, lengths), -LOG_WEIGHT_RANGE, 0.0)
    e = np.exp(z)
    return e / np.repeat(_segment_sums(e, ptr), lengths)


def _softmax_grad(counts: np.ndarray, w: np.ndarray, ptr: np.ndarray) -> np.ndarray:
    counts = np.nan_to_num(np.asarray(counts, dtype=np.float64), nan=0.0, posinf=0.0,
                           neginf=0.0)
    return counts - w * np.repeat(_segment_sums(counts, ptr), np.diff(ptr))


def _weighted_counts(net: Any, X: np.ndarray, row_weight: np.ndarray | None):
    """(sum_i a_i counts_i, sum_i a_i log S(x_i)) by groups of equal row weight."""
    if row_weight is None:
        return net.expected_counts(X)
    counts, ll = 0.0, 0.0
    for a in np.unique(row_weight):
        rows = row_weight == a
        c, v = net.expected_counts(X[rows])
        counts, ll = counts + a * np.asarray(c), ll + a * v
    return counts, float(ll)


def class_balanced_weights(y: np.ndarray) -> np.ndarray:
    """Row weights ``n / (n_classes * n_y)``: every class weighs the same in a mean."""
    _, inv, cnt = np.unique(y, return_inverse=True, return_counts=True)
    return len(y) / (len(cnt) * cnt[inv].astype(np.float64))


def _masked_class(X: np.ndarray, class_var: int) -> np.ndarray:
    """A copy of ``X`` with the class column missing; every row must have a class."""
    y = X[:, class_var].astype(np.float64)
    if np.any(np.isnan(y)) or np.any(y < 0):
        raise ValueError(f"class_var {class_var}: every row needs an observed class for "
                         "discriminative or hybrid training, got missing values")
    Xm = X.copy()
    Xm[:, class_var] = -1
    return Xm


def hybrid_gradient(
    net: Any,
    X: np.ndarray,
    class_var: int,
    lam: float = 1.0,
    class_balanced: bool = True,
    ptr: np.ndarray | None = None,
) -> tuple[np.ndarray, float]:
    """Gradient of the mean of ``a_i [log P(x_i, y_i) + lam log P(y_i | x_i)]``.

    ``a_i`` are class-balanced weights (see :func:`class_balanced_weights`) or 1.
    Returns ``(gradient per sum edge w.r.t. the softmax parameters, objective mean)``.
    ``lam = 0`` is the generative joint, and dividing by ``lam`` as it grows gives
    the discriminative gradient.
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] == 0:
        raise ValueError(f"X: expected a non-empty 2-D array of rows, got shape {X.shape}")
    if not (np.isfinite(lam) and lam >= 0):
        raise ValueError(f"lam: expected a finite weight >= 0, got {lam!r}")
    if ptr is None:
        ptr = np.asarray(net.sum_edge_ptr, dtype=np.int64)
    Xm = _masked_class(X, class_var)
    a = class_balanced_weights(X[:, class_var]) if class_balanced else None
    w = np.asarray(net.weights, dtype=np.float64)
    c_xy, ll_xy = _weighted_counts(net, X, a)
    grad = (1.0 + lam) * _softmax_grad(c_xy, w, ptr)
    obj = (1.0 + lam) * ll_xy
    if lam > 0:
        c_x, ll_x = _weighted_counts(net, Xm, a)
        grad = grad - lam * _softmax_grad(c_x, w, ptr)
        obj = obj - lam * ll_x
    return grad / len(X), float(obj) / len(X)


def hybrid_objective(net: Any, X: np.ndarray, class_var: int, lam: float = 1.0,
                     class_balanced: bool = True, generative: bool = True) -> float:
    """The mean objective of :func:`hybrid_gradient` (one upward pass per term);
    ``generative=False`` drops the ``log P(x, y)`` term: the (class-balanced) mean
    ``lam * log P(y | x)``."""
    X = np.asarray(X, dtype=np.float64)
    a = class_balanced_weights(X[:, class_var]) if class_balanced else np.ones(len(X))
    ll_xy = net.log_likelihood(X)
    ll_x = net.log_likelihood(_masked_class(X, class_var))
    return float(np.mean(a * (float(generative) * ll_xy + lam * (ll_xy - ll_x))))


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
        counts_m, ll_m, _ = _netops.soft_counts(net, _masked_class(X, class_var), False)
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
        """One ascent step on the weights of ``net`` (in place); non-finite gradient
        entries count as 0, so the weights stay finite."""
        grad = np.nan_to_num(np.asarray(grad, dtype=np.float64), nan=0.0, posinf=0.0,
                             neginf=0.0)
        b1, b2 = self.betas
        self.t += 1
        self.m = b1 * self.m + (1 - b1) * grad
        self.v = b2 * self.v + (1 - b2) * grad * grad
        mhat = self.m / (1 - b1**self.t)
        vhat = self.v / (1 - b2**self.t)
        with np.errstate(divide="ignore"):
            theta = np.log(np.asarray(net.weights, dtype=np.float64))
        net.set_weights(segment_softmax(theta + self.lr * mhat / (np.sqrt(vhat) + self.eps), ptr))

    def to_state(self) -> dict:
        return {"m": self.m, "v": self.v, "t": self.t, "lr": self.lr,
                "betas": list(self.betas), "eps": self.eps}

    @classmethod
    def from_state(cls, d: dict) -> Adam:
        return cls(np.asarray(d["m"], dtype=np.float64), np.asarray(d["v"], dtype=np.float64),
                   int(d["t"]), float(d["lr"]), tuple(d["betas"]), float(d["eps"]))


def fit_hybrid(
    net: Any,
    X: np.ndarray,
    class_var: int,
    *,
    lam: float = 1.0,
    class_balanced: bool = True,
    X_val: np.ndarray | None = None,
    max_epochs: int = 30,
    patience: int = 3,
    learning_rate: float = 0.05,
    batch_size: int = 128,
    seed: int = 0,
    val_score: Any = None,
) -> list[float]:
    """Adam on the hybrid objective (see :func:`hybrid_gradient`), in place.

    With ``X_val``, every epoch ends with a validation score (``val_score(net)`` if
    given, else the hybrid objective on ``X_val``; larger is better); training stops
    after ``patience`` epochs without a new best, and the best weights are kept.
    Returns the per-epoch validation scores (or training objectives without
    ``X_val``), starting with the score before the first epoch.
    """
    X = np.asarray(X, dtype=np.float64)
    ptr = np.asarray(net.sum_edge_ptr, dtype=np.int64)
    rng = np.random.default_rng(seed)
    opt = Adam.for_net(net, learning_rate)

    def score() -> float:
        if X_val is None:
            return hybrid_objective(net, X, class_var, lam, class_balanced)
        if val_score is not None:
            return float(val_score(net))
        return hybrid_objective(net, X_val, class_var, lam, class_balanced)

    history = [score()]
    best, best_w, stale = history[0], np.array(net.weights, dtype=np.float64), 0
    for _ in range(int(max_epochs)):
        order = rng.permutation(len(X))
        for lo in range(0, len(X), int(batch_size)):
            grad, _ = hybrid_gradient(net, X[order[lo:lo + batch_size]], class_var, lam,
                                      class_balanced, ptr)
            opt.step(net, grad, ptr)
        history.append(score())
        if history[-1] > best:
            best, best_w, stale = history[-1], np.array(net.weights, dtype=np.float64), 0
        else:
            stale += 1
            if X_val is not None and stale >= patience:
                break
    if X_val is not None:
        net.set_weights(best_w)
    return history
