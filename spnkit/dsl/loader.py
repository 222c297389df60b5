"""Reading configs (TOML, YAML, JSON, dict) and applying key-path overrides."""

from __future__ import annotations

import copy
import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomllib

from ..errors import ConfigError
from .spec import NetworkSpec, check_config

__all__ = ["apply_overrides", "build", "load_config", "loads_config", "read_config"]

_TOKEN = re.compile(r"([^.\[\]]+)|\[([^\[\]]+)\]")


def loads_config(text: str, format: str = "toml") -> dict[str, Any]:
    """Parse config text (``format`` "toml", "yaml" or "json") into a plain dict."""
    try:
        if format == "toml":
            return tomllib.loads(text)
        if format in ("yaml", "yml"):
            import yaml

            data = yaml.safe_load(text)
            return {} if data is None else data
        if format == "json":
            return json.loads(text)
    except Exception as exc:  # noqa: BLE001 - parser errors of three libraries
        raise ConfigError(f"config: invalid {format.upper()}: {exc}") from None
    raise ConfigError(f'config format: expected "toml", "yaml" or "json", got {format!r}')


def read_config(path: str | os.PathLike) -> dict[str, Any]:
    """Read a config file; the format follows the suffix (.toml, .yaml/.yml, .json)."""
    p = Path(path)
    fmt = {".toml": "toml", ".yaml": "yaml", ".yml": "yaml", ".json": "json"}.get(
        p.suffix.lower())
    if fmt is None:
        raise ConfigError(f"{p}: expected a .toml, .yaml, .yml or .json file")
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read the config: {exc}") from None
    try:
        return loads_config(text, fmt)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {str(exc).removeprefix('config: ')}") from None


def _parse_path(path: str) -> list[str | int]:
    if not isinstance(path, str) or not path:
        raise ConfigError(f"override key: expected a key path such as "
                          f'"blocks[0].generator.mixtures", got {path!r}')
    out: list[str | int] = []
    pos = 0
    for m in _TOKEN.finditer(path):
        if m.start() != pos and path[pos:m.start()] != ".":
            raise ConfigError(f"override {path!r}: cannot parse the key path")
        pos = m.end()
        if m.group(1) is not None:
            out.append(m.group(1))
        else:
            sel = m.group(2)
            out.append(int(sel) if sel.lstrip("-").isdigit() else f"[{sel}]")
    if pos != len(path):
        raise ConfigError(f"override {path!r}: cannot parse the key path")
    return out


def apply_overrides(config: Mapping[str, Any], overrides: Mapping[str, Any] | None
                    ) -> dict[str, Any]:
    """A deep copy of ``config`` with values replaced by key path.

    Keys look like ``"root.classes"``, ``"blocks[0].generator.mixtures"`` or
    ``"blocks[views].partition.views"`` (a list element selected by its ``name``).
    Missing tables on the way are created.
    """
    out = copy.deepcopy(dict(config))
    for key, value in (overrides or {}).items():
        tokens = _parse_path(key)
        node: Any = out
        for depth, tok in enumerate(tokens):
            last = depth == len(tokens) - 1
            if isinstance(tok, int):
                if not isinstance(node, list) or not -len(node) <= tok < len(node):
                    raise ConfigError(f"override {key!r}: index {tok} is out of range")
                if last:
                    node[tok] = value
                else:
                    node = node[tok]
            elif tok.startswith("["):
                name = tok[1:-1]
                if not isinstance(node, list):
                    raise ConfigError(f"override {key!r}: {tok} selects from a list, but the "
                                      "value there is not a list")
                idx = [i for i, x in enumerate(node) if isinstance(x, Mapping)
                       and x.get("name") == name]
                if not idx:
                    raise ConfigError(f"override {key!r}: no element named {name!r}")
                if last:
                    node[idx[0]] = value
                else:
                    node = node[idx[0]]
            else:
                if not isinstance(node, dict):
                    raise ConfigError(f"override {key!r}: {tok!r} is inside a value that is "
                                      "not a table")
                if last:
                    node[tok] = value
                else:
                    node = node.setdefault(tok, {})
    return out


def load_config(source: str | os.PathLike | Mapping[str, Any] | NetworkSpec,
                overrides: Mapping[str, Any] | None = None, registry: Any = None
                ) -> NetworkSpec:
    """Load and check a config: a file path, a dict, or an existing :class:`NetworkSpec`.

    ``overrides`` replaces values by key path before checking, e.g.
    ``{"blocks[views].partition.views": 4, "root.classes": 3}``.
    """
    if isinstance(source, NetworkSpec):
        raw = source.raw
        registry = registry or source.registry
    elif isinstance(source, Mapping):
        raw = dict(source)
    elif isinstance(source, (str, os.PathLike)):
        raw = read_config(source)
    else:
        raise ConfigError(f"config: expected a path, a dict or a NetworkSpec, got "
                          f"{type(source).__name__}")
    return check_config(apply_overrides(raw, overrides), registry=registry)


def build(source: str | os.PathLike | Mapping[str, Any] | NetworkSpec, seed: int | None = 0,
          overrides: Mapping[str, Any] | None = None, registry: Any = None,
          limits: Mapping[str, int] | None = None):
    """Load, check and build a config in one call; returns a :class:`BuiltNetwork`.

    ``seed=None`` uses the config's own ``seed`` key. ``limits`` raises the size
    limits (``{"max_nodes": ...}``, see :mod:`spnkit.limits`) for this build.
    """
    spec = load_config(source, overrides=overrides, registry=registry)
    return spec.build(seed=seed, registry=registry, limits=limits)
