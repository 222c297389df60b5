"""Look-up of completion baselines registered through the DGSM plugin hook."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from spnkit.errors import PluginError

HOOK = "spnkit_dgsm_register_completion_baselines"
REPRESENTATIONS = ("polar", "cartesian")

__all__ = ["CompletionBaseline", "CompletionEntry", "completion_baselines"]


@dataclass(frozen=True)
class CompletionBaseline:
    """What a plugin registers: how to build a completer and which grids it fills.

    ``factory(**params)`` builds an object with ``fit`` / ``complete``; it gets ``seed``
    and ``quick`` keywords when its signature accepts them. ``slow=True`` lets a quick
    run limit the number of test samples.
    """

    factory: Callable[..., Any]
    representations: tuple[str, ...] = ("polar",)
    description: str = ""
    slow: bool = False

    def __post_init__(self) -> None:
        if not callable(self.factory):
            raise PluginError(f"completion baseline factory must be callable; got {self.factory!r}")
        bad = [r for r in self.representations if r not in REPRESENTATIONS]
        if bad or not self.representations:
            raise PluginError(
                f"representations must be a non-empty subset of {REPRESENTATIONS}; "
                f"got {self.representations!r}"
            )


@dataclass(frozen=True)
class CompletionEntry:
    """A registered completion baseline with its name and the plugin that provided it."""

    name: str
    factory: Callable[..., Any]
    representations: tuple[str, ...]
    description: str
    slow: bool
    plugin: str

    def create(self, **params: Any) -> Any:
        """Build the completer, passing only the keywords its factory accepts."""
        try:
            sig = inspect.signature(self.factory)
        except (TypeError, ValueError):
            return self.factory()
        if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
            return self.factory(**params)
        return self.factory(**{k: v for k, v in params.items() if k in sig.parameters})


def _normalise(name: str, obj: Any, plugin: str) -> CompletionEntry:
    if isinstance(obj, CompletionBaseline):
        spec = obj
    elif hasattr(obj, "factory"):
        spec = CompletionBaseline(
            obj.factory,
            tuple(getattr(obj, "representations", ("polar",))),
            str(getattr(obj, "description", "")),
            bool(getattr(obj, "slow", False)),
        )
    elif callable(obj):
        spec = CompletionBaseline(obj)
    else:
        raise PluginError(
            f"completion baseline {name!r} from plugin {plugin!r}: expected a "
            f"CompletionBaseline or a factory callable, got {obj!r}"
        )
    return CompletionEntry(
        name, spec.factory, tuple(spec.representations), spec.description, spec.slow, plugin
    )


def completion_baselines(registry: Any = None) -> dict[str, CompletionEntry]:
    """All completion baselines registered through the hook, by name.

    ``registry`` is a :class:`spnkit.plugins.Registry` (default: the cached
    :func:`spnkit.plugins.get_registry`). No silent fallback: without the DGSM hook
    (a broken install) this raises :class:`PluginError`; a name two third-party
    plugins register raises :class:`spnkit.plugins.PluginConflictError` when looked up.
    """
    from spnkit import plugins

    reg = registry if registry is not None else plugins.get_registry()
    found = reg.collect(HOOK)
    out = plugins.NameTable("completion baseline")
    out.ambiguous = found.ambiguous
    out.update({name: _normalise(name, r.obj, r.plugin) for name, r in found.items()})
    return out
