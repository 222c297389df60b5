"""The checks of :func:`~spnkit.structure.validity.validate` on a network given as
arrays (a model file, ``CompiledSPN.from_arrays``): no IR nodes are built.

Raises :class:`~spnkit.errors.InvalidStructureError` with the wording of
``validate``, naming the offending node by kind, name and compiled index (e.g.
``sum 'mix' (node 17)``, ``product node 40``). Scopes are computed over the CSR
arrays in topological order: every distinct scope is stored once, as a sorted array
of variables (interned; a node holds the id of its scope), so the memory is the
total size of the distinct scopes, never nodes x variables (a network of region
nodes has few distinct scopes; the DGSM network ~3,000).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidStructureError
from .nodes import Leaf
from .validity import WEIGHT_TOLERANCE, ValidityReport, fmt_vars

if TYPE_CHECKING:
    from ..build import FlatNet

__all__ = ["validate_flat"]

_KINDS = {0: "indicator", 2: "sum", 3: "product"}


class _Labels:
    def __init__(self, flat: FlatNet, leaves: dict[int, Leaf]) -> None:
        self.flat = flat
        self.leaves = leaves

    def __call__(self, n: int) -> str:
        n = int(n)
        k = int(self.flat.kind[n])
        base = self.leaves[n].kind if k == 1 else _KINDS[k]
        name = self.flat.names[n]
        label = f"{base} {name!r} (node {n})" if name else f"{base} node {n}"
        return label + (f" (var {int(self.flat.leaf_var[n])})" if k <= 1 else "")


def validate_flat(flat: FlatNet, leaves: dict[int, Leaf]) -> ValidityReport:
    """Validate a flat network (shapes, ranges and topological order already checked);
    ``leaves``: the non-indicator leaves by node. Sets ``flat.scope`` (a scope id per
    node) and returns the :class:`ValidityReport` ``validate`` gives."""
    label = _Labels(flat, leaves)
    kind = flat.kind
    deg = np.diff(flat.child_ptr)
    internal = kind >= 2
    empty = np.flatnonzero(internal & (deg == 0))
    if empty.size:
        raise InvalidStructureError(f"{label(empty[0])}: empty scope")
    _check_indicators(flat, label)
    for lf in leaves.values():
        lf.check_params()
    _check_weights(flat, label)
    flat.scope = _scopes(flat, label)
    var_kinds, num_states = _variables(flat, leaves, label)
    n_sum = int((kind == 2).sum())
    return ValidityReport(
        num_nodes=int(kind.shape[0]), num_sums=n_sum, num_products=int((kind == 3).sum()),
        num_leaves=int((~internal).sum()), num_edges=int(flat.child_idx.shape[0]),
        num_vars=(max(var_kinds) + 1) if var_kinds else 0, var_kinds=var_kinds,
        num_states=num_states, deterministic_sums=_deterministic(flat))


def _check_indicators(flat: FlatNet, label: _Labels) -> None:
    from ..limits import get_limits, refuse

    ind = np.flatnonzero(flat.kind == 0)
    st = flat.leaf_state[ind].astype(np.int64)
    ks = flat.indicator_states[ind].astype(np.int64)
    limit = get_limits().max_states
    for bad, msg in (
        (st + 1 > limit, lambda n, s, k: refuse("Indicator state {n} needs more states than "
                                                "allowed", s, "max_states")),
        (ks > limit, lambda n, s, k: refuse("Indicator num_states = {n}", k, "max_states")),
        (st < 0, lambda n, s, k: f"{label(n)}: state must be >= 0, got {s}"),
        (ks == 0, lambda n, s, k: f"{label(n)}: num_states must be >= 1, got {k}"),
        ((ks > 0) & (st >= ks), lambda n, s, k: f"{label(n)}: state must be in [0, {k}), "
                                                f"got {s}"),
    ):
        i = np.flatnonzero(bad)
        if i.size:
            j = int(i[0])
            raise InvalidStructureError(msg(int(ind[j]), int(st[j]), int(ks[j])))


def _check_weights(flat: FlatNet, label: _Labels) -> None:
    sums = np.flatnonzero(flat.kind == 2)
    if sums.size == 0:
        return
    w = flat.sum_weights
    sptr = np.zeros(sums.size + 1, dtype=np.int64)
    sptr[1:] = np.cumsum(np.diff(flat.child_ptr)[sums])
    owner = np.repeat(np.arange(sums.size), np.diff(sptr))
    bad = np.flatnonzero(~np.isfinite(w))
    if bad.size:
        i = owner[bad[0]]
        raise InvalidStructureError(f"{label(sums[i])}: weights must be finite, got "
                                    f"{w[sptr[i]:sptr[i + 1]].tolist()[:10]}")
    bad = np.flatnonzero(w < 0)
    if bad.size:
        i = owner[bad[0]]
        ws = w[sptr[i]:sptr[i + 1]]
        j = int(np.argmin(ws))
        raise InvalidStructureError(f"{label(sums[i])}: weights must be non-negative, weight "
                                    f"{j} is {ws[j]}")
    totals = np.add.reduceat(w, sptr[:-1])
    bad = np.flatnonzero(totals <= 0)
    if bad.size:
        raise InvalidStructureError(f"{label(sums[bad[0]])}: weights sum to 0 (expected a "
                                    "positive total)")
    bad = np.flatnonzero(np.abs(totals - 1.0) > WEIGHT_TOLERANCE)
    if bad.size:
        i = int(bad[0])
        raise InvalidStructureError(
            f"{label(sums[i])}: weights sum to {float(totals[i]):.9g}, expected 1 (within "
            f"{WEIGHT_TOLERANCE:g}); pass normalize=True to normalise them")


class _Scopes:
    """Interned scopes: id ``v < V`` is the single variable ``v``; a larger id is a
    union of at least two variables, stored once as a sorted array."""

    def __init__(self, V: int) -> None:
        self.V = V
        self.unions: list[np.ndarray] = []
        self.ids: dict[bytes, int] = {}

    def __getitem__(self, s: int) -> np.ndarray:
        return np.array([s], dtype=np.int64) if s < self.V else self.unions[s - self.V]

    def intern(self, vs: np.ndarray) -> int:
        key = vs.tobytes()
        s = self.ids.get(key)
        if s is None:
            s = self.ids[key] = self.V + len(self.unions)
            self.unions.append(vs)
        return s


def _scopes(flat: FlatNet, label: _Labels) -> np.ndarray:
    """The scope id of every node; raises on the first incomplete sum or
    non-decomposable product in topological order."""
    kind = flat.kind
    leaf = kind <= 1
    scopes = _Scopes(int(flat.leaf_var[leaf].max()) + 1)
    sid = np.where(leaf, flat.leaf_var, 0).astype(np.int64).tolist()
    ptr, ch = flat.child_ptr.tolist(), flat.child_idx.tolist()
    is_sum = (kind == 2).tolist()
    unions: dict[tuple[int, ...], int] = {}
    for n in np.flatnonzero(~leaf).tolist():
        if is_sum[n]:
            sid[n] = sid[ch[ptr[n]]]  # a sum's children are compared after the loop
            continue
        key = tuple(sorted([sid[c] for c in ch[ptr[n]:ptr[n + 1]]]))
        s = unions.get(key)
        if s is None:
            if len(key) == 1:
                s = key[0]
            else:
                u = np.sort(np.concatenate([scopes[i] for i in key]))
                if np.any(u[1:] == u[:-1]):
                    _check_sums(flat, np.array(sid[:n], dtype=np.int64), scopes, label)
                    _overlap(flat, n, sid, scopes, label)
                s = scopes.intern(u)
            unions[key] = s
        sid[n] = s
    out = np.array(sid, dtype=np.int64)
    _check_sums(flat, out, scopes, label)
    return out


def _check_sums(flat: FlatNet, sid: np.ndarray, scopes: _Scopes, label: _Labels) -> None:
    """Raise for the first sum among the nodes of ``sid`` whose children's scopes differ."""
    N = sid.size
    ptr, ch = flat.child_ptr[:N + 1], flat.child_idx[:flat.child_ptr[N]]
    owner = np.repeat(np.arange(N), np.diff(ptr))
    first = sid[ch[ptr[owner]]]
    bad = np.flatnonzero((flat.kind[owner] == 2) & (sid[ch] != first))
    if not bad.size:
        return
    e = int(bad[0])
    n = int(owner[e])
    i = e - int(ptr[n])
    c0, ci = int(ch[ptr[n]]), int(ch[e])
    s0, si = scopes[int(sid[c0])], scopes[int(sid[ci])]
    raise InvalidStructureError(
        f"{label(n)}: children have different scopes (not complete/smooth): child 0 "
        f"({label(c0)}) has scope {fmt_vars(s0)}, child {i} ({label(ci)}) has scope "
        f"{fmt_vars(si)}; variables not shared: {fmt_vars(np.setxor1d(s0, si))}")


def _overlap(flat: FlatNet, n: int, sid: list[int], scopes: _Scopes, label: _Labels) -> None:
    kids = flat.child_idx[flat.child_ptr[n]:flat.child_ptr[n + 1]].tolist()
    for i, c in enumerate(kids):
        for j in range(i):
            shared = np.intersect1d(scopes[sid[kids[j]]], scopes[sid[c]])
            if shared.size:
                raise InvalidStructureError(
                    f"{label(n)}: children scopes overlap (not decomposable): child {j} "
                    f"({label(kids[j])}) and child {i} ({label(c)}) share variables "
                    f"{fmt_vars(shared)}")
    raise AssertionError("no overlap found")  # pragma: no cover


_TYPES = ("categorical", "real")


def _variables(flat: FlatNet, leaves: dict[int, Leaf],
               label: _Labels) -> tuple[dict[int, str], dict[int, int | None]]:
    """Value type and number of states of every variable (consistent across leaves)."""
    nodes = np.flatnonzero(flat.kind <= 1)  # the leaves, in node order
    v = flat.leaf_var[nodes].astype(np.int64)
    is_ind = flat.kind[nodes] == 0
    real = np.zeros(nodes.size, dtype=bool)
    k = np.where(is_ind, flat.indicator_states[nodes], -1).astype(np.int64)  # explicit
    for pos in np.flatnonzero(~is_ind).tolist():  # the non-indicator leaves
        lf = leaves[int(nodes[pos])]
        vt = lf.value_type
        if vt not in _TYPES:
            raise InvalidStructureError(
                f"{label(nodes[pos])}: value_type must be 'categorical' or 'real', got {vt!r}")
        real[pos] = vt == "real"
        if not real[pos] and lf.num_states is not None:
            k[pos] = int(lf.num_states)
    uv, first = np.unique(v, return_index=True)  # first leaf of every variable
    at = np.searchsorted(uv, v)
    bad = np.flatnonzero(real != real[first][at])
    if bad.size:
        j = int(bad[0])
        f = int(first[at[j]])
        raise InvalidStructureError(
            f"variable {v[j]} is used as both {_TYPES[real[f]]} ({label(nodes[f])}) and "
            f"{_TYPES[real[j]]} ({label(nodes[j])})")
    ex = np.flatnonzero(k >= 0)
    ex_var, ex_first = np.unique(v[ex], return_index=True)
    ex_k = k[ex][ex_first]
    bad = np.flatnonzero(k[ex] != ex_k[np.searchsorted(ex_var, v[ex])])
    if bad.size:
        j = int(ex[bad[0]])
        f = int(ex[ex_first[np.searchsorted(ex_var, v[j])]])
        raise InvalidStructureError(
            f"variable {v[j]} has inconsistent numbers of states: {k[f]} ({label(nodes[f])}) "
            f"and {k[j]} ({label(nodes[j])})")
    # the largest indicator state of every variable (its first indicator)
    ind = np.flatnonzero(is_ind)
    st = flat.leaf_state[nodes[ind]].astype(np.int64)
    o = np.lexsort((ind, -st, v[ind]))
    o = o[np.r_[True, v[ind][o][1:] != v[ind][o][:-1]]] if o.size else o
    ms_var, ms_state, ms_pos = v[ind][o], st[o], ind[o]
    states = np.full(uv.size, -1, dtype=np.int64)
    states[np.searchsorted(uv, ms_var)] = ms_state + 1
    has_ex = np.searchsorted(ex_var, ms_var)
    has_ex = (has_ex < ex_var.size) & (ex_var[np.minimum(has_ex, ex_var.size - 1)] == ms_var)
    over = np.flatnonzero(has_ex & (ms_state >= ex_k[np.searchsorted(ex_var, ms_var)]
                                    if ex_var.size else False))
    if over.size:
        i = int(over[np.argmin(first[np.searchsorted(uv, ms_var[over])])])
        f = int(ex[ex_first[np.searchsorted(ex_var, ms_var[i])]])
        raise InvalidStructureError(
            f"variable {ms_var[i]} has {k[f]} states ({label(nodes[f])}) but "
            f"{label(nodes[ms_pos[i]])} uses state {ms_state[i]}")
    states[np.searchsorted(uv, ex_var)] = ex_k
    states[real[first]] = -1
    kinds = [_TYPES[r] for r in real[first].tolist()]
    return (dict(zip(uv.tolist(), kinds)),
            {var: (None if s < 0 else s) for var, s in zip(uv.tolist(), states.tolist())})


def _deterministic(flat: FlatNet) -> int:
    """Sums proven deterministic by the cheap check of ``validate``: every child is an
    indicator or a product with indicator children, and on one variable common to all
    children the indicators' states are pairwise different."""
    kind, ptr, ch = flat.kind, flat.child_ptr, flat.child_idx
    var, state = flat.leaf_var, flat.leaf_state
    N = kind.size
    owner = np.repeat(np.arange(N), np.diff(ptr))
    is_sum = kind == 2
    ind_edge = kind[ch] == 0
    # sums over indicators only: of one variable, with pairwise different states
    impure = np.zeros(N, dtype=bool)
    impure[owner[~ind_edge]] = True
    e = np.flatnonzero((is_sum & ~impure)[owner])
    ov, cv, cs = owner[e], var[ch[e]], state[ch[e]]
    bad = np.zeros(N, dtype=bool)
    bad[ov[cv != var[ch[ptr[ov]]]]] = True
    o = np.lexsort((cs, ov))
    dup = (ov[o][1:] == ov[o][:-1]) & (cs[o][1:] == cs[o][:-1])
    bad[ov[o][1:][dup]] = True
    count = int((is_sum & ~impure & ~bad).sum())
    # the others: every child an indicator or a product with an indicator child
    has_sig = kind == 0
    has_sig[owner[(kind[owner] == 3) & ind_edge]] = True
    nosig = np.zeros(N, dtype=bool)
    nosig[owner[~has_sig[ch]]] = True
    cands = np.flatnonzero(is_sum & impure & ~nosig)
    var_l, state_l = var.tolist(), state.tolist()
    ptr_l, ch_l, kind_l = ptr.tolist(), ch.tolist(), kind.tolist()

    def signature(c: int) -> dict[int, int]:
        if kind_l[c] == 0:
            return {var_l[c]: state_l[c]}
        return {var_l[g]: state_l[g] for g in ch_l[ptr_l[c]:ptr_l[c + 1]] if kind_l[g] == 0}

    for n in cands.tolist():
        sigs = [signature(c) for c in ch_l[ptr_l[n]:ptr_l[n + 1]]]
        common = set(sigs[0]).intersection(*sigs[1:])
        if any(len({sg[v] for sg in sigs}) == len(sigs) for v in common):
            count += 1
    return count
