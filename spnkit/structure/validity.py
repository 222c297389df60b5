"""Validity checks run before compilation (kept apart from the IR, as a 'spec').

:func:`validate` raises :class:`~spnkit.errors.InvalidStructureError` naming the
offending node and scopes; on success it returns a :class:`ValidityReport` with
counts and cheaply decidable optional properties (determinism / selectivity).
Scopes are integer bitmasks, so completeness and decomposability cost a few big-int
operations per edge (fast on networks with tens of thousands of nodes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidStructureError
from .nodes import Leaf, Node, Product, Sum, mask_to_scope, topological_order

__all__ = ["WEIGHT_TOLERANCE", "ValidityReport", "validate"]

#: allowed deviation of a sum node's weight total from 1 (without ``normalize=True``)
WEIGHT_TOLERANCE = 1e-6


def _fmt_scope(mask: int, limit: int = 12) -> str:
    return fmt_vars(sorted(mask_to_scope(mask)), limit)


def fmt_vars(vs, limit: int = 12) -> str:
    """A sorted sequence of variables as ``{0, 1, ...}`` (the first ``limit`` shown)."""
    n = len(vs)
    head = ", ".join(str(int(v)) for v in vs[:limit])
    return "{" + head + (f", ... ({n} variables)}}" if n > limit else "}")


@dataclass(frozen=True)
class ValidityReport:
    """Summary of a valid network.

    ``is_selective`` is ``True`` when every sum node was proven deterministic by the
    cheap check (its children are, or directly contain, indicators/point leaves of one
    common variable with pairwise different states), otherwise ``None`` (not decided;
    the network may still be selective).
    """

    num_nodes: int
    num_sums: int
    num_products: int
    num_leaves: int
    num_edges: int
    num_vars: int
    var_kinds: dict[int, str] = field(repr=False)
    num_states: dict[int, int | None] = field(repr=False)
    deterministic_sums: int = 0

    @property
    def is_selective(self) -> bool | None:
        return True if self.deterministic_sums == self.num_sums else None

    @property
    def is_deterministic(self) -> bool | None:
        return self.is_selective


def _indicator_signature(node: Node) -> dict[int, int] | None:
    """var -> state for indicators that are ``node`` or its direct children."""
    from .nodes import Indicator

    if isinstance(node, Indicator):
        return {node.var: node.state}
    if isinstance(node, Product):
        sig = {c.var: c.state for c in node.children if isinstance(c, Indicator)}
        return sig or None
    return None


def _is_deterministic(node: Sum) -> bool:
    sigs = []
    for c in node.children:
        sg = _indicator_signature(c)
        if sg is None:
            return False
        sigs.append(sg)
    common = set(sigs[0])
    for sg in sigs[1:]:
        common &= set(sg)
    for v in common:
        states = [sg[v] for sg in sigs]
        if len(set(states)) == len(states):
            return True
    return False


def _check_sum(node: Sum, normalize: bool) -> None:
    ch = node.children
    m0 = ch[0].scope_mask
    for i, c in enumerate(ch):
        if c.scope_mask != m0:
            diff = m0 ^ c.scope_mask
            raise InvalidStructureError(
                f"{node.label()}: children have different scopes (not complete/smooth): "
                f"child 0 ({ch[0].label()}) has scope {_fmt_scope(m0)}, child {i} "
                f"({c.label()}) has scope {_fmt_scope(c.scope_mask)}; "
                f"variables not shared: {_fmt_scope(diff)}"
            )
    w = node.weights
    if not np.all(np.isfinite(w)):
        raise InvalidStructureError(
            f"{node.label()}: weights must be finite, got {w.tolist()[:10]}"
        )
    if np.any(w < 0):
        bad = int(np.argmin(w))
        raise InvalidStructureError(
            f"{node.label()}: weights must be non-negative, weight {bad} is {w[bad]}"
        )
    total = float(w.sum())
    if total <= 0:
        raise InvalidStructureError(f"{node.label()}: weights sum to 0 (expected a positive total)")
    if not normalize and abs(total - 1.0) > WEIGHT_TOLERANCE:
        raise InvalidStructureError(
            f"{node.label()}: weights sum to {total:.9g}, expected 1 (within "
            f"{WEIGHT_TOLERANCE:g}); pass normalize=True to normalise them"
        )


def _check_product(node: Product) -> None:
    acc = 0
    ch = node.children
    for i, c in enumerate(ch):
        shared = acc & c.scope_mask
        if shared:
            j = next(k for k in range(i) if ch[k].scope_mask & c.scope_mask)
            raise InvalidStructureError(
                f"{node.label()}: children scopes overlap (not decomposable): child {j} "
                f"({ch[j].label()}) and child {i} ({c.label()}) share variables "
                f"{_fmt_scope(ch[j].scope_mask & c.scope_mask)}"
            )
        acc |= c.scope_mask


def validate(
    root: Node, normalize: bool = False, _order: list[Node] | None = None
) -> ValidityReport:
    """Check that ``root`` is a valid SPN; raise :class:`InvalidStructureError` if not.

    Checks acyclicity, non-empty scopes, completeness of sums, decomposability of
    products, sum weights (finite, non-negative, summing to 1 unless ``normalize``),
    leaf parameters (``Leaf.check_params``), and that every variable is used with one
    value type (categorical or real) and a consistent number of states.
    (``_order``: an already known topological order of exactly the nodes reachable
    from ``root``, root last; internal, used when loading model files.)
    """
    order = topological_order(root) if _order is None else _order
    n_sum = n_prod = n_leaf = n_edges = n_det = 0
    var_kinds: dict[int, str] = {}
    var_states: dict[int, int | None] = {}
    explicit_states: dict[int, tuple[int, Node]] = {}
    max_state: dict[int, tuple[int, Node]] = {}
    first_leaf: dict[int, Node] = {}
    for node in order:
        if node.scope_mask == 0:
            raise InvalidStructureError(f"{node.label()}: empty scope")
        if isinstance(node, Sum):
            n_sum += 1
            n_edges += len(node.children)
            _check_sum(node, normalize)
            if _is_deterministic(node):
                n_det += 1
        elif isinstance(node, Product):
            n_prod += 1
            n_edges += len(node.children)
            _check_product(node)
        elif isinstance(node, Leaf):
            n_leaf += 1
            node.check_params()
            v = node.var
            vt = node.value_type
            if vt not in ("categorical", "real"):
                raise InvalidStructureError(
                    f"{node.label()}: value_type must be 'categorical' or 'real', got {vt!r}"
                )
            prev = var_kinds.get(v)
            if prev is None:
                var_kinds[v] = vt
                first_leaf[v] = node
            elif prev != vt:
                raise InvalidStructureError(
                    f"variable {v} is used as both {prev} ({first_leaf[v].label()}) and "
                    f"{vt} ({node.label()})"
                )
            if vt == "categorical":
                k = node.num_states
                from .nodes import Indicator

                if isinstance(node, Indicator):
                    ms = max_state.get(v)
                    if ms is None or node.state > ms[0]:
                        max_state[v] = (node.state, node)
                if k is not None:
                    ex = explicit_states.get(v)
                    if ex is None:
                        explicit_states[v] = (int(k), node)
                    elif ex[0] != k:
                        raise InvalidStructureError(
                            f"variable {v} has inconsistent numbers of states: {ex[0]} "
                            f"({ex[1].label()}) and {k} ({node.label()})"
                        )
        else:
            raise InvalidStructureError(
                f"{node.label()}: unknown node type {type(node).__name__}"
            )
    for v, kind in var_kinds.items():
        if kind != "categorical":
            var_states[v] = None
            continue
        ex = explicit_states.get(v)
        ms = max_state.get(v)
        if ex is not None:
            if ms is not None and ms[0] >= ex[0]:
                raise InvalidStructureError(
                    f"variable {v} has {ex[0]} states ({ex[1].label()}) but "
                    f"{ms[1].label()} uses state {ms[0]}"
                )
            var_states[v] = ex[0]
        else:
            var_states[v] = ms[0] + 1 if ms is not None else None
    return ValidityReport(
        num_nodes=len(order),
        num_sums=n_sum,
        num_products=n_prod,
        num_leaves=n_leaf,
        num_edges=n_edges,
        num_vars=(max(var_kinds) + 1) if var_kinds else 0,
        var_kinds=var_kinds,
        num_states=var_states,
        deterministic_sums=n_det,
    )
