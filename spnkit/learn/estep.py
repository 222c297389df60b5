"""E-step sources: where :func:`spnkit.learn.fit` gets its statistics from.

An E-step source has two methods, both under the network's *current* parameters:

- ``e_step(net, hard, upward, weighted, learn_leaves) -> EMStats`` (summed over all
  training rows);
- ``mean_loglik(net) -> float``;

and optionally ``close()``. :class:`LocalEStep` runs the shared kernels over the
chunks of a local data source; ``spnkit.distributed.ClusterStats`` is the Dask one.
The learning layer knows only this protocol, so it never imports the distributed
layer.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from . import _netops
from .data import DataSource, as_source
from .em import e_step
from .stats import EMStats

__all__ = ["EStepSource", "LocalEStep", "is_estep_source"]


@runtime_checkable
class EStepSource(Protocol):
    def e_step(self, net: Any, hard: bool = False, upward: str = "sum",
               weighted: bool = True, learn_leaves: bool = False) -> EMStats: ...

    def mean_loglik(self, net: Any) -> float: ...


def is_estep_source(obj: Any) -> bool:
    return callable(getattr(obj, "e_step", None)) and callable(getattr(obj, "mean_loglik", None))


class LocalEStep:
    """The E step over a local data source (arrays, chunk lists, ``NpyChunks``...)."""

    def __init__(self, X: DataSource, chunk_size: int | None = None) -> None:
        self.source = as_source(X)
        self.chunk_size = chunk_size
        #: in-memory data: the chunks checked once, then reused every iteration
        self._checked: tuple[Any, list[Any]] | None = None

    def chunks(self, net: Any = None):
        """The data's chunks; for ``net``, checked (in-memory data: once per network)."""
        if net is None:
            return self.source.chunks(self.chunk_size)
        if not self.source.in_memory:
            return (_netops.check_data(net, c) for c in self.source.chunks(self.chunk_size))
        if self._checked is None or self._checked[0] is not net:
            self._checked = (net, [_netops.check_data(net, c)
                                   for c in self.source.chunks(self.chunk_size)])
        return iter(self._checked[1])

    def e_step(self, net: Any, hard: bool = False, upward: str = "sum", weighted: bool = True,
               learn_leaves: bool = False) -> EMStats:
        stats = None
        for chunk in self.chunks(net):
            st = e_step(net, chunk, hard=hard, upward=upward, weighted=weighted,
                        learn_leaves=learn_leaves)
            stats = st if stats is None else stats + st
        if stats is None:
            raise ValueError("X: expected at least one row of training data, got 0 rows")
        return stats

    def mean_loglik(self, net: Any) -> float:
        tot, n = 0.0, 0
        for chunk in self.chunks(net):
            tot += float(np.sum(net.log_likelihood(chunk)))
            n += len(chunk)
        return tot / n

    def close(self) -> None:
        pass
