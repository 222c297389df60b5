"""Export a structure to a networkx DiGraph or to Graphviz DOT (for drawing).

Nodes are numbered in topological order (children first, root last). Every graph
node carries ``kind``, ``name``, ``scope`` (sorted tuple of variable indices) and,
for leaves, ``var`` and the leaf's parameters; every edge carries ``index`` (the
child's position) and, for sum edges, ``weight``.
"""

from __future__ import annotations

import os
from typing import Any

import networkx as nx
import numpy as np

from .structure.nodes import Leaf, Node, Sum, topological_order

__all__ = ["leaf_params", "to_dot", "to_networkx", "write_dot"]


def leaf_params(leaf: Leaf) -> dict[str, Any]:
    """A leaf's parameters as plain Python values (via the leaf protocol's ``pack``)."""
    try:
        packed = type(leaf).pack([leaf])
        return {k: np.asarray(v)[0].tolist() for k, v in packed.items()}
    except Exception:  # noqa: BLE001 - a leaf type without pack: use its slots
        out: dict[str, Any] = {}
        for cls in type(leaf).__mro__:
            for s in getattr(cls, "__slots__", ()):
                if s not in ("var", "name", "scope_mask", "_frozen") and hasattr(leaf, s):
                    v = getattr(leaf, s)
                    out[s] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


def to_networkx(root: Node) -> nx.DiGraph:
    """The network as a :class:`networkx.DiGraph` (edges parent -> child).

    ``graph.graph["root"]`` is the root's id. A sum listing the same child twice
    gets one edge whose ``weight`` is the sum of both.
    """
    nodes = topological_order(root)
    ids = {id(n): i for i, n in enumerate(nodes)}
    g = nx.DiGraph(root=ids[id(root)])
    for i, n in enumerate(nodes):
        attrs: dict[str, Any] = {"kind": n.kind, "name": n.name,
                                 "scope": tuple(sorted(n.scope))}
        if isinstance(n, Leaf):
            attrs["var"] = n.var
            attrs.update(leaf_params(n))
        g.add_node(i, **attrs)
    for n in nodes:
        p = ids[id(n)]
        ws = n.weights if isinstance(n, Sum) else None
        for j, c in enumerate(n.children):
            q = ids[id(c)]
            if ws is not None:
                if g.has_edge(p, q):
                    g.edges[p, q]["weight"] += float(ws[j])
                    continue
                g.add_edge(p, q, index=j, weight=float(ws[j]))
            else:
                g.add_edge(p, q, index=j)
    return g


def _scope_text(scope: tuple[int, ...]) -> str:
    if len(scope) <= 6:
        return "{" + ",".join(map(str, scope)) + "}"
    return f"{{{scope[0]}..{scope[-1]}}} ({len(scope)} vars)"


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_dot(root: Node, max_nodes: int | None = 2000, show_scopes: bool = True) -> str:
    """Graphviz DOT text: sums as circles "+", products as "x", leaves as boxes.

    Edge labels are sum weights. Raises ValueError above ``max_nodes`` nodes
    (drawing bigger graphs is rarely useful); pass ``None`` to allow any size.
    """
    g = to_networkx(root)
    if max_nodes is not None and g.number_of_nodes() > max_nodes:
        raise ValueError(f"to_dot: the network has {g.number_of_nodes()} nodes, more than "
                         f"max_nodes={max_nodes}; pass max_nodes=None to export it anyway")
    lines = ["digraph spn {", "  rankdir=TB;", '  node [fontname="Helvetica", fontsize=10];']
    for i, a in g.nodes(data=True):
        scope = _scope_text(a["scope"]) if show_scopes else ""
        if a["kind"] == "sum":
            label, shape = "+", "circle"
        elif a["kind"] == "product":
            label, shape = "×", "circle"
        else:
            shape = "box"
            params = {k: v for k, v in a.items()
                      if k not in ("kind", "name", "scope", "var", "num_states")}
            ptxt = ", ".join(f"{k}={_short(v)}" for k, v in params.items())
            label = f"{a['kind']} X{a['var']}" + (f"\\n{ptxt}" if ptxt else "")
        if a["name"]:
            label = f"{a['name']}\\n{label}"
        if scope and a["kind"] in ("sum", "product"):
            label += f"\\n{scope}"
        lines.append(f"  n{i} [label={_quote(label)}, shape={shape}, kind={_quote(a['kind'])}];")
    for p, q, a in g.edges(data=True):
        if "weight" in a:
            lines.append(f'  n{p} -> n{q} [label="{a["weight"]:.3g}"];')
        else:
            lines.append(f"  n{p} -> n{q};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _short(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, list):
        return "[" + ",".join(_short(x) for x in v[:4]) + (",..." if len(v) > 4 else "") + "]"
    return str(v)


def write_dot(root: Node, path: str | os.PathLike, **kwargs: Any) -> None:
    """Write :func:`to_dot` to ``path`` atomically (:func:`spnkit.io.atomic_open`)."""
    from .io import atomic_open

    text = to_dot(root, **kwargs)
    with atomic_open(path, "w") as f:
        f.write(text)
