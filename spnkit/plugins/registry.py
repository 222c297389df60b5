"""The registry: runs every plugin's registration hooks once, one table per category.

Rules, the same for the core categories and the ones plugins define
(``spnkit_categories``):

- all or nothing per plugin: a plugin whose hook raises (anything but
  ``KeyboardInterrupt``) is marked failed, naming it, and none of its entries are kept;
- a name registered by two third-party plugins is ambiguous: it is left out of the
  table and raises :class:`PluginConflictError` naming both when it is looked up
  (``on_conflict="report"`` keeps the first instead);
- a built-in or first-party name cannot be shadowed: the third party's entry is
  ignored;
- every problem is listed in :attr:`Registry.problems` (``spnkit plugins --check``).
"""

from __future__ import annotations

import warnings
from typing import Any

from ..errors import ConfigError, PluginError
from .entries import (
    CATEGORIES,
    Category,
    PluginConflictError,
    PluginFailureWarning,
    PluginInfo,
)
from .manager import SpnkitPluginManager, describe_error, get_plugin_manager, is_first_party
from .manager import module_name as _module_name

__all__ = [
    "NameTable",
    "Registry",
    "get_registry",
    "make_registry",
    "reset_registry",
]


class NameTable(dict):
    """A category's names -> entries; an ambiguous name (registered by two third-party
    plugins) is left out and raises :class:`PluginConflictError` when it is looked up."""

    def __init__(self, noun: str) -> None:
        super().__init__()
        self.noun = noun
        self.ambiguous: dict[str, list[str]] = {}

    def conflict_error(self, key: str) -> PluginConflictError:
        who = self.ambiguous[key]
        more = f" (and {', '.join(map(repr, who[2:]))})" if who[2:] else ""
        return PluginConflictError(f"{self.noun} {key!r} is registered by both plugins "
                                   f"{who[0]!r} and {who[1]!r}{more}; uninstall one of them "
                                   "to use the name")

    def __missing__(self, key: str) -> Any:
        if key in self.ambiguous:
            raise self.conflict_error(key)
        raise KeyError(key)


def _plugin_of(entry: Any, fallback: dict[str, str], key: str) -> str:
    return getattr(entry, "plugin", None) or fallback[key]


class Registry:
    """What the loaded plugins registered, one :class:`NameTable` per category.

    Build one with :func:`make_registry` / :func:`get_registry`, or ``Registry(pm)``
    from a manager made by :func:`get_plugin_manager`. The core tables are
    attributes (``leaf_kinds``, ``generators``, ``partitions``, ``tasks``,
    ``cli_commands``); every table, plugin-defined ones included, is
    ``reg.table(name)``.
    """

    def __init__(self, pm: SpnkitPluginManager, on_conflict: str = "raise") -> None:
        if on_conflict not in ("raise", "report"):
            raise ValueError(f'on_conflict: expected "raise" or "report", got {on_conflict!r}')
        self.pm = pm
        self.on_conflict = on_conflict
        self.plugins: dict[str, PluginInfo] = {}
        #: name clashes and refused shadowing, one sentence each
        self.conflicts: list[str] = []
        self.task_plugins: dict[str, str] = {}
        for name, error in pm.load_failures.items():
            self.plugins[name] = PluginInfo(name, pm.modules.get(name, "?"), "failed", error)
        self.categories: dict[str, Category] = {c.name: c for c in CATEGORIES}
        self._add_plugin_categories()
        self.tables: dict[str, NameTable] = {c.name: NameTable(c.noun)
                                             for c in self.categories.values()}
        self._run_registration()

    # -- the core tables -------------------------------------------------------------
    leaf_kinds = property(lambda self: self.tables["leaf_kinds"])
    generators = property(lambda self: self.tables["generators"])
    partitions = property(lambda self: self.tables["partitions"])
    tasks = property(lambda self: self.tables["tasks"])
    cli_commands = property(lambda self: self.tables["cli_commands"])

    def table(self, category: str) -> NameTable:
        """The table of ``category`` (core or plugin-defined)."""
        if category not in self.tables:
            raise PluginError(f"no plugin category {category!r}; known: "
                              f"{', '.join(sorted(self.tables))}")
        return self.tables[category]

    # -- registration -------------------------------------------------------------------
    def _add_plugin_categories(self) -> None:
        for name, plugin in self.pm.list_name_plugin():
            for cat in getattr(plugin, "spnkit_categories", None) or ():
                if not isinstance(cat, Category):
                    self.conflicts.append(f"plugin {name!r}: spnkit_categories must hold "
                                          f"spnkit.plugins.Category objects, got {cat!r}")
                elif cat.name in self.categories:
                    self.conflicts.append(f"plugin category {cat.name!r} of plugin {name!r} is "
                                          "ignored: the category already exists")
                elif getattr(self.pm.hook, cat.hook, None) is None:
                    self.conflicts.append(f"plugin category {cat.name!r} of plugin {name!r}: "
                                          f"no hook {cat.hook!r} (add it to spnkit_hookspecs)")
                else:
                    self.categories[cat.name] = cat

    def _impls(self, hook_name: str) -> dict[str, Any]:
        hook = getattr(self.pm.hook, hook_name, None)
        return {} if hook is None else {i.plugin_name: i for i in hook.get_hookimpls()}

    def _run_registration(self) -> None:
        impls = {c.name: self._impls(c.hook) for c in self.categories.values()}
        for name, plugin in self.pm.list_name_plugin():
            info = PluginInfo(name, self.pm.modules.get(name, _module_name(plugin)))
            staged: dict[str, dict[str, Any]] = {}
            try:
                for cat in self.categories.values():
                    impl = impls[cat.name].get(name)
                    if impl is not None:
                        staged[cat.name] = self._call(cat, impl, name)
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # noqa: BLE001 - isolate a broken plugin (SystemExit too)
                self._mark_failed(info, str(exc) if isinstance(exc, PluginError)
                                  else describe_error(exc))
                continue
            for cat_name, entries in staged.items():
                self._commit(cat_name, entries, name)
            info.registered = {c: sorted(d) for c, d in staged.items() if d}
            self.plugins[name] = info

    @staticmethod
    def _call(cat: Category, impl: Any, plugin: str) -> dict[str, Any]:
        staged: dict[str, Any] = {}

        def put(key: str, entry: Any) -> None:
            if key in staged:
                raise PluginError(f"{cat.noun} {key!r} is registered twice by plugin {plugin!r}")
            staged[key] = entry

        register = cat.register_for(plugin, put)
        impl.function(*[register for _ in impl.argnames])
        return staged

    def _commit(self, cat_name: str, entries: dict[str, Any], plugin: str) -> None:
        table = self.tables[cat_name]
        for key in list(entries):
            if key in table.ambiguous:
                table.ambiguous[key].append(plugin)
                del entries[key]
            elif key in table:
                self._clash(cat_name, table, key, plugin)
                del entries[key]
        table.update(entries)
        if cat_name == "tasks":
            self.task_plugins.update({k: plugin for k in entries})

    def _clash(self, cat_name: str, table: NameTable, key: str, plugin: str) -> None:
        other = self.plugin_of(cat_name, key)
        if is_first_party(self.pm.modules.get(other, "")) and \
                not is_first_party(self.pm.modules.get(plugin, "")):
            self.conflicts.append(
                f"{table.noun} {key!r} of plugin {plugin!r} is ignored: the name belongs to "
                f"{other!r} (built-in and first-party names cannot be shadowed)")
            return
        if self.on_conflict == "report":
            self.conflicts.append(f"{table.noun} {key!r} is registered by both plugins "
                                  f"{other!r} and {plugin!r}; {other!r} is used")
            return
        del table[key]
        if cat_name == "tasks":
            self.task_plugins.pop(key, None)
        table.ambiguous[key] = [other, plugin]
        self.conflicts.append(str(table.conflict_error(key)).replace(
            "; uninstall", " (using it raises an error); uninstall"))

    def _mark_failed(self, info: PluginInfo, error: str) -> None:
        info.status, info.error, info.registered = "failed", error, {}
        self.plugins[info.name] = info
        warnings.warn(
            f"spnkit plugin {info.name!r} failed during registration and was skipped: {error}",
            PluginFailureWarning,
            stacklevel=3,
        )

    # -- plugin-defined hooks --------------------------------------------------------
    def collect(self, hook_name: str) -> NameTable:
        """The entries registered through ``hook_name`` (a hook added by a plugin).

        For a hook of a declared category this is that category's table; a hook
        without one is run now as an ad-hoc category under the same rules (each
        implementation gets ``register(name, obj)``; entries are :class:`Registered`).
        """
        for cat in self.categories.values():
            if cat.hook == hook_name:
                return self.tables[cat.name]
        if getattr(self.pm.hook, hook_name, None) is None:
            raise PluginError(f"no hook named {hook_name!r} (is the plugin defining it loaded?)")
        cat = Category(hook_name, hook_name, hook_name)
        table = NameTable(hook_name)
        saved, self.tables[hook_name] = self.tables.get(hook_name), table
        try:
            impls = self._impls(hook_name)
            for name, _plugin in self.pm.list_name_plugin():
                impl = impls.get(name)
                if impl is None or self.plugins.get(name, PluginInfo("", "")).status == "failed":
                    continue
                try:
                    entries = self._call(cat, impl, name)
                except KeyboardInterrupt:
                    raise
                except BaseException as exc:  # noqa: BLE001 - SystemExit too: name the plugin
                    warnings.warn(f"spnkit plugin {name!r} failed in {hook_name}: "
                                  f"{describe_error(exc)}", PluginFailureWarning, stacklevel=2)
                    continue
                self._commit(hook_name, entries, name)
        finally:
            if saved is None:
                del self.tables[hook_name]
        return table

    def plugin_hooks(self) -> list[str]:
        """Names of the registration hooks added by plugins (``spnkit_hookspecs``)."""
        core = {c.hook for c in CATEGORIES}
        return sorted(name for name, caller in vars(self.pm.hook).items()
                      if not name.startswith("_") and name not in core
                      and getattr(caller, "spec", None) is not None
                      and "register" in caller.spec.argnames)

    # -- lookups -------------------------------------------------------------------
    def lookup(self, category: str, name: Any, path: str) -> Any:
        """Return the entry ``name`` of ``category`` or raise ConfigError listing known ones
        (:class:`PluginConflictError` for an ambiguous name)."""
        table = self.table(category)
        if isinstance(name, str) and name in table:
            return table[name]
        if isinstance(name, str) and name in table.ambiguous:
            raise table.conflict_error(name)
        from ..options import fmt_value

        known = ", ".join(f"{k} ({self.plugin_of(category, k)})" for k in sorted(table))
        raise ConfigError(
            f"{path}: unknown {table.noun} {fmt_value(name)}; registered: {known or '(none)'}"
        )

    def plugin_of(self, category: str, name: str) -> str:
        """Name of the plugin that registered ``name`` in ``category``."""
        return _plugin_of(self.table(category)[name], self.task_plugins, name)

    @property
    def problems(self) -> list[str]:
        """Everything wrong with the installed plugins: failures, clashes, refused shadowing."""
        return [f"plugin {n!r} failed: {e}" for n, e in self.failed.items()] + self.conflicts

    @property
    def failed(self) -> dict[str, str]:
        """Plugins that failed (name -> error)."""
        return {n: i.error or "" for n, i in self.plugins.items() if i.status == "failed"}

    def __repr__(self) -> str:
        sizes = ", ".join(f"{k}={len(t)}" for k, t in self.tables.items())
        return f"Registry(plugins={len(self.plugins)}, {sizes})"


def make_registry(plugins: Any = (), *, load_entry_points: bool = True,
                  on_conflict: str = "raise") -> Registry:
    """A fresh registry: plugin manager from :func:`get_plugin_manager`, hooks run once."""
    return Registry(get_plugin_manager(plugins, load_entry_points=load_entry_points), on_conflict)


_default_registry: Registry | None = None


def get_registry() -> Registry:
    """The default registry (entry-point plugins), built on first use and cached."""
    global _default_registry
    if _default_registry is None:
        _default_registry = make_registry()
    return _default_registry


def reset_registry() -> None:
    """Forget the cached default registry (the next :func:`get_registry` rebuilds it)."""
    global _default_registry
    _default_registry = None

