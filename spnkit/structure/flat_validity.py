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


def _scopes(flat: FlatNet, label: _Labels) -> np.ndarray:
    """The scope id of every node (interned sorted variable arrays); raises on the first
    incomplete sum or non-decomposable product in topological order."""
    kind = flat.kind.tolist()
    ptr, ch, var = flat.child_ptr.tolist(), flat.child_idx.tolist(), flat.leaf_var.tolist()
    scopes: list[np.ndarray] = []
    ids: dict[bytes, int] = {}
    unions: dict[tuple[int, ...], int] = {}

    def intern(vs: np.ndarray) -> int:
        key = vs.tobytes()
        s = ids.get(key)
        if s is None:
            s = ids[key] = len(scopes)
            scopes.append(vs)
        return s

    sid = [0] * len(kind)
    for n, k in enumerate(kind):
        if k <= 1:
            sid[n] = intern(np.array([var[n]], dtype=np.int64))
        elif k == 2:
            sid[n] = sid[ch[ptr[n]]]  # a sum's children are compared after the loop
        else:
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
                    s = intern(u)
                unions[key] = s
            sid[n] = s
    out = np.array(sid, dtype=np.int64)
    _check_sums(flat, out, scopes, label)
    return out


def _check_sums(flat: FlatNet, sid: np.ndarray, scopes: list[np.ndarray],
                label: _Labels) -> None:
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
    s0, si = scopes[sid[c0]], scopes[sid[ci]]
    raise InvalidStructureError(
        f"{label(n)}: children have different scopes (not complete/smooth): child 0 "
        f"({label(c0)}) has scope {fmt_vars(s0)}, child {i} ({label(ci)}) has scope "
        f"{fmt_vars(si)}; variables not shared: {fmt_vars(np.setxor1d(s0, si))}")


def _overlap(flat: FlatNet, n: int, sid: list[int], scopes: list[np.ndarray],
             label: _Labels) -> None:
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


def _variables(flat: FlatNet, leaves: dict[int, Leaf],
               label: _Labels) -> tuple[dict[int, str], dict[int, int | None]]:
    """Value type and number of states of every variable (consistent across leaves)."""
    var_kinds: dict[int, str] = {}
    first: dict[int, int] = {}
    explicit: dict[int, tuple[int, int]] = {}
    max_state: dict[int, tuple[int, int]] = {}
    kind = flat.kind
    var, state, ind_k = flat.leaf_var, flat.leaf_state, flat.indicator_states
    for n in np.flatnonzero(kind <= 1).tolist():
        v = int(var[n])
        if kind[n] == 0:
            vt, k = "categorical", int(ind_k[n])
            k = None if k < 0 else k
            ms = max_state.get(v)
            if ms is None or state[n] > ms[0]:
                max_state[v] = (int(state[n]), n)
        else:
            lf = leaves[n]
            vt = lf.value_type
            if vt not in ("categorical", "real"):
                raise InvalidStructureError(
                    f"{label(n)}: value_type must be 'categorical' or 'real', got {vt!r}")
            k = lf.num_states if vt == "categorical" else None
        prev = var_kinds.get(v)
        if prev is None:
            var_kinds[v] = vt
            first[v] = n
        elif prev != vt:
            raise InvalidStructureError(f"variable {v} is used as both {prev} "
                                        f"({label(first[v])}) and {vt} ({label(n)})")
        if k is not None:
            ex = explicit.get(v)
            if ex is None:
                explicit[v] = (int(k), n)
            elif ex[0] != k:
                raise InvalidStructureError(
                    f"variable {v} has inconsistent numbers of states: {ex[0]} "
                    f"({label(ex[1])}) and {k} ({label(n)})")
    num_states: dict[int, int | None] = {}
    for v, vt in var_kinds.items():
        ex, ms = explicit.get(v), max_state.get(v)
        if vt != "categorical":
            num_states[v] = None
        elif ex is not None:
            if ms is not None and ms[0] >= ex[0]:
                raise InvalidStructureError(f"variable {v} has {ex[0]} states "
                                            f"({label(ex[1])}) but {label(ms[1])} uses state "
                                            f"{ms[0]}")
            num_states[v] = ex[0]
        else:
            num_states[v] = ms[0] + 1 if ms is not None else None
    return var_kinds, num_states


def _deterministic(flat: FlatNet) -> int:
    """Sums proven deterministic by the cheap check of ``validate``: every child is an
    indicator or a product with indicator children, and on one variable common to all
    children the indicators' states are pairwise different."""
    kind, ptr, ch = flat.kind, flat.child_ptr, flat.child_idx
    deg = np.diff(ptr)
    owner = np.repeat(np.arange(kind.size), deg)
    is_ind_edge = kind[ch] == 0
    has_sig = kind == 0
    has_sig[np.unique(owner[(kind[owner] == 3) & is_ind_edge])] = True
    nosig = np.zeros(kind.size, dtype=bool)
    nosig[owner[~has_sig[ch]]] = True
    cands = np.flatnonzero((kind == 2) & ~nosig)
    var, state = flat.leaf_var.tolist(), flat.leaf_state.tolist()
    ptr_l, ch_l, kind_l = ptr.tolist(), ch.tolist(), kind.tolist()

    def signature(c: int) -> dict[int, int]:
        if kind_l[c] == 0:
            return {var[c]: state[c]}
        return {var[g]: state[g] for g in ch_l[ptr_l[c]:ptr_l[c + 1]] if kind_l[g] == 0}

    count = 0
    for n in cands.tolist():
        sigs = [signature(c) for c in ch_l[ptr_l[n]:ptr_l[n + 1]]]
        common = set(sigs[0]).intersection(*sigs[1:])
        if any(len({sg[v] for sg in sigs}) == len(sigs) for v in common):
            count += 1
    return count
