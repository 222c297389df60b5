"""Size limits on everything spnkit allocates from user input (configs, model files, nodes).

A tiny config or file can ask for billions of nodes; spnkit refuses such inputs up
front, naming the number, the limit and how to raise it, instead of growing until
the machine swaps. The defaults fit networks far larger than DGSM (55k nodes):

====================  ===========  =================================================
limit                 default      what it bounds
====================  ===========  =================================================
``max_nodes``         5 000 000    nodes of a network (built from a config or loaded)
``max_edges``         50 000 000   edges (child links) of a network
``max_params``        50 000 000   parameters (sum weights + leaf parameters)
``max_variables``     1 048 576    variable indices (a leaf's ``var`` must be below it)
``max_states``        1 048 576    states of a categorical variable / indicator
====================  ===========  =================================================

Raise a limit for the whole process with :func:`set_limits` (also a context
manager) or the environment variable ``SPNKIT_MAX_NODES`` (etc.); for one config
with the ``[limits]`` table (``limits = {max_nodes = 20000000}``) or the
``limits=`` keyword of :func:`spnkit.dsl.build`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["Limits", "get_limits", "how_to_raise", "refuse", "set_limits"]


@dataclass(frozen=True)
class Limits:
    """The size limits (see the module docstring for the defaults)."""

    max_nodes: int = 5_000_000
    max_edges: int = 50_000_000
    max_params: int = 50_000_000
    max_variables: int = 1 << 20
    max_states: int = 1 << 20

    def replace(self, values: Mapping[str, Any] | None, where: str = "limits") -> Limits:
        """A copy with ``values`` (name -> positive int) replaced; unknown names are errors."""
        if not values:
            return self
        names = [f.name for f in dataclasses.fields(self)]
        out = {}
        for k, v in values.items():
            if k not in names:
                raise ValueError(f"{where}.{k}: unknown limit; expected one of {', '.join(names)}")
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{where}.{k}: expected a positive integer, got {v!r}")
            out[k] = int(v)
        return dataclasses.replace(self, **out)


def _from_env() -> Limits:
    vals = {}
    for f in dataclasses.fields(Limits):
        raw = os.environ.get("SPNKIT_" + f.name.upper())
        if raw:
            try:
                vals[f.name] = int(raw.replace("_", ""))
            except ValueError:
                raise ValueError(f"environment SPNKIT_{f.name.upper()}: expected an integer, "
                                 f"got {raw!r}") from None
    return Limits().replace(vals, "SPNKIT_")


_current: Limits | None = None


def get_limits() -> Limits:
    """The limits in force (defaults, then ``SPNKIT_MAX_*`` variables, then :func:`set_limits`)."""
    global _current
    if _current is None:
        _current = _from_env()
    return _current


@contextlib.contextmanager
def _restore(previous: Limits) -> Iterator[Limits]:
    try:
        yield get_limits()
    finally:
        global _current
        _current = previous


def set_limits(**values: int) -> contextlib.AbstractContextManager[Limits]:
    """Raise (or lower) limits for the process, e.g. ``set_limits(max_nodes=10**8)``.

    Used as ``with set_limits(...):`` the previous limits come back at the end.
    """
    global _current
    previous = get_limits()
    _current = previous.replace(values, "set_limits")
    return _restore(previous)


def how_to_raise(name: str, config: bool = False) -> str:
    """The sentence telling how to raise limit ``name`` (ends every refusal message)."""
    ways = [f"spnkit.limits.set_limits({name}=...)", f"SPNKIT_{name.upper()}=..."]
    if config:
        ways.insert(0, f"limits = {{{name} = ...}} in the config (or build(..., "
                       f"limits={{'{name}': ...}}))")
    return "raise it with " + ", ".join(ways[:-1]) + " or " + ways[-1]


def refuse(what: str, number: int, name: str, limits: Limits | None = None,
           config: bool = False) -> str:
    """Message: ``<what with {n} replaced by number>, over the limit <name> = <limit>; raise
    it with ...`` (``what`` without ``{n}`` gets the number appended)."""
    limit = getattr(limits or get_limits(), name)
    text = what.format(n=f"{number:,}") if "{n}" in what else f"{what} {number:,}"
    return f"{text}, over the limit {name} = {limit:,}; {how_to_raise(name, config)}"
