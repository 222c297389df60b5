"""A network from its arrays (``CompiledSPN.to_arrays`` output, a model file's
``arrays.npz`` + ``model.json``), checked, without building IR nodes.

:func:`flat_from_arrays` checks shapes, ranges, the topological order and
reachability, resolves the leaf types, and validates the network on the arrays
(:mod:`spnkit.structure.flat_validity`: completeness, decomposability, weights,
leaf parameters, variables). Any inconsistency raises
:class:`~spnkit.errors.ModelFileError` naming the source. The result is laid out by
:func:`spnkit.build.build`, the builder ``spnkit.compile`` uses.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .build import FlatNet
from .errors import InvalidStructureError, ModelFileError
from .structure.flat_validity import validate_flat
from .structure.nodes import Bernoulli, Categorical, Gaussian, Indicator, Leaf
from .structure.validity import ValidityReport

__all__ = ["declared_sizes", "flat_from_arrays", "leaf_class"]

_BUILTIN_LEAVES: dict[str, type] = {
    c.kind: c for c in (Indicator, Categorical, Bernoulli, Gaussian)
}


def leaf_class(kind: str, extra: dict[str, type] | None) -> type:
    """The leaf class of a leaf kind: ``extra``, built in, or registered by a plugin."""
    if extra and kind in extra:
        return extra[kind]
    if kind in _BUILTIN_LEAVES:
        return _BUILTIN_LEAVES[kind]
    try:  # leaf types registered by plugins
        from .plugins import get_registry

        for entry in get_registry().leaf_kinds.values():
            cls = entry.leaf_class
            if getattr(cls, "kind", None) == kind:
                return cls
    except Exception:  # noqa: BLE001, S110 - plugin system broken: report the kind below
        pass
    raise ModelFileError(
        f"model file uses leaf type {kind!r}, which is not built in nor registered by a "
        "plugin (install the plugin, or pass leaf_types={kind: LeafClass} to load)"
    )


def declared_sizes(doc: dict[str, Any], path: Any) -> tuple[int, int, int, int | None]:
    """The sizes model.json declares (nodes, edges, variables, params), each checked
    against the size limits."""
    from .limits import get_limits, refuse

    lim = get_limits()
    out = []
    for key, limit in (("num_nodes", "max_nodes"), ("num_edges", "max_edges"),
                       ("num_vars", "max_variables"), ("num_params", "max_params")):
        v = doc.get(key)
        if v is None and key == "num_params":  # files written before num_params was stored
            out.append(None)
            continue
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ModelFileError(f"{path}: corrupt model file ({key} {v!r}; expected an "
                                 "integer >= 0)")
        if v > getattr(lim, limit):
            raise ModelFileError(f"{path}: " + refuse(f"the file declares {{n}} "
                                                      f"{key[4:]}", v, limit))
        out.append(v)
    return out[0], out[1], out[2], out[3]


def _need(arrays: dict[str, np.ndarray], key: str, path: Any) -> np.ndarray:
    if key not in arrays:
        raise ModelFileError(f"{path}: corrupt model file (array {key!r} missing)")
    return arrays[key]


def flat_from_arrays(arrays: dict[str, np.ndarray], doc: dict[str, Any],
                     leaf_types: dict[str, type] | None = None,
                     source: Any = "arrays") -> tuple[FlatNet, ValidityReport]:
    """The checked and validated network of ``arrays`` / ``doc`` (``to_arrays`` output)
    and its validity report; ``ModelFileError`` naming ``source`` otherwise."""
    path = source
    try:
        flat, leaves = _read_arrays(arrays, doc, leaf_types, path)
        report = validate_flat(flat, leaves)
    except ModelFileError:
        raise
    except InvalidStructureError as exc:
        raise ModelFileError(f"{path}: model file holds an invalid network: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - a leaf type's unpack, numpy casts, ...
        raise ModelFileError(f"{path}: corrupt model file ({type(exc).__name__}: {exc})") from None
    flat.sum_weights = _normalised(flat.sum_weights, np.diff(flat.child_ptr)[flat.kind == 2])
    return flat, report


def _normalised(w: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """``w / w.sum()`` per sum (the weights sum to 1 within the tolerance), rounded as
    compile rounds it (numpy's ``sum`` and ``add.reduceat`` round alike only for at
    most 2 weights: longer segments are divided one by one)."""
    out = w.copy()
    if not deg.size:
        return out
    start = np.cumsum(deg) - deg
    short = deg <= 2
    totals = np.add.reduceat(w, start)
    out /= np.repeat(np.where(short, totals, 1.0), deg)
    for a, d in zip(start[~short].tolist(), deg[~short].tolist()):
        out[a:a + d] /= w[a:a + d].sum()
    return out


def _read_arrays(arrays, doc, leaf_types, path) -> tuple[FlatNet, dict[int, Leaf]]:
    kind = _need(arrays, "kind", path).astype(np.int64)
    ptr = _need(arrays, "child_ptr", path).astype(np.int64)
    ch = _need(arrays, "child_idx", path).astype(np.int64)
    w = _need(arrays, "sum_weights", path).astype(np.float64)
    leaf_var = _need(arrays, "leaf_var", path).astype(np.int64)
    leaf_state = _need(arrays, "leaf_state", path).astype(np.int64)
    ind_states = _need(arrays, "indicator_states", path).astype(np.int64)
    names = doc.get("node_names")
    N = kind.shape[0]
    if (
        not isinstance(names, list)
        or kind.ndim != 1
        or ch.ndim != 1
        or len(names) != N
        or ptr.shape != (N + 1,)
        or ptr[0] != 0
        or np.any(np.diff(ptr) < 0)
        or ptr[-1] != ch.shape[0]
        or leaf_var.shape != (N,)
        or leaf_state.shape != (N,)
        or ind_states.shape != (N,)
        or N == 0
    ):
        raise ModelFileError(f"{path}: corrupt model file (inconsistent array shapes)")
    n_decl, e_decl, v_decl, _p = declared_sizes(doc, path)
    if (N, ch.shape[0]) != (n_decl, e_decl):
        raise ModelFileError(
            f"{path}: corrupt model file (arrays hold {N} nodes and {ch.shape[0]} edges; "
            f"model.json declares {n_decl} and {e_decl})")
    bad = np.flatnonzero((kind < 0) | (kind > 3))
    if bad.size:
        raise ModelFileError(f"{path}: corrupt model file (node kind {int(kind[bad[0]])})")
    is_leaf = kind <= 1
    lv = leaf_var[is_leaf]
    if np.any(lv < 0) or np.any(lv >= v_decl):
        bad = int(lv[(lv < 0) | (lv >= v_decl)][0])
        raise ModelFileError(
            f"{path}: corrupt model file (a leaf uses variable {bad}; the file declares "
            f"{v_decl} variables, indices 0..{v_decl - 1})")
    deg = np.diff(ptr)
    if np.any(deg[is_leaf] > 0):
        n = int(np.flatnonzero(is_leaf & (deg > 0))[0])
        raise ModelFileError(f"{path}: corrupt model file (leaf {n} has children)")
    owner = np.repeat(np.arange(N), deg)
    if ch.size and (np.any(ch < 0) or np.any(ch >= owner)):
        raise ModelFileError(
            f"{path}: corrupt model file (children must precede their parents)"
        )
    n_sum_edges = int(deg[kind == 2].sum())
    if w.shape != (n_sum_edges,):
        raise ModelFileError(
            f"{path}: corrupt model file ({w.size} weights for {n_sum_edges} sum edges)"
        )
    tables, leaves = _leaf_tables(arrays, doc, leaf_types, kind, leaf_var, names, path)
    _check_reachable(ptr, ch, path)
    # entries a node's kind does not use are -1 (as compile writes them)
    is_ind = kind == 0
    return FlatNet(kind=kind.astype(np.int8), child_ptr=ptr, child_idx=ch,
                   leaf_var=np.where(is_leaf, leaf_var, -1),
                   leaf_state=np.where(is_ind, leaf_state, -1),
                   indicator_states=np.where(is_ind, np.maximum(ind_states, -1), -1),
                   sum_weights=w, tables=tables, names=names,
                   scope=np.zeros(N, dtype=np.int64)), leaves


def _leaf_tables(arrays, doc, leaf_types, kind, leaf_var, names, path):
    """Per leaf type (class, nodes, params packed again from the unpacked leaves) and
    the leaves by node (unpacked for their ``check_params``; a leaf type has no
    vectorised check)."""
    N = kind.shape[0]
    leaves: dict[int, Leaf] = {}
    tables = []
    for lt in doc.get("leaf_types", []):
        k = lt["kind"]
        cls = leaf_class(k, leaf_types)
        nodes = _need(arrays, f"leaf.{k}.nodes", path).astype(np.int64).reshape(-1)
        params = {p: _need(arrays, f"leaf.{k}.{p}", path) for p in lt["params"]}
        bad = (nodes < 0) | (nodes >= N)
        if not bad.any():
            bad = kind[nodes] != 1
        if bad.any() or np.unique(nodes).size != nodes.size:
            n = int(nodes[bad][0]) if bad.any() else "a node twice"
            raise ModelFileError(f"{path}: corrupt model file (leaf type {k!r} lists {n}, "
                                 "not one of its leaves)")
        got = []
        for j, n in enumerate(nodes.tolist()):
            if n in leaves:
                raise ModelFileError(f"{path}: corrupt model file (leaf {n} has two types)")
            lf = cls.unpack(params, j, int(leaf_var[n]), names[n])
            leaves[n] = lf
            got.append(lf)
        if got:
            tables.append((cls, nodes, cls.pack(got)))
    untyped = [n for n in np.flatnonzero(kind == 1).tolist() if n not in leaves]
    if untyped:
        raise ModelFileError(f"{path}: corrupt model file (leaf {untyped[0]} has no type)")
    return tables, leaves


def _check_reachable(ptr: np.ndarray, ch: np.ndarray, path: Any) -> None:
    """Every node is reachable from the root (the last node). Children precede their
    parents, so that is every other node having a parent (following parents climbs to
    the only node without one); the count of the message needs the walk."""
    N = ptr.shape[0] - 1
    has_parent = np.zeros(N, dtype=bool)
    has_parent[ch] = True
    if has_parent[:-1].all():
        return
    reach = [False] * N
    reach[N - 1] = True
    ptr_l, ch_l = ptr.tolist(), ch.tolist()
    for n in range(N - 1, -1, -1):
        if reach[n]:
            for c in ch_l[ptr_l[n]:ptr_l[n + 1]]:
                reach[c] = True
    raise ModelFileError(
        f"{path}: corrupt model file ({N - sum(reach)} nodes unreachable from the root)"
    )
