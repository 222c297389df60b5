"""Hand-written structure given in the config as a list of explicit nodes.

Each node is a table with a unique ``name`` and a ``kind``:

- ``sum``: ``children`` (list of references) and optional ``weights`` (normalised;
  uniform if omitted);
- ``product``: ``children``;
- any registered leaf kind (``indicator``, ``categorical``, ``bernoulli``,
  ``gaussian``, or a plugin's): ``var`` plus that leaf class's constructor
  arguments (``state``, ``probs``, ``p``, ``mean``/``std``, ...).

A reference is the name of an earlier node, or ``"inputs[i][j]"`` (node ``j`` of
the block's input ``i``, e.g. a leaf made from a variable declaration or an
output of another block). ``var`` is a variable name (``"rain"``, ``"cells[5]"``)
or an integer position among the block's inputs. ``outputs`` lists the node names
returned (default: the last node).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..options import Anything, fmt_value, join_path
from ..errors import ConfigError
from ..structure.nodes import Node, Product, Sum
from .common import BuildContext, InputGroup

__all__ = ["EXPLICIT_OPTIONS", "generate_explicit"]

EXPLICIT_OPTIONS = {
    "nodes": Anything(doc="list of node tables (name, kind, children/weights or leaf params)"),
    "outputs": Anything(default=None, doc="names of the output nodes (default: the last node)"),
}

_INPUT_REF = re.compile(r"^inputs\[(\d+)\]\[(\d+)\]$")


def generate_explicit(inputs: Sequence[InputGroup], options: dict[str, Any],
                      rng: np.random.Generator, context: BuildContext) -> tuple[Node, ...]:
    """Build the nodes listed in ``options["nodes"]``; returns the ``outputs``."""
    path = join_path(context.path, "nodes")
    spec = options["nodes"]
    if not isinstance(spec, (list, tuple)) or not spec:
        raise ConfigError(f"{path}: expected a non-empty list of node tables, got "
                          f"{fmt_value(spec)}")
    made: dict[str, Node] = {}
    last: str | None = None
    for i, table in enumerate(spec):
        p = join_path(path, i)
        if not isinstance(table, dict):
            raise ConfigError(f"{p}: expected a node table, got {fmt_value(table)}")
        name = table.get("name")
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{join_path(p, 'name')}: expected a string, got "
                              f"{fmt_value(name)}")
        if name in made:
            raise ConfigError(f"{join_path(p, 'name')}: duplicate node name {fmt_value(name)}")
        kind = table.get("kind")
        if kind in ("sum", "product"):
            made[name] = _inner(kind, table, p, made, inputs)
        else:
            made[name] = _leaf(kind, table, p, inputs, context)
        last = name
    outs = options.get("outputs")
    if outs is None:
        outs = [last]
    if isinstance(outs, str):
        outs = [outs]
    opath = join_path(context.path, "outputs")
    if not isinstance(outs, (list, tuple)) or not outs:
        raise ConfigError(f"{opath}: expected a list of node names, got {fmt_value(outs)}")
    result = []
    for j, o in enumerate(outs):
        if o not in made:
            raise ConfigError(f"{join_path(opath, j)}: unknown node {fmt_value(o)}; "
                              f"defined: {', '.join(made)}")
        result.append(made[o])
    return tuple(result)


def _resolve(ref: Any, p: str, made: dict[str, Node], inputs: Sequence[InputGroup]) -> Node:
    if isinstance(ref, str):
        if ref in made:
            return made[ref]
        m = _INPUT_REF.match(ref)
        if m:
            i, j = int(m.group(1)), int(m.group(2))
            if i < len(inputs) and j < len(inputs[i]):
                return inputs[i][j]
            raise ConfigError(f"{p}: {fmt_value(ref)} is out of range (the block has "
                              f"{len(inputs)} inputs)")
    raise ConfigError(f"{p}: unknown node {fmt_value(ref)}; expected the name of an earlier "
                      'node or "inputs[i][j]"')


def _inner(kind: str, table: dict, p: str, made: dict[str, Node],
           inputs: Sequence[InputGroup]) -> Node:
    allowed = {"name", "kind", "children"} | ({"weights"} if kind == "sum" else set())
    for key in table:
        if key not in allowed:
            raise ConfigError(f"{join_path(p, key)}: unknown key; expected one of "
                              f"{', '.join(sorted(allowed))}")
    ch = table.get("children")
    cp = join_path(p, "children")
    if not isinstance(ch, (list, tuple)) or not ch:
        raise ConfigError(f"{cp}: expected a non-empty list of node names, got {fmt_value(ch)}")
    children = [_resolve(c, join_path(cp, k), made, inputs) for k, c in enumerate(ch)]
    if kind == "product":
        return Product(children, name=table["name"])
    w = table.get("weights")
    if w is None:
        return Sum(children, name=table["name"])
    wp = join_path(p, "weights")
    if (not isinstance(w, (list, tuple)) or len(w) != len(children)
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and x >= 0
                       for x in w) or sum(w) <= 0):
        raise ConfigError(f"{wp}: expected {len(children)} non-negative numbers with a "
                          f"positive total, got {fmt_value(w)}")
    return Sum(children, [float(x) for x in w], name=table["name"], normalize=True)


def _leaf(kind: Any, table: dict, p: str, inputs: Sequence[InputGroup],
          context: BuildContext) -> Node:
    lk = context.registry.lookup("leaf_kinds", kind, join_path(p, "kind"))
    params = {k: v for k, v in table.items() if k not in ("name", "kind", "var")}
    vp = join_path(p, "var")
    var = table.get("var")
    if isinstance(var, str):
        if var not in context.variables:
            raise ConfigError(f"{vp}: unknown variable {fmt_value(var)}")
        index = context.variables[var]
    elif isinstance(var, int) and not isinstance(var, bool):
        if not 0 <= var < len(inputs) or inputs[var].var is None:
            raise ConfigError(f"{vp}: expected the position of a variable input "
                              f"(0..{len(inputs) - 1}), got {var}")
        index = inputs[var].var
    else:
        raise ConfigError(f"{vp}: expected a variable name or input position, got "
                          f"{fmt_value(var)}")
    _check_states(params, context.states.get(index), p, var)
    try:
        return lk.leaf_class(index, name=table["name"], **params)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{p}: cannot build a {kind} leaf: {exc}") from None


def _check_states(params: dict, declared: int | None, p: str, var: Any) -> None:
    """A leaf's states must fit its variable's declared ``states``."""
    if declared is None:
        return
    state = params.get("state")
    if isinstance(state, int) and not isinstance(state, bool) and not 0 <= state < declared:
        raise ConfigError(f"{join_path(p, 'state')}: variable {fmt_value(var)} has {declared} "
                          f"states (0..{declared - 1}), got {state}")
    ns = params.get("num_states")
    if ns is not None and ns != declared:
        raise ConfigError(f"{join_path(p, 'num_states')}: variable {fmt_value(var)} has "
                          f"{declared} states, got num_states = {fmt_value(ns)}")
    probs = params.get("probs")
    if isinstance(probs, (list, tuple)) and len(probs) != declared:
        raise ConfigError(f"{join_path(p, 'probs')}: variable {fmt_value(var)} has {declared} "
                          f"states, got {len(probs)} probabilities")
