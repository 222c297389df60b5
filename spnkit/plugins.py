"""Plugin manager factory and the registry of what plugins provide.

Nothing is registered at import time. :func:`get_plugin_manager` builds a pluggy
manager (entry points of group ``spnkit`` plus any plugin objects given), and
:class:`Registry` runs the registration hooks once per plugin, owning the tables of
leaf kinds, generators, partitions, tasks and CLI commands. :func:`get_registry`
caches the default registry; :func:`reset_registry` drops that cache (tests).

Failure isolation: a plugin that cannot be imported (any exception, ``SystemExit``
included; ``KeyboardInterrupt`` aside), fails hook validation, or raises inside a
registration hook is recorded as failed (a :class:`PluginFailureWarning` is
emitted naming it) and none of its registrations are kept; the other plugins load
normally. A name registered by two third-party plugins is ambiguous: it is left
out of the table and raises :class:`PluginConflictError` (naming both) only when
used. Names of built-in and first-party plugins (spnkit's own distribution)
cannot be shadowed by a third party: its entry is ignored and reported. Nothing
falls back silently: without installed entry points there are no plugins (a
broken install shows). :attr:`Registry.problems` lists every problem.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import pluggy

from . import hookspecs
from .dsl.schema import Option
from .errors import ConfigError, PluginError

__all__ = [
    "ENTRY_POINT_GROUP",
    "CliCommand",
    "GeneratorKind",
    "LeafKind",
    "PartitionKind",
    "PluginConflictError",
    "PluginFailureWarning",
    "NameTable",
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

ENTRY_POINT_GROUP = "spnkit"
BUILTINS_NAME = "builtins"


class PluginConflictError(PluginError):
    """Two plugins registered the same name; the message names both."""


class PluginFailureWarning(UserWarning):
    """A plugin failed to load or register; the message names it."""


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
    """An entry registered through a plugin-defined hook (see :meth:`Registry.collect`)."""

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


class SpnkitPluginManager(pluggy.PluginManager):
    """A pluggy manager that also remembers plugins that failed to load."""

    def __init__(self) -> None:
        super().__init__(hookspecs.PROJECT_NAME)
        self.load_failures: dict[str, str] = {}
        self.modules: dict[str, str] = {}

    def fail(self, name: str, error: str) -> None:
        """Record plugin ``name`` as failed and unregister it if it was registered."""
        self.load_failures[name] = error
        plugin = self.get_plugin(name)
        if plugin is not None:
            self.unregister(plugin)
        warnings.warn(
            f"spnkit plugin {name!r} failed and was skipped: {error}",
            PluginFailureWarning,
            stacklevel=3,
        )


def _describe_error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _module_name(obj: Any) -> str:
    return getattr(obj, "__name__", None) or type(obj).__module__ + "." + type(obj).__name__


def get_plugin_manager(
    plugins: Iterable[Any] = (), *, load_entry_points: bool = True
) -> SpnkitPluginManager:
    """Build a plugin manager: entry points of group ``spnkit`` (if asked) plus ``plugins``.

    ``plugins`` holds modules/objects or ``(name, object)`` pairs. Plugin-defined
    hookspecs (a plugin attribute ``spnkit_hookspecs``) are added, then
    ``check_pending()`` runs; a plugin failing any of these steps is unregistered
    and recorded in ``pm.load_failures``.
    """
    pm = SpnkitPluginManager()
    pm.add_hookspecs(hookspecs)
    if load_entry_points:
        _load_entry_points(pm)
    for item in plugins:
        name, obj = item if isinstance(item, tuple) else (None, item)
        _register(pm, name or _module_name(obj), obj)
    for name, plugin in list(pm.list_name_plugin()):
        extra = getattr(plugin, "spnkit_hookspecs", None)
        if extra is None:
            continue
        try:
            pm.add_hookspecs(extra)
        except Exception as exc:  # noqa: BLE001
            bad = getattr(exc, "plugin", None)
            bad_name = pm.get_name(bad) if bad is not None else None
            pm.fail(bad_name or name, f"hookspecs of {name!r}: {_describe_error(exc)}")
    while True:
        try:
            pm.check_pending()
            break
        except pluggy.PluginValidationError as exc:
            name = pm.get_name(exc.plugin) or str(exc.plugin)
            pm.fail(name, f"implements an unknown hook: {exc}")
    return pm


def first_party_packages() -> frozenset[str]:
    """Top-level packages of the distribution that ships spnkit (e.g. spnkit, spnkit_dgsm)."""
    global _FIRST_PARTY
    if _FIRST_PARTY is None:
        try:
            dist_of = metadata.packages_distributions()
            dists = set(dist_of.get("spnkit", []))
            _FIRST_PARTY = frozenset(p for p, ds in dist_of.items() if dists & set(ds)) | {
                "spnkit"}
        except Exception:  # noqa: BLE001 - broken metadata: only spnkit itself
            _FIRST_PARTY = frozenset({"spnkit"})
    return _FIRST_PARTY


_FIRST_PARTY: frozenset[str] | None = None


def is_first_party(module: str) -> bool:
    """True for plugins living in the packages of spnkit's own distribution."""
    return module.split(".", 1)[0] in first_party_packages()


def _load_entry_points(pm: SpnkitPluginManager) -> None:
    eps = sorted(metadata.entry_points(group=ENTRY_POINT_GROUP),
                 key=lambda ep: (not is_first_party(ep.value), ep.name != BUILTINS_NAME,
                                 ep.name, ep.value))
    seen: dict[str, str] = {}
    for ep in eps:
        if ep.name in seen:
            if seen[ep.name] != ep.value:  # two packages chose the same plugin name
                owner = "reserved by spnkit's own plugin" if is_first_party(seen[ep.name]) \
                    else "already used by"
                pm.fail(f"{ep.name} ({ep.value})", f"entry point name {ep.name!r} is {owner} "
                        f"{seen[ep.name]!r}; {ep.value!r} is not loaded (rename its entry point)")
            continue  # else: the same distribution visible twice on sys.path
        seen[ep.name] = ep.value
        pm.modules[ep.name] = ep.value
        try:
            module = ep.load()
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - SystemExit too: name the plugin
            pm.fail(ep.name, f"could not import {ep.value}: {_describe_error(exc)}")
            continue
        _register(pm, ep.name, module)


def _register(pm: SpnkitPluginManager, name: str, obj: Any) -> None:
    try:
        pm.register(obj, name=name)
        pm.modules.setdefault(name, _module_name(obj))
    except Exception as exc:  # noqa: BLE001 - validation errors, duplicates
        pm.fail(name, _describe_error(exc))


_CATEGORIES = {
    # category -> (hook name, singular noun used in messages)
    "leaf_kinds": ("spnkit_register_leaf_kinds", "leaf kind"),
    "generators": ("spnkit_register_generators", "generator"),
    "partitions": ("spnkit_register_partitions", "partition"),
    "tasks": ("spnkit_register_tasks", "task"),
    "cli_commands": ("spnkit_register_cli_commands", "CLI command"),
}


def _check_name(name: Any, noun: str) -> str:
    if not isinstance(name, str) or not name:
        raise PluginError(f"{noun} name: expected a non-empty string, got {name!r}")
    return name


def _as_options(options: Any, noun: str, name: str) -> dict[str, Option]:
    if options is None:
        return {}
    if not isinstance(options, Mapping) or not all(isinstance(v, Option) for v in options.values()):
        raise PluginError(
            f"{noun} {name!r}: options must map keys to spnkit.dsl.schema.Option objects"
        )
    return dict(options)


def _make_register(category: str, plugin: str, staging: dict[str, Any]) -> Callable[..., None]:
    noun = _CATEGORIES[category][1]

    def put(name: str, entry: Any) -> None:
        if name in staging:
            raise PluginError(f"{noun} {name!r} is registered twice by plugin {plugin!r}")
        staging[name] = entry

    if category == "leaf_kinds":

        def register(name, leaf_class, inputs=None, options=None, description="",
                     num_states=None):
            name = _check_name(name, noun)
            if not isinstance(leaf_class, type):
                raise PluginError(f"leaf kind {name!r}: expected a Leaf class, got {leaf_class!r}")
            put(name, LeafKind(name, leaf_class, inputs, _as_options(options, noun, name),
                               description, num_states, plugin))

    elif category == "generators":

        def register(name, generate, options=None, description=""):
            name = _check_name(name, noun)
            if not callable(generate):
                raise PluginError(f"generator {name!r}: expected a callable, got {generate!r}")
            put(name, GeneratorKind(name, generate, _as_options(options, noun, name),
                                    description, plugin))

    elif category == "partitions":

        def register(name, partition, options=None, description=""):
            name = _check_name(name, noun)
            if not callable(partition):
                raise PluginError(f"partition {name!r}: expected a callable, got {partition!r}")
            put(name, PartitionKind(name, partition, _as_options(options, noun, name),
                                    description, plugin))

    elif category == "tasks":

        def register(task):
            from .tasks import Task

            if not isinstance(task, Task):
                raise PluginError(f"task: expected a spnkit.Task instance, got {task!r}")
            name = _check_name(task.name, noun)
            put(name, task)

    else:

        def register(name, configure, run, help=""):
            name = _check_name(name, noun)
            if not callable(configure) or not callable(run):
                raise PluginError(f"CLI command {name!r}: configure and run must be callables")
            put(name, CliCommand(name, configure, run, help, plugin))

    return register


class NameTable(dict):
    """A category's names -> entries; an ambiguous name (registered by two third-party
    plugins) is left out and raises :class:`PluginConflictError` when it is looked up."""

    def __init__(self, noun: str) -> None:
        super().__init__()
        self.noun = noun
        self.ambiguous: dict[str, list[str]] = {}

    def conflict_error(self, key: str) -> PluginConflictError:
        who = self.ambiguous[key]
        return PluginConflictError(f"{self.noun} {key!r} is registered by both plugins "
                                   f"{who[0]!r} and {who[1]!r}" +
                                   (f" (and {', '.join(map(repr, who[2:]))})" if who[2:] else "")
                                   + "; uninstall one of them to use the name")

    def __missing__(self, key: str) -> Any:
        if key in self.ambiguous:
            raise self.conflict_error(key)
        raise KeyError(key)


class Registry:
    """What the loaded plugins registered: leaf kinds, generators, partitions, tasks, CLI.

    Build one with :func:`make_registry` / :func:`get_registry`, or
    ``Registry(pm)`` from a manager made by :func:`get_plugin_manager`.
    ``on_conflict="raise"`` (default) raises :class:`PluginError` naming both plugins
    when a name is registered twice; ``"report"`` marks the later plugin as failed.
    """

    def __init__(self, pm: SpnkitPluginManager, on_conflict: str = "raise") -> None:
        if on_conflict not in ("raise", "report"):
            raise ValueError(f'on_conflict: expected "raise" or "report", got {on_conflict!r}')
        self.pm = pm
        self.on_conflict = on_conflict
        self.leaf_kinds: NameTable = NameTable("leaf kind")
        self.generators: NameTable = NameTable("generator")
        self.partitions: NameTable = NameTable("partition")
        self.tasks: NameTable = NameTable("task")
        self.task_plugins: dict[str, str] = {}
        self.cli_commands: NameTable = NameTable("CLI command")
        self.plugins: dict[str, PluginInfo] = {}
        #: name clashes and refused shadowing, one sentence each (``spnkit plugins --check``)
        self.conflicts: list[str] = []
        for name, error in pm.load_failures.items():
            self.plugins[name] = PluginInfo(name, pm.modules.get(name, "?"), "failed", error)
        self._run_registration()

    # -- registration -------------------------------------------------------------
    def _impls_by_plugin(self, hook_name: str) -> dict[str, Any]:
        hook = getattr(self.pm.hook, hook_name)
        return {impl.plugin_name: impl for impl in hook.get_hookimpls()}

    def _run_registration(self) -> None:
        impls = {cat: self._impls_by_plugin(h) for cat, (h, _) in _CATEGORIES.items()}
        for name, _plugin in self.pm.list_name_plugin():
            info = PluginInfo(name, self.pm.modules.get(name, _module_name(_plugin)))
            staged: dict[str, dict[str, Any]] = {}
            try:
                for cat in _CATEGORIES:
                    impl = impls[cat].get(name)
                    if impl is None:
                        continue
                    staged[cat] = {}
                    reg = _make_register(cat, name, staged[cat])
                    impl.function(*[reg for _ in impl.argnames])
                self._commit(name, staged)
            except PluginError as exc:
                if self.on_conflict == "raise" and isinstance(exc, PluginConflictError):
                    raise
                self._mark_failed(info, str(exc))
                continue
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # noqa: BLE001 - isolate a broken plugin (SystemExit too)
                self._mark_failed(info, _describe_error(exc))
                continue
            info.registered = {cat: sorted(d) for cat, d in staged.items() if d}
            self.plugins[name] = info

    def _commit(self, plugin: str, staged: dict[str, dict[str, Any]]) -> None:
        module = self.pm.modules.get(plugin, "")
        for cat, entries in staged.items():
            table = getattr(self, cat)
            for key in list(entries):
                if key in table.ambiguous:
                    table.ambiguous[key].append(plugin)
                    del entries[key]
                elif key in table:
                    self._clash(cat, table, key, plugin, module, entries)
            table.update(entries)
            if cat == "tasks":
                self.task_plugins.update({k: plugin for k in entries})

    def _clash(self, cat: str, table: NameTable, key: str, plugin: str, module: str,
               entries: dict[str, Any]) -> None:
        """``key`` of ``cat`` is already registered: protect first-party names, else mark
        the name ambiguous (``on_conflict="raise"``) or keep the first (``"report"``)."""
        other = self.plugin_of(cat, key)
        del entries[key]
        if is_first_party(self.pm.modules.get(other, "")) and not is_first_party(module):
            self.conflicts.append(
                f"{table.noun} {key!r} of plugin {plugin!r} is ignored: the name belongs to "
                f"{other!r} (built-in and first-party names cannot be shadowed)")
            return
        if self.on_conflict == "report":
            self.conflicts.append(f"{table.noun} {key!r} is registered by both plugins "
                                  f"{other!r} and {plugin!r}; {other!r} is used")
            return
        del table[key]
        if cat == "tasks":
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

    # -- plugin-defined hooks ------------------------------------------------------
    def collect(self, hook_name: str) -> dict[str, Registered]:
        """Run a registration hook added by a plugin (``spnkit_hookspecs``).

        Every implementation is called with a ``register(name, obj)`` callback; the
        result (a :class:`NameTable`) maps names to :class:`Registered` (object +
        plugin). The rules of the built-in categories apply: a failing plugin is
        skipped with a warning; a first-party name cannot be shadowed; a name
        registered by two third-party plugins raises :class:`PluginConflictError`
        naming both when it is looked up.
        """
        hook = getattr(self.pm.hook, hook_name, None)
        if hook is None:
            raise PluginError(f"no hook named {hook_name!r} (is the plugin defining it loaded?)")
        out = NameTable(hook_name)
        impls = sorted(hook.get_hookimpls(), key=lambda i: self._plugin_order(i.plugin_name))
        for impl in impls:
            if self.plugins.get(impl.plugin_name, PluginInfo("", "")).status == "failed":
                continue
            staged: dict[str, Registered] = {}

            def register(name: str, obj: Any, _p: str = impl.plugin_name,
                         _staged: dict[str, Registered] = staged) -> None:
                name = _check_name(name, hook_name)
                if name in _staged:
                    raise PluginError(f"{name!r} registered twice by plugin {_p!r}")
                _staged[name] = Registered(name, obj, _p)

            try:
                impl.function(*[register for _ in impl.argnames])
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # noqa: BLE001 - SystemExit too: name the plugin
                warnings.warn(
                    f"spnkit plugin {impl.plugin_name!r} failed in {hook_name}: "
                    f"{_describe_error(exc)}",
                    PluginFailureWarning,
                    stacklevel=2,
                )
                continue
            self._merge_collected(out, staged, impl.plugin_name)
        return out

    def _merge_collected(self, out: NameTable, staged: dict[str, Registered],
                         plugin: str) -> None:
        module = self.pm.modules.get(plugin, "")
        for key, entry in staged.items():
            if key in out.ambiguous:
                out.ambiguous[key].append(plugin)
            elif key not in out:
                out[key] = entry
            elif is_first_party(self.pm.modules.get(out[key].plugin, "")) and \
                    not is_first_party(module):
                continue  # a first-party name cannot be shadowed
            else:
                out.ambiguous[key] = [out.pop(key).plugin, plugin]

    def plugin_hooks(self) -> list[str]:
        """Names of the registration hooks added by plugins (``spnkit_hookspecs``)."""
        core = {h for h, _ in _CATEGORIES.values()}
        return sorted(name for name, caller in vars(self.pm.hook).items()
                      if not name.startswith("_") and name not in core
                      and getattr(caller, "spec", None) is not None
                      and "register" in caller.spec.argnames)

    def _plugin_order(self, name: str) -> int:
        names = [n for n, _ in self.pm.list_name_plugin()]
        return names.index(name) if name in names else len(names)

    # -- lookups -------------------------------------------------------------------
    def lookup(self, category: str, name: Any, path: str) -> Any:
        """Return the entry ``name`` of ``category`` or raise ConfigError listing known ones."""
        table = getattr(self, category)
        if isinstance(name, str) and name in table:
            return table[name]
        if isinstance(name, str) and name in table.ambiguous:
            raise table.conflict_error(name)
        noun = _CATEGORIES[category][1]
        from .dsl.schema import fmt_value

        known = ", ".join(f"{k} ({self.plugin_of(category, k)})" for k in sorted(table))
        raise ConfigError(
            f"{path}: unknown {noun} {fmt_value(name)}; registered: {known or '(none)'}"
        )

    def plugin_of(self, category: str, name: str) -> str:
        """Name of the plugin that registered ``name`` in ``category``."""
        if category == "tasks":
            return self.task_plugins[name]
        return getattr(self, category)[name].plugin

    @property
    def problems(self) -> list[str]:
        """Everything wrong with the installed plugins: failures, clashes, refused shadowing."""
        out = [f"plugin {n!r} failed: {e}" for n, e in self.failed.items()]
        return out + list(self.conflicts)

    @property
    def failed(self) -> dict[str, str]:
        """Plugins that failed (name -> error)."""
        return {n: i.error or "" for n, i in self.plugins.items() if i.status == "failed"}

    def __repr__(self) -> str:
        return (
            f"Registry(plugins={len(self.plugins)}, leaf_kinds={len(self.leaf_kinds)}, "
            f"generators={len(self.generators)}, partitions={len(self.partitions)}, "
            f"tasks={len(self.tasks)}, cli_commands={len(self.cli_commands)})"
        )


def make_registry(
    plugins: Iterable[Any] = (), *, load_entry_points: bool = True, on_conflict: str = "raise"
) -> Registry:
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
