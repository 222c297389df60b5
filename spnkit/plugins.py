"""Plugin manager factory and the registry of what plugins provide.

Nothing is registered at import time. :func:`get_plugin_manager` builds a pluggy
manager (entry points of group ``spnkit`` plus any plugin objects given), and
:class:`Registry` runs the registration hooks once per plugin, owning the tables of
leaf kinds, generators, partitions, tasks and CLI commands. :func:`get_registry`
caches the default registry; :func:`reset_registry` drops that cache (tests).

Failure isolation: a plugin that cannot be imported, fails hook validation, or
raises inside a registration hook is recorded as failed (a
:class:`PluginFailureWarning` is emitted naming it) and none of its registrations
are kept; the other plugins load normally.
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
    "PluginInfo",
    "Registered",
    "Registry",
    "SpnkitPluginManager",
    "get_plugin_manager",
    "get_registry",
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
        eps = sorted(
            metadata.entry_points(group=ENTRY_POINT_GROUP),
            key=lambda ep: (ep.name != BUILTINS_NAME, ep.name),
        )
        seen: dict[str, str] = {}
        for ep in eps:
            if ep.name in seen:
                if seen[ep.name] != ep.value:  # two packages chose the same plugin name
                    pm.fail(f"{ep.name} ({ep.value})", f"entry point name {ep.name!r} is used by both "
                            f"{seen[ep.name]!r} and {ep.value!r}; only the first is loaded")
                continue  # else: the same distribution visible twice on sys.path
            seen[ep.name] = ep.value
            try:
                module = ep.load()
            except Exception as exc:  # noqa: BLE001 - report any import failure by name
                pm.modules[ep.name] = ep.value
                pm.fail(ep.name, f"could not import {ep.value}: {_describe_error(exc)}")
                continue
            _register(pm, ep.name, module)
        if pm.get_plugin(BUILTINS_NAME) is None and BUILTINS_NAME not in pm.load_failures:
            # Running from a source tree without installed metadata: still load built-ins.
            from . import builtins as _builtins

            _register(pm, BUILTINS_NAME, _builtins)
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


def _register(pm: SpnkitPluginManager, name: str, obj: Any) -> None:
    try:
        pm.register(obj, name=name)
        pm.modules[name] = _module_name(obj)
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
        self.leaf_kinds: dict[str, LeafKind] = {}
        self.generators: dict[str, GeneratorKind] = {}
        self.partitions: dict[str, PartitionKind] = {}
        self.tasks: dict[str, Any] = {}
        self.task_plugins: dict[str, str] = {}
        self.cli_commands: dict[str, CliCommand] = {}
        self.plugins: dict[str, PluginInfo] = {}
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
            except Exception as exc:  # noqa: BLE001 - isolate a broken plugin
                self._mark_failed(info, _describe_error(exc))
                continue
            info.registered = {cat: sorted(d) for cat, d in staged.items() if d}
            self.plugins[name] = info

    def _commit(self, plugin: str, staged: dict[str, dict[str, Any]]) -> None:
        for cat, entries in staged.items():
            table = getattr(self, cat)
            noun = _CATEGORIES[cat][1]
            for key in entries:
                if key in table:
                    other = self.task_plugins[key] if cat == "tasks" else table[key].plugin
                    raise PluginConflictError(
                        f"{noun} {key!r} is registered by both plugins {other!r} and {plugin!r}"
                    )
        for cat, entries in staged.items():
            getattr(self, cat).update(entries)
            if cat == "tasks":
                self.task_plugins.update({k: plugin for k in entries})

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
        result maps names to :class:`Registered` (object + plugin). A failing plugin
        is skipped with a warning; a name registered twice raises
        :class:`PluginError` naming both plugins.
        """
        hook = getattr(self.pm.hook, hook_name, None)
        if hook is None:
            raise PluginError(f"no hook named {hook_name!r} (is the plugin defining it loaded?)")
        out: dict[str, Registered] = {}
        impls = sorted(hook.get_hookimpls(), key=lambda i: self._plugin_order(i.plugin_name))
        for impl in impls:
            staged: dict[str, Registered] = {}

            def register(name: str, obj: Any, _p: str = impl.plugin_name,
                         _staged: dict[str, Registered] = staged) -> None:
                name = _check_name(name, hook_name)
                if name in _staged:
                    raise PluginError(f"{name!r} registered twice by plugin {_p!r}")
                _staged[name] = Registered(name, obj, _p)

            try:
                impl.function(*[register for _ in impl.argnames])
            except Exception as exc:  # noqa: BLE001
                warnings.warn(
                    f"spnkit plugin {impl.plugin_name!r} failed in {hook_name}: "
                    f"{_describe_error(exc)}",
                    PluginFailureWarning,
                    stacklevel=2,
                )
                continue
            for key, entry in staged.items():
                if key in out:
                    raise PluginConflictError(
                        f"{key!r} ({hook_name}) is registered by both plugins "
                        f"{out[key].plugin!r} and {entry.plugin!r}"
                    )
            out.update(staged)
        return out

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
