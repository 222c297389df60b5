"""Plugins: the pluggy manager and the registry of what plugins provide.

Nothing is registered at import time. :func:`get_plugin_manager` builds a pluggy
manager (entry points of group ``spnkit`` plus any plugin objects given), and
:class:`Registry` runs the registration hooks once per plugin, one table per
category (:data:`CATEGORIES`: leaf kinds, generators, partitions, tasks, CLI
commands; plugins add categories with ``spnkit_categories``). :func:`get_registry`
caches the default registry; :func:`reset_registry` drops that cache (tests).

- :mod:`spnkit.plugins.entries`: the entry types and the table of categories;
- :mod:`spnkit.plugins.manager`: entry points, first-party names, import failures;
- :mod:`spnkit.plugins.registry`: the registry and its isolation rules (a failing
  plugin is skipped naming itself, any exception at import included; a name two
  third parties register raises only when used; first-party names cannot be
  shadowed; :attr:`Registry.problems` lists everything, ``spnkit plugins --check``
  prints it; nothing falls back silently to the built-ins).
"""

from .entries import (
    CATEGORIES,
    Category,
    CliCommand,
    GeneratorKind,
    LeafKind,
    PartitionKind,
    PluginConflictError,
    PluginFailureWarning,
    PluginInfo,
    Registered,
)
from .manager import (
    BUILTINS_NAME,
    ENTRY_POINT_GROUP,
    SpnkitPluginManager,
    get_plugin_manager,
    is_first_party,
)
from .registry import NameTable, Registry, get_registry, make_registry, reset_registry

__all__ = [
    "BUILTINS_NAME",
    "CATEGORIES",
    "ENTRY_POINT_GROUP",
    "Category",
    "CliCommand",
    "GeneratorKind",
    "LeafKind",
    "NameTable",
    "PartitionKind",
    "PluginConflictError",
    "PluginFailureWarning",
    "PluginInfo",
    "Registered",
    "Registry",
    "SpnkitPluginManager",
    "get_plugin_manager",
    "get_registry",
    "is_first_party",
    "make_registry",
    "reset_registry",
]
