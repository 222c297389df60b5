"""The parameters of a compiled network (``CompiledSPN.params``, issue 12 item 2).

A :class:`Parameters` holds the sum weights, the leaf tables and everything the
kernels derive from them (log weights, float32 weights with per-node weight sums,
the state tables of table leaves). It is immutable: every array is read-only and
``set_weights`` / ``set_leaf_params`` build a new object and swap one reference
(copy-on-write). A query reads ``net.params`` once and uses that snapshot
throughout, so a concurrent ``set_weights`` never gives it a mix of old and new
parameters, and copies of a network share one ``Parameters`` safely.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from .kernels.scaled import weight_sums
from .layout import Layout

__all__ = ["LeafTable", "Parameters", "checked_weights"]


def _frozen(a: Any) -> np.ndarray:
    """A read-only C-contiguous copy of ``a`` (never a view of the caller's array)."""
    out = np.array(a, order="C", copy=True)
    out.setflags(write=False)
    return out


class LeafTable:
    """All leaves of one (non-indicator) leaf type: columns ``col0 .. col0 + size`` of
    the leaf tables; ``params`` are the type's packed parameters (read-only)."""

    __slots__ = ("cls", "col0", "names", "nodes", "params", "vars")

    def __init__(self, cls: type, col0: int, nodes: np.ndarray, vars_: np.ndarray,
                 params: dict[str, np.ndarray], names: Sequence[str | None]) -> None:
        self.cls = cls
        self.col0 = int(col0)
        self.nodes = _frozen(np.asarray(nodes, dtype=np.int64))
        self.vars = _frozen(np.asarray(vars_, dtype=np.int64))
        self.params = MappingProxyType({k: _frozen(v) for k, v in params.items()})
        self.names = tuple(names)

    @property
    def size(self) -> int:
        return int(self.vars.shape[0])

    def with_params(self, params: dict[str, np.ndarray]) -> LeafTable:
        """The same leaves with new packed parameters (copied, read-only)."""
        return LeafTable(self.cls, self.col0, self.nodes, self.vars, params, self.names)

    def __reduce__(self):
        return (LeafTable, (self.cls, self.col0, self.nodes, self.vars, dict(self.params),
                            self.names))


class Parameters:
    """Sum weights, leaf tables and their derived kernel arrays (immutable)."""

    __slots__ = ("gtab", "log_weights", "lp_skip", "ltab", "ltab_max", "tables", "weights",
                 "wlin")

    #: one weight per sum edge (float64, per sum node in compiled order)
    weights: np.ndarray
    #: log weight per edge, aligned with ``layout.child_idx`` (0 for product edges)
    log_weights: np.ndarray
    #: float32 weight per edge, then every node's weight sum as the scaled kernel
    #: evaluates it (``wlin[E + node]``, see ``kernels.scaled.weight_sums``)
    wlin: np.ndarray
    tables: tuple[LeafTable, ...]
    #: linear state tables of the table leaves (``Leaf.state_table``):
    #: ``ltab[col, state]``, ``ltab_max[col]`` (max over states), ``gtab[g]`` (leaf
    #: group ``g`` is all table leaves: evaluated in the kernel, no log_prob)
    ltab: np.ndarray
    ltab_max: np.ndarray
    gtab: np.ndarray
    #: leaf kinds the scaled kernels evaluate themselves (no log_prob needed)
    lp_skip: frozenset[str]

    def __init__(self, **fields: Any) -> None:
        for k in self.__slots__:
            object.__setattr__(self, k, fields[k])

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError(f"Parameters are immutable (tried to set {key!r}); use "
                             "CompiledSPN.set_weights / set_leaf_params")

    def __reduce__(self):
        return (_restore, ({k: getattr(self, k) for k in self.__slots__},))

    @classmethod
    def build(cls, layout: Layout, weights: np.ndarray,
              tables: Sequence[LeafTable]) -> Parameters:
        """Parameters from sum weights (already checked and normalised) and leaf tables."""
        tables = tuple(tables)
        return cls(**_weight_arrays(layout, weights), tables=tables,
                   **_state_tables(layout, tables))

    def with_weights(self, layout: Layout, weights: np.ndarray) -> Parameters:
        """A copy with new sum weights (checked by the caller); leaf tables shared."""
        keep = {k: getattr(self, k) for k in ("tables", "ltab", "ltab_max", "gtab", "lp_skip")}
        return Parameters(**_weight_arrays(layout, weights), **keep)

    def with_table(self, layout: Layout, index: int, table: LeafTable) -> Parameters:
        """A copy whose leaf table ``index`` is replaced; weights shared."""
        tables = self.tables[:index] + (table,) + self.tables[index + 1:]
        keep = {k: getattr(self, k) for k in ("weights", "log_weights", "wlin")}
        return Parameters(**keep, tables=tables, **_state_tables(layout, tables))

    @property
    def num_leaf_params(self) -> int:
        """Number of float leaf parameters (integer arrays, e.g. state counts, excluded)."""
        return sum(int(np.prod(v.shape)) for tb in self.tables for v in tb.params.values()
                   if v.dtype.kind == "f")


def _restore(fields: dict[str, Any]) -> Parameters:
    # (pickle does not keep the read-only flag; the kernels are typed on it)
    for v in fields.values():
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    return Parameters(**fields)


def _weight_arrays(layout: Layout, w: np.ndarray) -> dict[str, np.ndarray]:
    E = layout.child_idx.shape[0]
    weights = _frozen(np.asarray(w, dtype=np.float64))
    logw = np.zeros(E, dtype=np.float64)
    with np.errstate(divide="ignore"):
        logw[layout.sum_edge_pos] = np.log(weights)
    wlin = np.ones(E + layout.num_nodes, dtype=np.float32)
    wlin[layout.sum_edge_pos] = weights
    weight_sums(layout.child_ptr, layout.kind, wlin)
    logw.setflags(write=False)
    wlin.setflags(write=False)
    return {"weights": weights, "log_weights": logw, "wlin": wlin}


def _state_tables(layout: Layout, tables: tuple[LeafTable, ...]) -> dict[str, Any]:
    width = max([int(k) for k in layout.num_states] + [1])
    ng = max(layout.num_generic, 1)
    ltab = np.zeros((ng, width), dtype=np.float64)
    is_tab = np.zeros(ng, dtype=bool)
    for tb in tables:
        if tb.cls.value_type != "categorical":
            continue
        t = tb.cls.state_table(tb.params)
        if t is None:
            continue
        t = np.asarray(t, dtype=np.float64)
        k = min(t.shape[1], width)
        ltab[tb.col0:tb.col0 + tb.size, :k] = t[:, :k]
        is_tab[tb.col0:tb.col0 + tb.size] = True
    gtab = np.zeros(layout.num_groups, dtype=np.int8)
    for g in np.flatnonzero(layout.group_kind == 1):
        n0, n1 = int(layout.group_ptr[g]), int(layout.group_ptr[g + 1])
        gtab[g] = bool(np.all(is_tab[layout.leaf_col[n0:n1]]))
    skip = set()
    for tb in tables:
        cols = np.arange(tb.col0, tb.col0 + tb.size)
        if is_tab[cols].all() and np.all(gtab[layout.node_grp[tb.nodes]] == 1):
            skip.add(tb.cls.kind)
    ltab_max = ltab.max(axis=1)
    for a in (ltab, ltab_max, gtab):
        a.setflags(write=False)
    return {"ltab": ltab, "ltab_max": ltab_max, "gtab": gtab, "lp_skip": frozenset(skip)}


def checked_weights(layout: Layout, w: np.ndarray, normalize: bool) -> np.ndarray:
    """``w`` (one weight per sum edge) checked for ``set_weights`` and normalised per
    sum node (``normalize=False``: taken as given, the totals must be 1 within 1e-6)."""
    w = np.asarray(w, dtype=np.float64)
    n = int(layout.sum_edge_pos.size)
    if w.shape != (n,):
        raise ValueError(
            f"set_weights: expected {n} weights (one per sum edge), got shape {w.shape}"
        )
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        bad = int(np.flatnonzero(~np.isfinite(w) | (w < 0))[0])
        raise ValueError(
            f"set_weights: weights must be finite and non-negative, weight {bad} is {w[bad]}"
        )
    sptr = layout.sum_edge_ptr
    totals = np.add.reduceat(w, sptr[:-1]) if w.size else np.zeros(0)
    if np.any(totals <= 0):
        i = int(np.flatnonzero(totals <= 0)[0])
        raise ValueError(
            f"set_weights: sum node {int(layout.sum_nodes[i])} has weights summing to 0"
        )
    if normalize:
        return w / np.repeat(totals, np.diff(sptr))
    if np.any(np.abs(totals - 1.0) > 1e-6):
        i = int(np.flatnonzero(np.abs(totals - 1.0) > 1e-6)[0])
        raise ValueError(f"set_weights(normalize=False): sum node {int(layout.sum_nodes[i])} "
                         f"has weights summing to {totals[i]:.9g}, expected 1")
    return w
