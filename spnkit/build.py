"""Lay out a network as a :class:`~spnkit.layout.Layout` and its
:class:`~spnkit.params.Parameters` (the construction part of ``CompiledSPN``).

Both ways to make a network share this builder: :func:`spnkit.compile` turns IR
nodes into a :class:`FlatNet` (:func:`flat_from_order`), a model file or
``CompiledSPN.from_arrays`` checks its arrays into one (:mod:`spnkit.arrays`, no IR
nodes built); :func:`build` then assigns the scale groups, orders the nodes by group
(children still before parents) and derives every layout array.

A network already in compiled order (e.g. read from a model file) keeps its node
order: the group order is the order of first appearance, so laying out a compiled
order again gives the identity permutation.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from .kernels.scaled import GROUP_PRODUCT, GROUP_TRACKED, GROUP_UNIT, LONG_PRODUCT
from .layout import Layout, RowMap, row_plan
from .params import LeafTable, Parameters
from .structure.nodes import Indicator, Leaf, Node, Product, Sum

__all__ = [
    "KIND_INDICATOR",
    "KIND_LEAF",
    "KIND_PRODUCT",
    "KIND_SUM",
    "VAR_CATEGORICAL",
    "VAR_REAL",
    "VAR_UNUSED",
    "FlatNet",
    "build",
    "flat_from_order",
]

KIND_INDICATOR, KIND_LEAF, KIND_SUM, KIND_PRODUCT = 0, 1, 2, 3
VAR_UNUSED, VAR_CATEGORICAL, VAR_REAL = 0, 1, 2
#: variables per indicator group (see _group_layout). DGSM network, likelihood of 1024
#: grids, one core: one group of all indicators (every indicator row live from the
#: start: 13.3k buffer rows) 0.0299 s; groups of 16 variables (377 live rows) 0.0271
#: s, of one variable 0.0279 s (1176 more groups; MPE of 64 grids 1.09x slower than 16)
INDICATOR_GROUP_VARS = 16


@dataclass
class FlatNet:
    """A network as arrays, nodes in a topological order (children first, root last).

    ``tables``: per non-indicator leaf type ``(class, node positions, packed params)``
    with the params' rows in the order of the positions. ``scope``: one integer per
    node, equal for two sums exactly when their scopes are equal (used to group sums).
    """

    kind: np.ndarray
    child_ptr: np.ndarray
    child_idx: np.ndarray
    leaf_var: np.ndarray
    leaf_state: np.ndarray
    indicator_states: np.ndarray
    sum_weights: np.ndarray
    tables: list[tuple[type, np.ndarray, dict[str, np.ndarray]]]
    names: list[str | None]
    scope: np.ndarray


def flat_from_order(order: list[Node]) -> FlatNet:
    """The arrays of IR nodes in topological order (sum weights normalised)."""
    N = len(order)
    pos = {id(nd): i for i, nd in enumerate(order)}
    kind = np.empty(N, dtype=np.int8)
    ptr = np.zeros(N + 1, dtype=np.int64)
    leaf_var = np.full(N, -1, dtype=np.int32)
    leaf_state = np.full(N, -1, dtype=np.int32)
    ind_states = np.full(N, -1, dtype=np.int32)
    scope = np.zeros(N, dtype=np.int64)
    scope_ids: dict[int, int] = {}
    children: list[int] = []
    weights: list[np.ndarray] = []
    leaves: dict[type, list[int]] = {}
    for i, nd in enumerate(order):
        if type(nd) is Indicator:
            kind[i] = KIND_INDICATOR
            leaf_var[i] = nd.var
            leaf_state[i] = nd.state
            ind_states[i] = -1 if nd.num_states is None else nd.num_states
        elif isinstance(nd, Leaf):
            kind[i] = KIND_LEAF
            leaf_var[i] = nd.var
            leaves.setdefault(type(nd), []).append(i)
        else:
            children.extend(pos[id(c)] for c in nd.children)
            if isinstance(nd, Sum):
                kind[i] = KIND_SUM
                w = np.asarray(nd.weights, dtype=np.float64)
                weights.append(w / w.sum())
                scope[i] = scope_ids.setdefault(nd.scope_mask, len(scope_ids))
            else:
                kind[i] = KIND_PRODUCT
        ptr[i + 1] = len(children)
    tables = []
    for cls, idx in leaves.items():
        params = cls.pack([order[i] for i in idx])
        tables.append((cls, np.array(idx, dtype=np.int64), params))
    return FlatNet(kind=kind, child_ptr=ptr, child_idx=np.array(children, dtype=np.int64),
                   leaf_var=leaf_var, leaf_state=leaf_state, indicator_states=ind_states,
                   sum_weights=np.concatenate(weights) if weights else np.zeros(0),
                   tables=tables, names=[nd.name for nd in order], scope=scope)


def build(flat: FlatNet) -> tuple[Layout, Parameters, list[str | None]]:
    """``(layout, parameters, node names)`` of a flat network (checked or validated)."""
    for a in ("leaf_var", "leaf_state", "indicator_states"):  # int32 in the layout
        setattr(flat, a, getattr(flat, a).astype(np.int32, copy=False))
    gid, gkinds, gins = _group_layout(flat)
    N = flat.kind.shape[0]
    perm = np.lexsort((np.arange(N), gid))  # by group, then topological position
    if not np.array_equal(perm, np.arange(N)):
        flat = _permute(flat, perm)
        gid = gid[perm]
    tables = []
    col = 0
    for cls, nodes, params in sorted(flat.tables, key=lambda t: int(t[1][0])):
        tables.append(LeafTable(cls, col, nodes, flat.leaf_var[nodes], params,
                                [flat.names[i] for i in nodes]))
        col += nodes.size
    layout = _layout(flat, gid.astype(np.int32), np.array(gkinds, dtype=np.int8), gins, tables)
    return layout, Parameters.build(layout, flat.sum_weights, tables), flat.names


def _group_layout(flat: FlatNet) -> tuple[np.ndarray, list[int], list[tuple[int, ...]]]:
    """Assign scale groups: (group per node, group kinds, input groups per group).

    Indicators are grouped by variable, :data:`INDICATOR_GROUP_VARS` variables per
    group in the order their indicators are first read (group 0 the first), and a
    group comes just before the first group reading it: the scaled passes then
    compute indicator rows shortly before their use and reuse the rows afterwards
    (``Layout.live``) instead of keeping every indicator's row from the start.
    """
    kind, ptr, ch = flat.kind.tolist(), flat.child_ptr.tolist(), flat.child_idx.tolist()
    var, scope = flat.leaf_var.tolist(), flat.scope.tolist()
    key_to_gid: dict[tuple, int] = {}
    gkinds: list[int] = [GROUP_UNIT]
    gins: list[tuple[int, ...]] = [()]
    gid = [0] * len(kind)
    var_gid: dict[int, int] = {}
    unit = [0, 0]  # the indicator group being filled, its variables

    def indicator_group(v: int) -> int:
        g = var_gid.get(v)
        if g is None:
            if unit[1] == INDICATOR_GROUP_VARS:
                unit[:] = [len(gkinds), 0]
                gkinds.append(GROUP_UNIT)
                gins.append(())
            g = var_gid[v] = unit[0]
            unit[1] += 1
        return g

    for i, k in enumerate(kind):
        if k == KIND_INDICATOR:
            if i == len(kind) - 1:  # (a network of one indicator)
                gid[i] = indicator_group(var[i])
            continue
        for c in ch[ptr[i]:ptr[i + 1]]:
            if kind[c] == KIND_INDICATOR:
                gid[c] = indicator_group(var[c])
        if k == KIND_LEAF:
            key, gk, ins = ("leaf", var[i]), 1, ()
        elif k == KIND_PRODUCT:
            ins = tuple(sorted([gid[c] for c in ch[ptr[i]:ptr[i + 1]]]))
            if ptr[i + 1] - ptr[i] > LONG_PRODUCT:
                # its own group: the product's exponent is part of the group scale
                key, gk = ("tracked", i), GROUP_TRACKED
            else:
                key, gk = ("prod", ins), GROUP_PRODUCT
        else:
            ins = tuple(sorted({gid[c] for c in ch[ptr[i]:ptr[i + 1]]}))
            key, gk = ("sum", scope[i], ins), 2
        g = key_to_gid.get(key)
        if g is None:
            g = key_to_gid[key] = len(gkinds)
            gkinds.append(gk)
            gins.append(ins)
        gid[i] = g
    return np.array(gid, dtype=np.int64), gkinds, gins


def _permute(flat: FlatNet, perm: np.ndarray) -> FlatNet:
    """``flat`` with its nodes in the order ``perm`` (children and weights follow)."""
    N, E = perm.size, flat.child_idx.size
    inv = np.empty(N, dtype=np.int64)
    inv[perm] = np.arange(N)
    deg = np.diff(flat.child_ptr)
    ndeg = deg[perm]
    ptr = np.zeros(N + 1, dtype=np.int64)
    ptr[1:] = np.cumsum(ndeg)
    # old position of every new edge
    eidx = np.repeat(flat.child_ptr[:-1][perm] - ptr[:-1], ndeg) + np.arange(E)
    is_sum_edge = np.repeat(flat.kind == KIND_SUM, deg)
    rank = np.cumsum(is_sum_edge) - 1  # index among the sum edges
    tables = []
    for cls, nodes, params in flat.tables:
        new = inv[nodes]
        o = np.argsort(new, kind="stable")
        tables.append((cls, new[o], {k: np.asarray(v)[o] for k, v in params.items()}))
    return FlatNet(
        kind=flat.kind[perm], child_ptr=ptr, child_idx=inv[flat.child_idx[eidx]],
        leaf_var=flat.leaf_var[perm], leaf_state=flat.leaf_state[perm],
        indicator_states=flat.indicator_states[perm],
        sum_weights=flat.sum_weights[rank[eidx[is_sum_edge[eidx]]]], tables=tables,
        names=[flat.names[i] for i in perm.tolist()], scope=flat.scope[perm])


def _layout(flat: FlatNet, node_grp: np.ndarray, gkinds: np.ndarray,
            gins: list[tuple[int, ...]], tables: list[LeafTable]) -> Layout:
    kind, ptr = flat.kind, flat.child_ptr
    child_idx = flat.child_idx.astype(np.int32)
    N, G = kind.shape[0], gkinds.shape[0]
    group_ptr = np.searchsorted(node_grp, np.arange(G + 1)).astype(np.int64)
    gin_ptr = np.zeros(G + 1, dtype=np.int64)
    gin_ptr[1:] = np.cumsum([len(x) for x in gins])
    gin = np.array([h for x in gins for h in x], dtype=np.int32)
    leaf_col = np.full(N, -1, dtype=np.int32)
    for tb in tables:
        leaf_col[tb.nodes] = tb.col0 + np.arange(tb.size, dtype=np.int32)
    is_sum = kind == KIND_SUM
    sum_nodes = np.flatnonzero(is_sum).astype(np.int64)
    sum_pos = np.full(N, -1, dtype=np.int32)
    sum_pos[sum_nodes] = np.arange(sum_nodes.size, dtype=np.int32)
    deg = np.diff(ptr)
    edge_is_sum = np.repeat(is_sum, deg)
    sum_edge_pos = np.flatnonzero(edge_is_sum).astype(np.int64)
    sedge = np.full(child_idx.shape[0], -1, dtype=np.int32)
    sedge[sum_edge_pos] = np.arange(sum_edge_pos.size, dtype=np.int32)
    sptr = np.zeros(sum_nodes.size + 1, dtype=np.int64)
    sptr[1:] = np.cumsum(deg[sum_nodes])
    egrp = node_grp[child_idx].astype(np.int32) if child_idx.size else child_idx
    dense, max_dense = _dense_groups(ptr, child_idx, gkinds, group_ptr, gin_ptr)
    bend, max_block = _sum_blocks(kind, ptr, child_idx, node_grp)
    # products whose parents are all sums are computed on the fly by those sums
    # (not tracked products: their exponent is computed in their own group)
    parent_is_prod = np.zeros(N, dtype=bool)
    parent_is_prod[child_idx[~edge_is_sum]] = True
    virt = (kind == KIND_PRODUCT) & ~parent_is_prod & (gkinds[node_grp] == GROUP_PRODUCT)
    if N:
        virt[N - 1] = False
    # compact rows of the scaled buffer: only stored (non-virtual) nodes get one
    mrow = np.full(N, -1, dtype=np.int32)
    mrow[~virt] = np.arange(int((~virt).sum()), dtype=np.int32)
    rows_of = _row_maps(kind, ptr, child_idx, node_grp, gkinds, group_ptr, gin_ptr, bend, virt)
    num_vars, var_kinds, num_states = _variables(flat, tables)
    return Layout(
        kind=kind, child_ptr=ptr, child_idx=child_idx, leaf_var=flat.leaf_var,
        leaf_state=flat.leaf_state, indicator_states=flat.indicator_states,
        leaf_col=leaf_col, num_generic=int(sum(tb.size for tb in tables)), node_grp=node_grp,
        group_kind=gkinds, group_ptr=group_ptr, group_in_ptr=gin_ptr, group_in=gin,
        edge_group=egrp, sum_nodes=sum_nodes, sum_pos=sum_pos, sum_edge_pos=sum_edge_pos,
        sum_edge_ptr=sptr, sum_edge_of=sedge, dense_groups=dense, max_dense=max_dense,
        block_end=bend, max_block=max_block, max_fanin=int(deg.max()) if N else 1,
        rows=rows_of(mrow, np.arange(G, dtype=np.int32)),
        live=rows_of(*_live_rows(ptr, child_idx, node_grp, group_ptr, gin_ptr, gin, virt)),
        num_vars=num_vars, var_kinds=var_kinds, num_states=num_states,
        depth=_depth(ptr, child_idx))


def _row_maps(kind, ptr, child_idx, node_grp, gkinds, group_ptr, gin_ptr, bend, virt):
    """A function of (node rows, group slots) giving their :class:`RowMap`."""
    def rows_of(mrow: np.ndarray, slot: np.ndarray) -> RowMap:
        erow = mrow[child_idx] if child_idx.size else np.zeros(0, dtype=np.int32)
        plan = row_plan(kind, ptr, child_idx, mrow, erow, node_grp, gkinds, group_ptr,
                        gin_ptr, bend)
        return RowMap(row=mrow, edge_row=erow, plan=plan, num_rows=int(mrow.max(initial=-1)) + 1,
                      group_slot=slot, num_slots=int(slot.max(initial=-1)) + 1)
    return rows_of


def _live_rows(ptr: np.ndarray, ch: np.ndarray, grp: np.ndarray, group_ptr: np.ndarray,
               gin_ptr: np.ndarray, gin: np.ndarray, virt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(node rows, group slots) of ``Layout.live``: the groups in order, each group's
    stored nodes a block of consecutive rows (first fit) and one scale slot, both
    reused by a later group once the last group reading them is done.

    A group reads the rows of its children (a product computed on the fly: its
    factors' rows, read by its parent sums) and the scales of its input groups. The
    root's row and scale are kept to the end. Nothing is freed within a group, so a
    kernel may read a group's inputs in any order while it writes the group.
    """
    N, G = ptr.shape[0] - 1, group_ptr.shape[0] - 1
    if N == 0:
        return np.zeros(0, dtype=np.int32), np.zeros(G, dtype=np.int32)
    # the last group reading each node's row (plain lists: a loop over every edge)
    ptr_l, ch_l, grp_l, virt_l = ptr.tolist(), ch.tolist(), grp.tolist(), virt.tolist()
    last_l = [0] * N
    for q in range(N - 1, -1, -1):
        t = last_l[q] if virt_l[q] else grp_l[q]
        for c in ch_l[ptr_l[q]:ptr_l[q + 1]]:
            last_l[c] = max(last_l[c], t)
    last = np.array(last_l, dtype=np.int64)
    last[N - 1] = G
    stored = ~virt
    row_end = np.zeros(G, dtype=np.int64)  # a group's rows are free after this group
    np.maximum.at(row_end, grp[stored], last[stored])
    slot_end = np.arange(G, dtype=np.int64)
    for g in range(G):
        for h in gin[gin_ptr[g]:gin_ptr[g + 1]].tolist():
            slot_end[h] = max(slot_end[h], g)
    slot_end[grp[N - 1]] = G
    mrow = np.full(N, -1, dtype=np.int32)
    slot = np.zeros(G, dtype=np.int32)
    rows, slots = _FirstFit(), _FirstFit()
    frees: dict[int, list[tuple[_FirstFit, int, int]]] = {}
    for g in range(G):
        for pool, start, size in frees.pop(g - 1, ()):
            pool.free(start, size)
        n0, n1 = int(group_ptr[g]), int(group_ptr[g + 1])
        members = np.flatnonzero(stored[n0:n1]) + n0
        if members.size:
            r0 = rows.take(members.size)
            mrow[members] = r0 + np.arange(members.size, dtype=np.int32)
            frees.setdefault(int(row_end[g]), []).append((rows, r0, members.size))
        slot[g] = slots.take(1)
        frees.setdefault(int(slot_end[g]), []).append((slots, int(slot[g]), 1))
    return mrow, slot


class _FirstFit:
    """Blocks of consecutive rows: the lowest free block that fits, or new rows."""

    def __init__(self) -> None:
        self.free_blocks: list[list[int]] = []  # [start, size], by start, not adjacent
        self.top = 0

    def take(self, size: int) -> int:
        for i, blk in enumerate(self.free_blocks):
            if blk[1] >= size:
                start = blk[0]
                blk[0] += size
                blk[1] -= size
                if blk[1] == 0:
                    del self.free_blocks[i]
                return start
        if self.free_blocks and sum(self.free_blocks[-1]) == self.top:
            start = self.free_blocks.pop()[0]  # grow the free block at the top
        else:
            start = self.top
        self.top = start + size
        return start

    def free(self, start: int, size: int) -> None:
        fb = self.free_blocks
        i = bisect.bisect(fb, [start, size])
        fb.insert(i, [start, size])
        if i + 1 < len(fb) and fb[i][0] + fb[i][1] == fb[i + 1][0]:
            fb[i][1] += fb.pop(i + 1)[1]
        if i > 0 and fb[i - 1][0] + fb[i - 1][1] == fb[i][0]:
            fb[i - 1][1] += fb.pop(i)[1]


def _dense_groups(ptr: np.ndarray, ch: np.ndarray, gkinds: np.ndarray, group_ptr: np.ndarray,
                  gin_ptr: np.ndarray) -> tuple[np.ndarray, int]:
    """Flag sum groups whose members all share one child list (matrix blocks); returns
    (flags, most members of a flagged group)."""
    dense = np.zeros(gkinds.shape[0], dtype=np.int8)
    most = 1
    for g in np.flatnonzero(gkinds == 2):
        if gin_ptr[g + 1] - gin_ptr[g] != 1:
            continue
        n0, n1 = int(group_ptr[g]), int(group_ptr[g + 1])
        deg = ptr[n0 + 1] - ptr[n0]
        if n1 - n0 < 2 or np.any(np.diff(ptr[n0:n1 + 1]) != deg):
            continue
        blk = ch[ptr[n0]:ptr[n1]].reshape(n1 - n0, deg)
        if np.all(blk == blk[0]):
            dense[g] = 1
            most = max(most, n1 - n0)
    return dense, most


def _sum_blocks(kind: np.ndarray, ptr: np.ndarray, ch: np.ndarray,
                grp: np.ndarray) -> tuple[np.ndarray, int]:
    """Blocks of consecutive sums of one group sharing one child list.

    ``bend[n]`` is the end (exclusive) of the block starting at sum ``n``; the
    scaled kernel loads each child row once per block. Returns (bend, max size).
    """
    N = kind.shape[0]
    bend = np.arange(1, N + 1, dtype=np.int32)
    deg = np.diff(ptr)
    # same[n]: sum n has the same group and child list as sum n - 1
    cand = np.flatnonzero((kind[1:] == KIND_SUM) & (kind[:-1] == KIND_SUM)
                          & (grp[1:] == grp[:-1]) & (deg[1:] == deg[:-1])) + 1
    same = np.zeros(N, dtype=bool)
    for n in cand.tolist():
        a, b = ptr[n - 1], ptr[n]
        same[n] = np.array_equal(ch[a:b], ch[b:ptr[n + 1]])
    starts = np.flatnonzero(~same)
    ends = np.append(starts[1:], N)
    bend[starts] = ends
    most = int((ends - starts).max()) if N else 1
    return bend, max(most, 1)


def _depth(ptr: np.ndarray, ch: np.ndarray) -> int:
    """Longest root-to-leaf path (children precede parents)."""
    N = ptr.shape[0] - 1
    d = [0] * N
    ptr_l, ch_l = ptr.tolist(), ch.tolist()
    get = d.__getitem__
    for n in range(N):
        e0, e1 = ptr_l[n], ptr_l[n + 1]
        if e1 > e0:
            d[n] = 1 + max(map(get, ch_l[e0:e1]))
    return d[-1] if N else 0


def _variables(flat: FlatNet, tables: list[LeafTable]) -> tuple[int, np.ndarray, np.ndarray]:
    """(num_vars, kind per variable, states per variable) from the leaves."""
    kinds: dict[int, int] = {}
    states: dict[int, int] = {}
    ind = np.flatnonzero(flat.kind == KIND_INDICATOR)
    k_ind = np.where(flat.indicator_states[ind] >= 0, flat.indicator_states[ind],
                     flat.leaf_state[ind] + 1)
    for v, k in zip(flat.leaf_var[ind].tolist(), k_ind.tolist()):
        kinds[v] = VAR_CATEGORICAL
        if k > states.get(v, 0):
            states[v] = k
    for tb in tables:
        real = tb.cls.value_type == "real"
        for j, v in enumerate(tb.vars.tolist()):
            kinds[v] = VAR_REAL if real else VAR_CATEGORICAL
            if not real:
                k = tb.cls.unpack(tb.params, j, v, None).num_states
                if k is not None:
                    states[v] = max(states.get(v, 0), int(k))
    nv = max(kinds) + 1 if kinds else 0
    var_kinds = np.zeros(nv, dtype=np.int8)
    num_states = np.full(nv, -1, dtype=np.int64)
    for v, k in kinds.items():
        var_kinds[v] = k
    for v, k in states.items():
        num_states[v] = k
    return nv, var_kinds, num_states



def ir_from(layout: Layout, params: Parameters, names: list[str | None]) -> Node:
    """The structure IR of a laid-out network (``CompiledSPN.to_ir``)."""
    L, p = layout, params
    N = L.num_nodes
    built: list[Node | None] = [None] * N
    leaf_of: dict[int, tuple[LeafTable, int]] = {}
    for tb in p.tables:
        for j, n in enumerate(tb.nodes.tolist()):
            leaf_of[n] = (tb, j)
    ptr, ch = L.child_ptr, L.child_idx
    for n in range(N):
        k = L.kind[n]
        if k == KIND_INDICATOR:
            st = int(L.indicator_states[n])
            built[n] = Indicator(int(L.leaf_var[n]), int(L.leaf_state[n]),
                                 None if st < 0 else st, name=names[n])
        elif k == KIND_LEAF:
            tb, j = leaf_of[n]
            built[n] = tb.cls.unpack(tb.params, j, int(L.leaf_var[n]), names[n])
        else:
            kids = [built[c] for c in ch[ptr[n]:ptr[n + 1]]]
            if k == KIND_SUM:
                i = L.sum_pos[n]
                w = p.weights[L.sum_edge_ptr[i]:L.sum_edge_ptr[i + 1]]
                built[n] = Sum(kids, w, name=names[n])
            else:
                built[n] = Product(kids, name=names[n])
    return built[N - 1]
