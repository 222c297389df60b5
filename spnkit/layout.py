"""The public, immutable layout of a compiled network (``CompiledSPN.layout``).

Every array is built once at compile time (by :mod:`spnkit.build`) and is
read-only; the kernels of :mod:`spnkit.kernels` and of :mod:`spnkit.learn` take their
arguments from here (never from private attributes of ``CompiledSPN``). Parameters
(weights, leaf tables) are not part of the layout: they are a
:class:`spnkit.params.Parameters`, replaced, never written in place (copy-on-write).

Nodes are in compiled order (children before parents, root last), grouped into
scale groups (see :mod:`spnkit.kernels.scaled`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

__all__ = ["Layout", "RowMap", "row_plan"]


class _ReadOnlyArrays:
    """Base of the frozen layout dataclasses: their array fields are read-only, also
    after unpickling (pickle does not keep the flag; the kernels are typed on it)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v.setflags(write=False)

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.__post_init__()


@dataclass(frozen=True)
class RowMap(_ReadOnlyArrays):
    """Where a scaled pass keeps node values and group scales.

    ``row[n]``: the buffer row of node ``n`` (-1: a product computed on the fly by its
    parent sums); ``edge_row[e]`` = ``row[child_idx[e]]``; ``plan``: the one-row pass's
    block plans on these rows (see :func:`row_plan`); ``group_slot[g]``: the scale row
    (and scale-factor row) of group ``g``. The nodes of one group have consecutive rows.
    """

    row: np.ndarray
    edge_row: np.ndarray
    plan: np.ndarray
    num_rows: int
    group_slot: np.ndarray
    num_slots: int


@dataclass(frozen=True)
class Layout(_ReadOnlyArrays):
    #: node kind codes: 0 indicator, 1 other leaf, 2 sum, 3 product
    kind: np.ndarray
    #: CSR children: node n's children are child_idx[child_ptr[n]:child_ptr[n + 1]]
    child_ptr: np.ndarray
    child_idx: np.ndarray
    #: variable / state of leaves (-1 elsewhere); states of indicators (-1 unknown)
    leaf_var: np.ndarray
    leaf_state: np.ndarray
    indicator_states: np.ndarray
    #: column of a non-indicator leaf in the leaf tables (-1 elsewhere)
    leaf_col: np.ndarray
    num_generic: int
    #: scale group of every node; group kinds (0 unit, 1 leaf-variable, 2 sum, 3 product,
    #: 4 product of more than kernels.scaled.LONG_PRODUCT factors, alone in its group)
    node_grp: np.ndarray
    group_kind: np.ndarray
    group_ptr: np.ndarray
    #: input groups of every group: group_in[group_in_ptr[g]:group_in_ptr[g + 1]]
    group_in_ptr: np.ndarray
    group_in: np.ndarray
    #: scale group of every edge's child
    edge_group: np.ndarray
    #: sum nodes, their position (-1 for other nodes), their edges
    sum_nodes: np.ndarray
    sum_pos: np.ndarray
    sum_edge_pos: np.ndarray
    sum_edge_ptr: np.ndarray
    #: index of every edge among the sum edges (-1 for product edges)
    sum_edge_of: np.ndarray
    #: dense sum groups (members share one child list) and the largest one
    dense_groups: np.ndarray
    max_dense: int
    #: blocks of consecutive sums sharing a child list: block_end[first member]
    block_end: np.ndarray
    max_block: int
    max_fanin: int
    #: the scaled kernels' buffers with a row for every stored node and a scale row for
    #: every group, kept to the end of the pass (node values, flows and derivatives)
    rows: RowMap
    #: the same with rows and scale rows reused once nothing reads them any more (the
    #: likelihood, max-product, MPE and hard-EM passes)
    live: RowMap
    #: variables: count, kind per variable (0 unused, 1 categorical, 2 real) and
    #: number of states (-1 for real or unused variables)
    num_vars: int
    var_kinds: np.ndarray
    num_states: np.ndarray
    #: longest path from the root to a leaf (edges)
    depth: int

    @property
    def buffer_row(self) -> np.ndarray:
        """``rows.row``: the buffer row of every node (-1: a product computed on the fly)."""
        return self.rows.row

    @property
    def edge_row(self) -> np.ndarray:
        return self.rows.edge_row

    @property
    def num_rows(self) -> int:
        return self.rows.num_rows

    @property
    def row_plan(self) -> np.ndarray:
        return self.rows.plan

    @property
    def num_nodes(self) -> int:
        return int(self.kind.shape[0])

    @property
    def num_groups(self) -> int:
        return int(self.group_kind.shape[0])

    @property
    def root(self) -> int:
        return self.num_nodes - 1


#: a planned segment of factor count F >= 2 must have at least this many children
#: (shorter ones gather faster); blocks with more segments than children / this stay
#: on the gathering path
_MIN_SEGMENT = 4
#: longest run checked per factor of a segment
_MAX_RUN = 1024


def row_plan(kind: np.ndarray, child_ptr: np.ndarray, child_idx: np.ndarray,
             buffer_row: np.ndarray, edge_row: np.ndarray, node_grp: np.ndarray,
             group_kind: np.ndarray, group_ptr: np.ndarray, group_in_ptr: np.ndarray,
             block_end: np.ndarray) -> np.ndarray:
    """The one-row pass's plan of every sum block (:mod:`spnkit.kernels.row`).

    ``plan[n]`` (n < number of nodes) is -1 or, for the first sum ``n`` of a block
    whose children are runs of cross products of consecutive buffer rows, the offset
    of its plan: the number of segments, then per segment the scale-factor group
    (-1 unless the sum group has several input groups), the factor count ``F`` and
    ``F`` (first buffer row, count) pairs. A segment's children are the products of
    one row from each run, in ``itertools.product`` order (the last factor fastest):
    e.g. the 16 products of two blocks of 4 sums, or a run of stored children
    (``F = 1``). Built at compile time, in numpy.
    """
    N = kind.shape[0]
    plan = [np.full(N, -1, dtype=np.int64)]
    size = N
    for g in np.flatnonzero(group_kind == 2):
        multi = group_in_ptr[g + 1] - group_in_ptr[g] > 1
        n = int(group_ptr[g])
        while n < group_ptr[g + 1]:
            kids = child_idx[child_ptr[n]:child_ptr[n + 1]]
            block = _block_plan(kids, child_ptr, buffer_row, edge_row,
                                node_grp if multi else None)
            if block is not None:
                plan[0][n] = size
                plan.append(block)
                size += block.size
            n = int(block_end[n])
    return np.concatenate(plan)


def _stored_runs(rows, groups):
    """Plan of a block of stored children (plain lists: most such blocks are small,
    where numpy's per-call cost dominates): one segment per run of consecutive rows
    in one scale group, or None if the runs are too short."""
    C = len(rows)
    runs = []
    s = 0
    for j in range(1, C + 1):
        if j == C or rows[j] != rows[j - 1] + 1 or groups[j] != groups[j - 1]:
            runs.append((groups[s], 1, rows[s], j - s))
            s = j
    if len(runs) > 1 and len(runs) * _MIN_SEGMENT > C:
        return None
    return np.array([len(runs)] + [v for r in runs for v in r], dtype=np.int64)


def _block_plan(kids, child_ptr, buffer_row, edge_row, node_grp):
    C = kids.shape[0]
    rows = buffer_row[kids]
    if C == 0 or (rows < 0).any() != (rows < 0).all():
        return None
    groups = node_grp[kids] if node_grp is not None else np.full(C, -1)
    if rows[0] >= 0:
        return _stored_runs(rows.tolist(), groups.tolist())
    # virtual products of stored rows, all with the same number of factors F
    fan = child_ptr[kids + 1] - child_ptr[kids]
    F = int(fan[0])
    if np.any(fan != F):
        return None
    R = edge_row[child_ptr[kids][:, None] + np.arange(F)].astype(np.int64)
    if np.any(R < 0):
        return None
    H = groups.astype(np.int64)
    # the last child of every run along the last factor
    nxt = np.zeros(C, dtype=bool)
    nxt[:-1] = ((R[1:, -1] == R[:-1, -1] + 1) & np.all(R[1:, :-1] == R[:-1, :-1], axis=1)
                & (H[1:] == H[:-1]))
    breaks = np.flatnonzero(~nxt)
    out = []
    j = 0
    while j < C:
        sizes = _segment(R, H, j, int(breaks[np.searchsorted(breaks, j)]) - j + 1)
        L = int(np.prod(sizes))
        if L < _MIN_SEGMENT:
            return None
        out.append([H[j], F] + [v for f in range(F) for v in (R[j, f], sizes[f])])
        j += L
    return np.array([len(out)] + [v for x in out for v in x], dtype=np.int64)


def _segment(R, H, j, run):
    """Sizes of the cross-product segment starting at child ``j`` (``run``: its run
    along the last factor)."""
    C, F = R.shape
    sizes = [1] * F
    sizes[-1] = run
    stride = run
    base = R[j]
    for f in range(F - 2, -1, -1):
        tmax = min((C - j) // stride - 1, _MAX_RUN)
        if tmax <= 0:
            break
        steps = np.arange(1, tmax + 1)
        cand = R[j + stride * steps]
        want = np.broadcast_to(base, cand.shape).copy()
        want[:, f] += steps
        ok = np.all(cand == want, axis=1) & (H[j + stride * steps] == H[j])
        t = 1 + (tmax if ok.all() else int(np.argmin(ok)))
        sizes[f] = t
        stride *= t
    # the whole segment must be the cross product (else: the run alone)
    grid = base + np.stack(np.unravel_index(np.arange(stride), sizes), axis=1)
    if np.array_equal(R[j:j + stride], grid) and np.all(H[j:j + stride] == H[j]):
        return sizes
    return [1] * (F - 1) + [run]
