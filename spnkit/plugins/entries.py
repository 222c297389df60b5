"""What plugins register: one entry type per category, and the table of categories.

Each :class:`Category` names its table, its registration hook, the noun used in
messages and a factory for the ``register`` callback a hook implementation
receives. The five core categories are :data:`CATEGORIES`; a plugin adds its own
(e.g. DGSM's completion baselines) with a ``spnkit_categories`` attribute listing
:class:`Category` objects whose hook it defines in ``spnkit_hookspecs``. Every
category follows the same registration, conflict and failure rules
(:class:`~spnkit.plugins.Registry`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import PluginError
from ..options import Option

__all__ = [
    "CATEGORIES",
    "Category",
    "CliCommand",
    "GeneratorKind",
    "LeafKind",
    "PartitionKind",
    "PluginConflictError",
    "PluginFailureWarning",
    "PluginInfo",
    "Registered",
]

class PluginConflictError(PluginError):
    """Two plugins registered the same name; the message names both."""


class PluginFailureWarning(UserWarning):
    """A plugin failed to load or register; the message names it."""


#: ``put(name, entry)``: stage one entry (raises on a name the same plugin registered twice)
Put = Callable[[str, Any], None]


@dataclass(frozen=True)
class LeafKind:
    """A leaf kind usable as ``leaf = "<name>"`` in a config."""

    name: str
    leaf_class: type
    inputs: Callable[..., Any] | None
    options: Mapping[str, Option]
    description: str
    num_states: Callable[[Mapping[str, Any]], int | None] | None
    plugin: str


@dataclass(frozen=True)
class GeneratorKind:
    """A structure generator usable as ``generator = {kind = "<name>"}``."""

    name: str
    generate: Callable[..., Any]
    options: Mapping[str, Option]
    description: str
    plugin: str


@dataclass(frozen=True)
class PartitionKind:
    """A partition scheme usable as ``partition = {kind = "<name>"}``."""

    name: str
    partition: Callable[..., Any]
    options: Mapping[str, Option]
    description: str
    plugin: str


@dataclass(frozen=True)
class CliCommand:
    """A ``spnkit`` sub-command added by a plugin."""

    name: str
    configure: Callable[[Any], None]
    run: Callable[[Any], int]
    help: str
    plugin: str


@dataclass(frozen=True)
class Registered:
    """An entry of a plugin-defined category: the object a plugin registered under a name."""

    name: str
    obj: Any
    plugin: str


@dataclass
class PluginInfo:
    """What one plugin is and what it registered (``spnkit plugins`` prints these)."""

    name: str
    module: str
    status: str = "ok"  # "ok" or "failed"
    error: str | None = None
    registered: dict[str, list[str]] = field(default_factory=dict)


def check_name(name: Any, noun: str) -> str:
    """A registered name must be a non-empty string."""
    if not isinstance(name, str) or not name:
        raise PluginError(f"{noun} name: expected a non-empty string, got {name!r}")
    return name


def _as_options(options: Any, noun: str, name: str) -> dict[str, Option]:
    if options is None:
        return {}
    if not isinstance(options, Mapping) or not all(isinstance(v, Option) for v in options.values()):
        raise PluginError(f"{noun} {name!r}: options must map keys to spnkit.options.Option objects")
    return dict(options)


def _leaf_kinds(plugin: str, put: Put) -> Callable[..., None]:
    def register(name, leaf_class, inputs=None, options=None, description="", num_states=None):
        name = check_name(name, "leaf kind")
        if not isinstance(leaf_class, type):
            raise PluginError(f"leaf kind {name!r}: expected a Leaf class, got {leaf_class!r}")
        put(name, LeafKind(name, leaf_class, inputs, _as_options(options, "leaf kind", name),
                           description, num_states, plugin))

    return register


def _check_callable(noun: str, name: str, fn: Any) -> None:
    if not callable(fn):
        raise PluginError(f"{noun} {name!r}: expected a callable, got {fn!r}")


def _generators(plugin: str, put: Put) -> Callable[..., None]:
    def register(name, generate, options=None, description=""):
        name = check_name(name, "generator")
        _check_callable("generator", name, generate)
        put(name, GeneratorKind(name, generate, _as_options(options, "generator", name),
                                description, plugin))

    return register


def _partitions(plugin: str, put: Put) -> Callable[..., None]:
    def register(name, partition, options=None, description=""):
        name = check_name(name, "partition")
        _check_callable("partition", name, partition)
        put(name, PartitionKind(name, partition, _as_options(options, "partition", name),
                                description, plugin))

    return register


def _tasks(plugin: str, put: Put) -> Callable[..., None]:
    def register(task):
        from ..tasks import Task

        if not isinstance(task, Task):
            raise PluginError(f"task: expected a spnkit.Task instance, got {task!r}")
        put(check_name(task.name, "task"), task)

    return register


def _cli_commands(plugin: str, put: Put) -> Callable[..., None]:
    def register(name, configure, run, help=""):
        name = check_name(name, "CLI command")
        if not callable(configure) or not callable(run):
            raise PluginError(f"CLI command {name!r}: configure and run must be callables")
        put(name, CliCommand(name, configure, run, help, plugin))

    return register


def _generic(noun: str) -> Callable[[str, Put], Callable[..., None]]:
    def make(plugin: str, put: Put) -> Callable[..., None]:
        def register(name: str, obj: Any) -> None:
            put(check_name(name, noun), Registered(name, obj, plugin))

        return register

    return make


@dataclass(frozen=True)
class Category:
    """One kind of thing plugins register.

    ``name`` is the registry table (``reg.table(name)``), ``hook`` the registration
    hook, ``noun`` the word used in messages; ``make_register(plugin, put)``
    returns the ``register`` callback (default: ``register(name, obj)`` storing a
    :class:`Registered`).
    """

    name: str
    hook: str
    noun: str
    make_register: Callable[[str, Put], Callable[..., None]] | None = None

    def register_for(self, plugin: str, put: Put) -> Callable[..., None]:
        make = self.make_register or _generic(self.noun)
        return make(plugin, put)


#: the core categories, in registration order
CATEGORIES: tuple[Category, ...] = (
    Category("leaf_kinds", "spnkit_register_leaf_kinds", "leaf kind", _leaf_kinds),
    Category("generators", "spnkit_register_generators", "generator", _generators),
    Category("partitions", "spnkit_register_partitions", "partition", _partitions),
    Category("tasks", "spnkit_register_tasks", "task", _tasks),
    Category("cli_commands", "spnkit_register_cli_commands", "CLI command", _cli_commands),
)
