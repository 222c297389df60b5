"""Building a checked :class:`NetworkSpec` into nodes: :func:`build_network` -> BuiltNetwork."""

from __future__ import annotations

import inspect
import zlib
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, PluginError
from ..limits import Limits, get_limits, refuse
from ..generators.common import BuildContext, InputGroup, make_sum
from ..structure.nodes import Indicator, Node, Product, Sum, topological_order
from .spec import NetworkSpec

__all__ = ["BlockOutputs", "BuiltNetwork", "Variable", "build_network", "structure_counts"]


@dataclass(frozen=True)
class Variable:
    """One variable of a built network: its index, name, group, leaf kind, states."""

    index: int
    name: str
    group: str
    leaf: str
    num_states: int | None


@dataclass(frozen=True)
class BlockOutputs:
    """The output nodes of one block.

    ``parts[c]`` (``c`` a class index, or ``None`` for a block shared by all
    classes) is a tuple with one entry per partition part, each a tuple of nodes.
    """

    name: str
    per_class: bool
    parts: dict[int | None, tuple[tuple[Node, ...], ...]]

    def outputs(self, class_index: int | None = None) -> tuple[tuple[Node, ...], ...]:
        """The parts of this block (for ``class_index`` if the block is per class)."""
        return self.parts[class_index if self.per_class else None]


@dataclass(frozen=True)
class BuiltNetwork:
    """A network built from a config.

    - ``root``: the root node; ``variables``: one :class:`Variable` per index;
      ``groups``: group name -> variable indices.
    - ``class_var``: index of the class variable Y (``None`` without a class_sum
      root), ``class_names``, ``class_prior`` (the root weights).
    - ``class_blocks[c]``: the sub-network over the non-class variables for class
      ``c`` (the root is ``sum_c prior_c * Product([Indicator(Y, c), class_blocks[c]])``).
    - ``blocks``: block name -> :class:`BlockOutputs`.
    """

    root: Node
    variables: tuple[Variable, ...]
    groups: dict[str, tuple[int, ...]]
    class_var: int | None
    class_names: tuple[str, ...]
    class_prior: np.ndarray | None
    class_blocks: tuple[Node, ...]
    blocks: dict[str, BlockOutputs]
    seed: int
    spec: NetworkSpec = field(repr=False)

    @property
    def num_variables(self) -> int:
        return len(self.variables)

    @property
    def num_states(self) -> list[int | None]:
        """States per variable (``None`` for real-valued ones)."""
        return [v.num_states for v in self.variables]

    def counts(self) -> dict[str, int]:
        """Node and weight counts of the whole network (see :func:`structure_counts`)."""
        return structure_counts(self.root)

    def __repr__(self) -> str:
        c = self.counts()
        return (f"BuiltNetwork({self.spec.name!r}, seed={self.seed}, variables="
                f"{self.num_variables}, nodes={c['nodes']}, class_var={self.class_var})")


def structure_counts(root: Node) -> dict[str, int]:
    """Counts of reachable nodes by kind, ``nodes``, ``edges`` and ``weights`` (sum edges)."""
    nodes = topological_order(root)
    kinds = Counter(n.kind for n in nodes)
    out = {"nodes": len(nodes), "sums": kinds.get("sum", 0), "products": kinds.get("product", 0),
           "leaves": len(nodes) - kinds.get("sum", 0) - kinds.get("product", 0)}
    for k, v in sorted(kinds.items()):
        if k not in ("sum", "product"):
            out[k + "s" if not k.endswith("s") else k] = v
    out["edges"] = sum(len(n.children) for n in nodes)
    out["weights"] = sum(len(n.children) for n in nodes if n.kind == "sum")
    return out


def _rng(seed: int, *key: Any) -> np.random.Generator:
    """An independent stream per (seed, key): changing one block leaves the others alone."""
    words = [seed] + [zlib.crc32(repr(k).encode()) for k in key]
    return np.random.default_rng(np.random.SeedSequence(words))


def _wants_context(fn: Any) -> bool:
    try:
        return "context" in inspect.signature(fn).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins without signature
        return False


def _check_parts(parts: Any, n: int, path: str, entry: Any) -> list[list[int]]:
    who = f'partition "{entry.name}" (plugin {entry.plugin})'
    if not isinstance(parts, (list, tuple)) or not parts:
        raise PluginError(f"{path}: {who} returned {parts!r}; expected a non-empty list of lists")
    seen = np.zeros(n, dtype=bool)
    out = []
    for i, part in enumerate(parts):
        part = [int(x) for x in part]
        if not part:
            raise ConfigError(f"{path}: part {i} is empty")
        for x in part:
            if not 0 <= x < n:
                raise ConfigError(f"{path}: part {i} holds input {x}, but the block has "
                                  f"{n} inputs (0..{n - 1})")
            if seen[x]:
                raise ConfigError(f"{path}: input {x} is in more than one part")
            seen[x] = True
        out.append(part)
    if not seen.all():
        missing = np.flatnonzero(~seen)[:8].tolist()
        raise ConfigError(f"{path}: inputs {missing} are in no part (a partition must cover "
                          f"all {n} inputs)")
    return out


class _Budget:
    """Running node / edge / weight counts of a build, checked against the size limits.

    Generators with an ``estimate_size(input_sizes, options)`` attribute are checked
    before they build; the others after each block (bounding growth per block).
    """

    _LIMIT = {"nodes": "max_nodes", "edges": "max_edges", "weights": "max_params"}

    def __init__(self, limits: Limits) -> None:
        self.limits = limits
        self.seen: set[int] = set()
        self.counts = {"nodes": 0, "edges": 0, "weights": 0}

    def check(self, extra: dict[str, int], path: str, what: str) -> None:
        for key, limit in self._LIMIT.items():
            total = self.counts[key] + int(extra.get(key, 0))
            if total > getattr(self.limits, limit):
                noun = "parameters (sum weights)" if key == "weights" else key
                raise ConfigError(f"{path}: " + refuse(
                    what + " the network would have {n} " + noun, total, limit, self.limits,
                    config=True))

    def add(self, nodes: Sequence[Node]) -> None:
        """Count the nodes reachable from ``nodes`` not counted yet."""
        stack = list(nodes)
        c = self.counts
        while stack:
            n = stack.pop()
            if id(n) in self.seen:
                continue
            self.seen.add(id(n))
            ch = getattr(n, "children", ())
            c["nodes"] += 1
            c["edges"] += len(ch)
            if n.kind == "sum":
                c["weights"] += len(ch)
            stack.extend(ch)


def _leaf_budget(spec: NetworkSpec, registry: Any, budget: _Budget, seed: int) -> None:
    """Refuse before making leaves when the declared variables need too many."""
    total = 0
    for vs in spec.variables:
        lk = registry.lookup("leaf_kinds", vs.leaf, f"{vs.path}.leaf")
        per_var = len(lk.inputs(0, vs.options, _rng(seed, "probe", vs.name)))
        total += per_var * vs.count
    budget.check({"nodes": total}, "variables", "with its leaves alone")


def build_network(spec: NetworkSpec, seed: int | None = None, registry: Any = None,
                  limits: Mapping[str, int] | None = None) -> BuiltNetwork:
    """Build ``spec`` into nodes. The same spec and seed give the same network.

    The network size is checked against the size limits (:mod:`spnkit.limits`, the
    config's ``limits`` table, then ``limits``) before each block is built.
    """
    if registry is None:
        registry = spec.registry
    if registry is None:
        from ..plugins import get_registry

        registry = get_registry()
    seed = spec.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed: expected an integer >= 0, got {seed!r}")
    seed = int(seed)
    try:
        lim = get_limits().replace(spec.limits).replace(limits)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    budget = _Budget(lim)
    _leaf_budget(spec, registry, budget, seed)

    # Variables and their leaf input groups.
    variables: list[Variable] = []
    groups: dict[str, tuple[int, ...]] = {}
    group_inputs: dict[str, list[InputGroup]] = {}
    for vs in spec.variables:
        lk = registry.lookup("leaf_kinds", vs.leaf, f"{vs.path}.leaf")
        start = len(variables)
        idx = tuple(range(start, start + vs.count))
        groups[vs.name] = idx
        rng = _rng(seed, "leaves", vs.name)
        ins = []
        for j, v in enumerate(idx):
            vname = vs.name if vs.count == 1 else f"{vs.name}[{j}]"
            variables.append(Variable(v, vname, vs.name, vs.leaf, vs.num_states))
            leaves = lk.inputs(v, vs.options, rng)
            try:
                ins.append(InputGroup(leaves, var=v))
            except ValueError as exc:
                raise PluginError(f'{vs.path}: leaf kind "{lk.name}" (plugin {lk.plugin}) '
                                  f"made bad inputs for variable {v}: {exc}") from None
        group_inputs[vs.name] = ins
        budget.add([n for g in ins for n in g])
    root_spec = spec.root
    class_var = None
    n_classes = len(root_spec.classes) if root_spec.kind == "class_sum" else 0
    if root_spec.kind == "class_sum":
        if root_spec.var in groups:
            class_var = groups[root_spec.var][0]
        else:
            class_var = len(variables)
            variables.append(Variable(class_var, root_spec.var, root_spec.var, "indicator",
                                      n_classes))
            groups[root_spec.var] = (class_var,)
    name_to_var = {v.name: v.index for v in variables}

    # Blocks in config order.
    blocks: dict[str, BlockOutputs] = {}
    for bs in spec.blocks:
        gen = registry.lookup("generators", bs.generator.kind, f"{bs.generator.path}.kind")
        part_entry = None
        if bs.partition is not None:
            part_entry = registry.lookup("partitions", bs.partition.kind,
                                         f"{bs.partition.path}.kind")
        context = BuildContext(registry, bs.generator.path, name_to_var,
                               {v.index: v.num_states for v in variables})
        wants_ctx = _wants_context(gen.generate)
        estimate = getattr(gen.generate, "estimate_size", None)
        class_keys: Sequence[int | None] = range(n_classes) if bs.per_class else (None,)
        result: dict[int | None, tuple[tuple[Node, ...], ...]] = {}
        for ck in class_keys:
            inputs: list[InputGroup] = []
            for o in bs.over:
                if o in group_inputs:
                    inputs.extend(group_inputs[o])
                else:
                    inputs.extend(InputGroup(p) for p in blocks[o].outputs(ck))
            rng = _rng(seed, "block", bs.name, -1 if ck is None else ck)
            if part_entry is not None:
                try:
                    raw_parts = part_entry.partition(len(inputs), bs.partition.options, rng)
                except (ValueError, TypeError) as exc:
                    raise ConfigError(f"{bs.partition.path}: {exc}") from None
                parts = _check_parts(raw_parts, len(inputs), bs.partition.path, part_entry)
            else:
                parts = [list(range(len(inputs)))]
            outs = []
            if estimate is not None:
                est = {"nodes": 0, "edges": 0, "weights": 0}
                for part in parts:
                    one = estimate([len(inputs[k]) for k in part], bs.generator.options)
                    for key in est:
                        est[key] += one.get(key, 0)
                left = len(class_keys) - (0 if ck is None else ck)
                budget.check({k: v * left for k, v in est.items()}, bs.generator.path,
                             f"with block {bs.name!r} (generator {gen.name!r})")
            for part in parts:
                sub = [inputs[k] for k in part]
                kwargs = {"context": context} if wants_ctx else {}
                try:
                    nodes = gen.generate(sub, bs.generator.options, rng, **kwargs)
                except ConfigError:
                    raise
                except ValueError as exc:
                    raise ConfigError(f"{bs.generator.path}: {exc}") from None
                outs.append(_check_outputs(nodes, sub, bs, gen))
                budget.add(outs[-1])
            budget.check({}, bs.generator.path, f"with block {bs.name!r} (generator {gen.name!r})")
            result[ck] = tuple(outs)
        blocks[bs.name] = BlockOutputs(bs.name, bs.per_class, result)

    root, class_blocks, prior = _make_root(spec, blocks, class_var, seed)
    full = (1 << len(variables)) - 1
    if root.scope_mask != full:
        missing = [variables[i].name for i in range(len(variables))
                   if not (root.scope_mask >> i) & 1]
        shown = ", ".join(missing[:8]) + (", ..." if len(missing) > 8 else "")
        raise ConfigError(f"root: the network does not cover {len(missing)} declared "
                          f"variable(s): {shown}; use them in a block or remove them")
    return BuiltNetwork(root, tuple(variables), groups, class_var, tuple(root_spec.classes),
                        prior, class_blocks, blocks, seed, spec)


def _check_outputs(nodes: Any, inputs: Sequence[InputGroup], bs: Any, gen: Any
                   ) -> tuple[Node, ...]:
    who = f'generator "{gen.name}" (plugin {gen.plugin})'
    if isinstance(nodes, Node):
        nodes = (nodes,)
    if not isinstance(nodes, (list, tuple)) or not nodes or not all(
            isinstance(n, Node) for n in nodes):
        raise PluginError(f"{bs.generator.path}: {who} returned {type(nodes).__name__}; "
                          "expected a non-empty tuple of nodes")
    mask = 0
    for g in inputs:
        mask |= g.scope_mask
    for n in nodes:
        if n.scope_mask != mask:
            raise PluginError(f"{bs.generator.path}: {who} returned an output whose scope is "
                              "not the union of its inputs' scopes")
    return tuple(nodes)


def _make_root(spec: NetworkSpec, blocks: dict[str, BlockOutputs], class_var: int | None,
               seed: int) -> tuple[Node, tuple[Node, ...], np.ndarray | None]:
    rs = spec.root
    if rs.kind == "class_sum":
        b = blocks[rs.over[0]]
        k = len(rs.classes)
        class_blocks = []
        for c in range(k):
            nodes = [n for part in b.outputs(c) for n in part]
            if len(nodes) != 1:
                raise ConfigError(
                    f'root.over: block "{b.name}" has {len(nodes)} outputs per class; a '
                    "class_sum root needs exactly one (e.g. top_sums = 1 and no partition)")
            class_blocks.append(nodes[0])
        prior = np.asarray(rs.prior if rs.prior is not None else np.full(k, 1.0 / k))
        prods = [Product([Indicator(class_var, c, k, name=f"{rs.var}={name}"), class_blocks[c]],
                         name=f"class {name}")
                 for c, name in enumerate(rs.classes)]
        return Sum(prods, prior, name="root"), tuple(class_blocks), prior
    nodes = [n for o in rs.over for ck in blocks[o].parts for part in blocks[o].parts[ck]
             for n in part]
    if rs.kind == "output":
        if len(nodes) != 1:
            raise ConfigError(f'root.over: block "{rs.over[0]}" has {len(nodes)} outputs; an '
                              'output root needs exactly one (or use kind = "sum"/"product")')
        return nodes[0], (), None
    if rs.kind == "sum":
        if len({n.scope_mask for n in nodes}) != 1:
            raise ConfigError("root.over: a sum root needs outputs over the same variables; "
                              'these differ (use kind = "product" for disjoint parts)')
        return make_sum(nodes, np.random.default_rng([seed, 7]), rs.weights, name="root"), (), None
    mask = 0
    for n in nodes:
        if mask & n.scope_mask:
            raise ConfigError("root.over: a product root needs outputs over disjoint variables "
                              "(one output per part, e.g. top_sums = 1)")
        mask |= n.scope_mask
    return Product(nodes, name="root"), (), None
