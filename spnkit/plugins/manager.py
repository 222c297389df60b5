"""The pluggy plugin manager: entry points of group ``spnkit`` plus given plugin objects.

Entry points of spnkit's own distribution (``builtins``, ``dgsm``, ...) load first and
their names are reserved; any exception at import (``SystemExit`` included,
``KeyboardInterrupt`` aside) marks that plugin as failed, naming it. Nothing is
loaded as a fallback: without installed entry points there are no plugins.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from importlib import metadata
from typing import Any

import pluggy

from .. import hookspecs
from .entries import PluginFailureWarning

__all__ = ["BUILTINS_NAME", "ENTRY_POINT_GROUP", "SpnkitPluginManager", "get_plugin_manager",
           "is_first_party"]

ENTRY_POINT_GROUP = "spnkit"
BUILTINS_NAME = "builtins"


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


def describe_error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def module_name(obj: Any) -> str:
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
        _register(pm, name or module_name(obj), obj)
    added: set[int] = set()
    for name, plugin in list(pm.list_name_plugin()):
        extra = getattr(plugin, "spnkit_hookspecs", None)
        if extra is None or id(extra) in added:  # two plugins may expose the same specs
            continue
        added.add(id(extra))
        try:
            pm.add_hookspecs(extra)
        except Exception as exc:  # noqa: BLE001
            bad = getattr(exc, "plugin", None)
            bad_name = pm.get_name(bad) if bad is not None else None
            pm.fail(bad_name or name, f"hookspecs of {name!r}: {describe_error(exc)}")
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
            pm.fail(ep.name, f"could not import {ep.value}: {describe_error(exc)}")
            continue
        _register(pm, ep.name, module)


def _register(pm: SpnkitPluginManager, name: str, obj: Any) -> None:
    try:
        pm.register(obj, name=name)
        pm.modules.setdefault(name, module_name(obj))
    except Exception as exc:  # noqa: BLE001 - validation errors, duplicates
        pm.fail(name, describe_error(exc))
