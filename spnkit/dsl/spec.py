"""Checking a structure config into a :class:`NetworkSpec` (see docs/dsl.md for every key)."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError
from ..limits import Limits, get_limits, refuse
from ..options import Bool, Choice, Int, Str, check_options, fmt_value, join_path

__all__ = ["BlockSpec", "KindSpec", "NetworkSpec", "RootSpec", "VariableSpec", "check_config"]

TOP_KEYS = ("name", "description", "seed", "limits", "variables", "blocks", "root")
BLOCK_KEYS = ("name", "over", "partition", "generator", "per_class")
ROOT_KINDS = ("output", "sum", "product", "class_sum")


@dataclass(frozen=True)
class VariableSpec:
    """A group of ``count`` variables with one leaf kind (checked leaf options)."""

    name: str
    count: int
    leaf: str
    options: dict[str, Any]
    num_states: int | None
    path: str


@dataclass(frozen=True)
class KindSpec:
    """A ``{kind = ..., ...}`` table: the registered name and its checked options."""

    kind: str
    options: dict[str, Any]
    path: str


@dataclass(frozen=True)
class BlockSpec:
    """One ``[[blocks]]`` entry."""

    name: str
    over: tuple[str, ...]
    generator: KindSpec
    partition: KindSpec | None
    per_class: bool
    path: str


@dataclass(frozen=True)
class RootSpec:
    """The ``[root]`` table. ``classes`` holds the class names for ``class_sum``."""

    kind: str
    over: tuple[str, ...]
    var: str | None = None
    classes: tuple[str, ...] = ()
    prior: tuple[float, ...] | None = None
    weights: str = "random"


@dataclass(frozen=True)
class NetworkSpec:
    """A checked config. ``build(seed)`` turns it into a :class:`BuiltNetwork`.

    ``raw`` is the config as given (after overrides); ``with_overrides`` returns
    a new spec with some values replaced by key path.
    """

    name: str
    description: str
    seed: int
    variables: tuple[VariableSpec, ...]
    blocks: tuple[BlockSpec, ...]
    root: RootSpec
    raw: dict[str, Any] = field(repr=False)
    registry: Any = field(default=None, repr=False, compare=False)
    #: the config's ``limits`` table (size limits raised for this network, see spnkit.limits)
    limits: dict[str, int] = field(default_factory=dict, repr=False, compare=False)

    def build(self, seed: int | None = None, registry: Any = None,
              limits: Mapping[str, int] | None = None):
        """Build the network (deterministic given the seed; default: the config's ``seed``).

        ``limits`` raises size limits for this build (see :mod:`spnkit.limits`).
        """
        from .build import build_network

        return build_network(self, seed=seed, registry=registry, limits=limits)

    def with_overrides(self, overrides: Mapping[str, Any]) -> NetworkSpec:
        """A new spec with values replaced, e.g. ``{"blocks[views].partition.views": 4}``."""
        from .loader import apply_overrides

        return check_config(apply_overrides(self.raw, overrides), registry=self.registry)

    def to_dict(self) -> dict[str, Any]:
        """A deep copy of the config dict this spec was checked from."""
        return copy.deepcopy(self.raw)


def _kind_table(value: Any, path: str, category: str, registry: Any) -> KindSpec:
    if isinstance(value, str):
        value = {"kind": value}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{path}: expected a table with a kind, got {fmt_value(value)}")
    if "kind" not in value:
        raise ConfigError(f"{join_path(path, 'kind')}: missing; expected the name of a "
                          f"registered {category.rstrip('s')}")
    entry = registry.lookup(category, value["kind"], join_path(path, "kind"))
    opts = check_options(entry.options, value, path)
    return KindSpec(entry.name, opts, path)


def _names(value: Any, path: str) -> tuple[str, ...]:
    if isinstance(value, str) and value:
        return (value,)
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        return tuple(value)
    raise ConfigError(f"{path}: expected a name or a list of names, got {fmt_value(value)}")


def _check_variables(value: Any, registry: Any) -> list[VariableSpec]:
    if isinstance(value, Mapping):
        items = [(str(k), v, join_path("variables", str(k))) for k, v in value.items()]
    elif isinstance(value, (list, tuple)):
        items = []
        for i, v in enumerate(value):
            p = join_path("variables", i)
            if not isinstance(v, Mapping) or not isinstance(v.get("name"), str):
                raise ConfigError(f"{join_path(p, 'name')}: expected a string, got "
                                  f"{fmt_value(v.get('name') if isinstance(v, Mapping) else v)}")
            items.append((v["name"], {k: x for k, x in v.items() if k != "name"}, p))
    else:
        raise ConfigError(f"variables: expected a table of variable groups, got {fmt_value(value)}")
    if not items:
        raise ConfigError("variables: expected at least one variable group, got none")
    out = []
    seen: set[str] = set()
    for name, table, p in items:
        if name in seen:
            raise ConfigError(f"{p}: duplicate variable group name {fmt_value(name)}")
        seen.add(name)
        if not isinstance(table, Mapping):
            raise ConfigError(f"{p}: expected a table, got {fmt_value(table)}")
        count = Int(default=1, min=1).check(table.get("count", 1), join_path(p, "count"))
        leaf_name = table.get("leaf", "indicator")
        lk = registry.lookup("leaf_kinds", leaf_name, join_path(p, "leaf"))
        if lk.inputs is None:
            raise ConfigError(f"{join_path(p, 'leaf')}: leaf kind {fmt_value(leaf_name)} "
                              "cannot be used in variable declarations (explicit nodes only)")
        opts = check_options(lk.options, table, p, ignore=("count", "leaf"))
        ns = lk.num_states(opts) if lk.num_states is not None else None
        out.append(VariableSpec(name, count, lk.name, opts, ns, p))
    return out


def _check_root(value: Any, blocks: list[BlockSpec], var_names: set[str]) -> RootSpec:
    if value is None:
        value = {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"root: expected a table, got {fmt_value(value)}")
    kind = Choice(ROOT_KINDS, default="output").check(value.get("kind", "output"), "root.kind")
    allowed = {"kind", "over"} | (
        {"var", "classes", "prior"} if kind == "class_sum" else set()
    ) | ({"weights"} if kind == "sum" else set())
    for key in value:
        if key not in allowed:
            raise ConfigError(f"root.{key}: unknown key for a {kind} root; expected one of "
                              f"{', '.join(sorted(allowed))}")
    over = _names(value["over"], "root.over") if "over" in value else (blocks[-1].name,)
    names = {b.name for b in blocks}
    for i, o in enumerate(over):
        if o not in names:
            op = "root.over" if isinstance(value.get("over"), str) else f"root.over[{i}]"
            raise ConfigError(f"{op}: unknown block {fmt_value(o)}; blocks: "
                              f"{', '.join(sorted(names))}")
    if kind != "class_sum":
        w = Choice(("random", "uniform"), default="random").check(
            value.get("weights", "random"), "root.weights")
        if kind == "output" and len(over) != 1:
            raise ConfigError(f"root.over: an output root takes one block, got {len(over)}")
        return RootSpec(kind, over, weights=w)
    if len(over) != 1:
        raise ConfigError(f"root.over: a class_sum root takes one per-class block, got "
                          f"{len(over)}")
    block = next(b for b in blocks if b.name == over[0])
    if not block.per_class:
        raise ConfigError(f"root.over: block {fmt_value(block.name)} must have per_class = true "
                          "to be the class_sum's children")
    var = Str(default="class").check(value.get("var", "class"), "root.var")
    if var in names:
        raise ConfigError(f"root.var: {fmt_value(var)} is a block name; expected a variable name")
    if "classes" not in value:
        raise ConfigError("root.classes: missing; expected a number of classes or a list of names")
    cl = value["classes"]
    if isinstance(cl, (list, tuple)):
        if not cl or not all(isinstance(c, str) and c for c in cl) or len(set(cl)) != len(cl):
            raise ConfigError(f"root.classes: expected a list of distinct class names, got "
                              f"{fmt_value(cl)}")
        classes = tuple(cl)
    else:
        k = Int(min=1).check(cl, "root.classes")
        classes = tuple(str(i) for i in range(k))
    prior = None
    if "prior" in value:
        pr = value["prior"]
        if (not isinstance(pr, (list, tuple)) or len(pr) != len(classes)
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0
                           for x in pr)):
            raise ConfigError(f"root.prior: expected {len(classes)} positive numbers (one per "
                              f"class), got {fmt_value(pr)}")
        total = float(sum(pr))
        prior = tuple(float(x) / total for x in pr)
    return RootSpec(kind, over, var=var, classes=classes, prior=prior)


def check_config(config: Mapping[str, Any], registry: Any = None) -> NetworkSpec:
    """Check a config dict (as loaded from TOML/YAML) and return a :class:`NetworkSpec`.

    Raises :class:`spnkit.ConfigError` whose message starts with the key path.
    """
    if registry is None:
        from ..plugins import get_registry

        registry = get_registry()
    if not isinstance(config, Mapping):
        raise ConfigError(f"config: expected a table, got {fmt_value(config)}")
    for key in config:
        if key not in TOP_KEYS:
            raise ConfigError(f"{key}: unknown key; expected one of {', '.join(TOP_KEYS)}")
    raw = copy.deepcopy(dict(config))
    name = Str(default="network").check(raw.get("name", "network"), "name")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"description: expected a string, got {fmt_value(description)}")
    seed = Int(default=0, min=0).check(raw.get("seed", 0), "seed")
    if "variables" not in raw:
        raise ConfigError("variables: missing; expected a table of variable groups")
    limits = _check_limits(raw.get("limits"))
    variables = _check_variables(raw["variables"], registry)
    total = sum(v.count for v in variables)
    if total > limits.max_variables:
        raise ConfigError("variables: " + refuse("the config declares {n} variables", total,
                                                 "max_variables", limits, config=True))
    var_names = {v.name for v in variables}
    if "blocks" not in raw:
        raise ConfigError("blocks: missing; expected a list of blocks ([[blocks]] tables)")
    bl = raw["blocks"]
    if not isinstance(bl, (list, tuple)) or not bl:
        raise ConfigError(f"blocks: expected a non-empty list of block tables, got {fmt_value(bl)}")
    root_raw = raw.get("root")
    class_sum = isinstance(root_raw, Mapping) and root_raw.get("kind") == "class_sum"
    blocks: list[BlockSpec] = []
    for i, b in enumerate(bl):
        p = join_path("blocks", i)
        if not isinstance(b, Mapping):
            raise ConfigError(f"{p}: expected a block table, got {fmt_value(b)}")
        for key in b:
            if key not in BLOCK_KEYS:
                raise ConfigError(f"{join_path(p, str(key))}: unknown key; expected one of "
                                  f"{', '.join(BLOCK_KEYS)}")
        bname = Str().check(b.get("name"), join_path(p, "name")) if "name" in b else None
        if bname is None:
            raise ConfigError(f"{join_path(p, 'name')}: missing; expected a string")
        if bname in var_names or any(x.name == bname for x in blocks):
            raise ConfigError(f"{join_path(p, 'name')}: {fmt_value(bname)} is already used by "
                              "a variable group or an earlier block")
        if "over" not in b:
            raise ConfigError(f"{join_path(p, 'over')}: missing; expected a variable group or "
                              "earlier block name (or a list of them)")
        over = _names(b["over"], join_path(p, "over"))
        known = {x.name: x for x in blocks}
        per_class = Bool(default=False).check(b.get("per_class", False), join_path(p, "per_class"))
        for j, o in enumerate(over):
            op = join_path(p, "over") if isinstance(b["over"], str) else join_path(
                join_path(p, "over"), j)
            if o not in var_names and o not in known:
                raise ConfigError(f"{op}: unknown name {fmt_value(o)}; expected a variable group "
                                  f"({', '.join(sorted(var_names))}) or an earlier block "
                                  f"({', '.join(known) or 'none yet'})")
            if o in known and known[o].per_class and not per_class:
                raise ConfigError(f"{op}: block {fmt_value(o)} is per class, so this block "
                                  "needs per_class = true too")
        if per_class and not class_sum:
            raise ConfigError(f"{join_path(p, 'per_class')}: needs a class_sum root "
                              '([root] kind = "class_sum") that says which classes to repeat over')
        if "generator" not in b:
            raise ConfigError(f"{join_path(p, 'generator')}: missing; expected a table "
                              "{kind = ..., ...}")
        gen = _kind_table(b["generator"], join_path(p, "generator"), "generators", registry)
        part = None
        if "partition" in b:
            part = _kind_table(b["partition"], join_path(p, "partition"), "partitions", registry)
        blocks.append(BlockSpec(bname, over, gen, part, per_class, p))
    root = _check_root(root_raw, blocks, var_names)
    if root.kind == "class_sum":
        declared = next((v for v in variables if v.name == root.var), None)
        if declared is not None and (
                declared.count != 1 or declared.num_states != len(root.classes)):
                raise ConfigError(
                    f"{declared.path}: the class variable needs count = 1 and "
                    f"{len(root.classes)} states (one per class), got count = {declared.count}, "
                    f"states = {declared.num_states}")
        for b in blocks:
            if root.var in b.over:
                raise ConfigError(f"{b.path}.over: the class variable {fmt_value(root.var)} "
                                  "cannot be an input of a block")
    return NetworkSpec(name, description, seed, tuple(variables), tuple(blocks), root, raw,
                       registry, dict(raw.get("limits") or {}))


def _check_limits(value: Any) -> Limits:
    if value is None:
        return get_limits()
    if not isinstance(value, Mapping):
        raise ConfigError(f"limits: expected a table such as {{max_nodes = 20000000}}, got "
                          f"{fmt_value(value)}")
    try:
        return get_limits().replace(value)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
