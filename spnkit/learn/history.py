"""Training history and per-iteration callbacks."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Callback", "EarlyStopping", "FitHistory", "IterationInfo"]


class FitHistory(list):
    """Mean training log-likelihood after 0, 1, 2, ... updates.

    ``history[i]`` is the mean log-likelihood per row *before* update ``i``
    (``history[0]`` is the starting point); when training ran to ``max_iter``, the
    last entry is the value after the last update. For discriminative gradient
    training the entries are the mean conditional log-likelihood ``log P(y | x)``.

    Extra attributes: ``method``, ``times`` (seconds of each update, E+M step),
    ``n_iter`` (number of updates done), ``converged`` (stopped on ``tol``),
    ``stopped_by`` (``"tol"``, ``"max_iter"``, ``"callback"`` or ``"interrupt"``),
    ``smoothing`` (value used at each update), ``validation`` (scores from an
    :class:`EarlyStopping` callback, if any).
    """

    def __init__(self, values: Any = (), method: str = "") -> None:
        super().__init__(float(v) for v in values)
        self.method = method
        self.times: list[float] = []
        self.smoothing: list[float] = []
        self.n_iter = 0
        self.converged = False
        self.stopped_by = ""
        self.validation: list[float] = []

    @property
    def final(self) -> float:
        """The last recorded mean log-likelihood."""
        return self[-1] if self else float("nan")

    @property
    def seconds_per_iter(self) -> float:
        """Mean wall time of one update."""
        return float(np.mean(self.times)) if self.times else float("nan")

    def to_dict(self) -> dict:
        """JSON-ready dict (used by checkpoints)."""
        return {
            "values": list(self), "method": self.method, "times": self.times,
            "smoothing": self.smoothing, "n_iter": self.n_iter, "converged": self.converged,
            "stopped_by": self.stopped_by, "validation": self.validation,
        }

    @classmethod
    def from_dict(cls, d: dict) -> FitHistory:
        h = cls(d["values"], d.get("method", ""))
        h.times = list(d.get("times", []))
        h.smoothing = list(d.get("smoothing", []))
        h.n_iter = int(d.get("n_iter", 0))
        h.converged = bool(d.get("converged", False))
        h.stopped_by = d.get("stopped_by", "")
        h.validation = list(d.get("validation", []))
        return h

    def __repr__(self) -> str:
        last = f"{self.final:.4f}" if self else "-"
        return (f"FitHistory(method={self.method!r}, n_iter={self.n_iter}, "
                f"final={last}, converged={self.converged}, stopped_by={self.stopped_by!r})")


@dataclass
class IterationInfo:
    """What a callback receives after each update.

    ``iteration`` is the number of updates done so far, ``loglik`` the mean training
    log-likelihood before this update, ``seconds`` the time of the update,
    ``net`` the (already updated) network and ``history`` the history so far.
    """

    iteration: int
    loglik: float
    seconds: float
    net: Any
    history: FitHistory


Callback = Callable[[IterationInfo], Any]


class EarlyStopping:
    """Stop when a validation score has not improved for ``patience`` updates.

    The score is the mean log-likelihood of the held-out rows ``X_val`` under the
    updated network. With ``restore_best=True`` the parameters of the best-scoring
    update are put back when training stops through this callback (call
    :meth:`restore` yourself otherwise).
    """

    def __init__(
        self,
        X_val: np.ndarray,
        patience: int = 5,
        min_delta: float = 0.0,
        restore_best: bool = True,
    ) -> None:
        if isinstance(patience, bool) or not isinstance(patience, int) or patience < 1:
            raise ValueError(f"patience: expected a positive int, got {patience!r}")
        self.X_val = X_val
        self.patience = patience
        self.min_delta = float(min_delta)
        self.restore_best = restore_best
        self.best = -math.inf
        self.best_state: Any = None
        self.bad = 0
        self.scores: list[float] = []

    def __call__(self, info: IterationInfo) -> bool:
        from ._netops import get_params

        score = float(np.mean(info.net.log_likelihood(self.X_val)))
        self.scores.append(score)
        info.history.validation.append(score)
        if score > self.best + self.min_delta:
            self.best = score
            self.best_state = get_params(info.net)
            self.bad = 0
            return False
        self.bad += 1
        if self.bad >= self.patience:
            if self.restore_best:
                self.restore(info.net)
            return True
        return False

    def restore(self, net: Any) -> None:
        """Put the best parameters seen back into ``net``."""
        from ._netops import set_params

        if self.best_state is not None:
            set_params(net, self.best_state)
