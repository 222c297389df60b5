"""Additive sufficient statistics of one E step (summable over chunks and workers)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["EMStats"]


@dataclass
class EMStats:
    """Statistics gathered by an E step over some rows of data.

    All fields are additive: the statistics of the union of two data sets are the
    sum of their statistics (``a + b``), so an E step can be mapped over chunks or
    workers and reduced.

    Attributes:
        n: number of rows seen.
        loglik: sum over rows of the log-likelihood under the parameters the
            statistics were computed with (the quantity EM reports and stops on).
        edge_counts: one float per sum edge, in the order of ``net.weights``:
            expected (soft EM) or hard (hard EM) number of rows using that edge.
        leaf: leaf statistics keyed ``"<leaf kind>:<name>"`` (see
            ``spnkit.learn.leaves``), e.g. ``"categorical:counts"`` (leaves, states)
            and ``"gaussian:moments"`` (leaves, 3) sums of r, r*x, r*x**2.
    """

    n: int
    loglik: float
    edge_counts: np.ndarray
    leaf: dict[str, np.ndarray] = field(default_factory=dict)

    def __add__(self, other: EMStats) -> EMStats:
        if not isinstance(other, EMStats):
            return NotImplemented
        if other.edge_counts.shape != self.edge_counts.shape:
            raise ValueError(
                f"cannot add EM statistics of different networks: {self.edge_counts.shape[0]} "
                f"edges vs {other.edge_counts.shape[0]}"
            )
        leaf = {k: v.copy() for k, v in self.leaf.items()}
        for k, v in other.leaf.items():
            leaf[k] = leaf[k] + v if k in leaf else v.copy()
        return EMStats(
            self.n + other.n,
            self.loglik + other.loglik,
            self.edge_counts + other.edge_counts,
            leaf,
        )

    def __radd__(self, other: object) -> EMStats:
        if other == 0:  # lets builtin sum() reduce a list of statistics
            return self
        return NotImplemented

    @property
    def mean_loglik(self) -> float:
        """Mean log-likelihood per row."""
        return self.loglik / self.n if self.n else float("nan")

    def to_dict(self) -> dict[str, np.ndarray]:
        """Flat dict of arrays (for npz files or sending between processes)."""
        out = {
            "n": np.array(self.n, dtype=np.int64),
            "loglik": np.array(self.loglik, dtype=np.float64),
            "edge_counts": self.edge_counts,
        }
        for k, v in self.leaf.items():
            out["leaf_" + k] = v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, np.ndarray]) -> EMStats:
        """Inverse of :meth:`to_dict`."""
        leaf = {k[5:]: np.asarray(v) for k, v in d.items() if k.startswith("leaf_")}
        return cls(int(d["n"]), float(d["loglik"]), np.asarray(d["edge_counts"]), leaf)
