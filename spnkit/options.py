"""Option types used to check config values, with key-path error messages.

Generators, partitions and leaf kinds declare their options with these classes so
the DSL can check a config before building anything and report, e.g.::

    blocks[1].generator.subsets: expected an integer >= 2, got "four"

A plugin declares ``options = {"rate": Float(min=0.0, default=1.0)}`` and receives
the checked, defaulted values as a plain dict.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .errors import ConfigError

__all__ = [
    "REQUIRED",
    "Anything",
    "Bool",
    "Choice",
    "Float",
    "Int",
    "IntList",
    "Option",
    "Str",
    "check_options",
    "fmt_value",
    "join_path",
]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""Marker default: the option must be given."""


def fmt_value(value: Any) -> str:
    """Format a config value for an error message (strings in double quotes)."""
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, (list, tuple)):
        text = json.dumps(list(value), default=str)
        return text if len(text) <= 60 else text[:57] + "..."
    return repr(value)


def join_path(path: str, key: str | int) -> str:
    """Append a key (``.name``) or an index (``[i]``) to a key path."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


class Option:
    """One checked option: a description of what is expected and a default."""

    expected = "a value"

    def __init__(self, default: Any = REQUIRED, doc: str = "") -> None:
        self.default = default
        self.doc = doc

    def fail(self, path: str, value: Any) -> ConfigError:
        return ConfigError(f"{path}: expected {self.describe()}, got {fmt_value(value)}")

    def describe(self) -> str:
        return self.expected

    def check(self, value: Any, path: str) -> Any:
        """Return the checked (possibly converted) value or raise ConfigError."""
        return value


class Int(Option):
    """An integer, optionally bounded (``min``/``max`` inclusive)."""

    def __init__(
        self, default: Any = REQUIRED, doc: str = "", min: int | None = None,
        max: int | None = None,
    ) -> None:
        super().__init__(default, doc)
        self.min, self.max = min, max

    def describe(self) -> str:
        if self.min is not None and self.max is not None:
            return f"an integer in [{self.min}, {self.max}]"
        if self.min is not None:
            return f"an integer >= {self.min}"
        if self.max is not None:
            return f"an integer <= {self.max}"
        return "an integer"

    def check(self, value: Any, path: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                if isinstance(value, np.integer):
                    value = int(value)
                else:
                    raise self.fail(path, value)
        if (self.min is not None and value < self.min) or (
            self.max is not None and value > self.max
        ):
            raise self.fail(path, value)
        return int(value)


class Float(Option):
    """A real number, optionally bounded (inclusive)."""

    def __init__(
        self, default: Any = REQUIRED, doc: str = "", min: float | None = None,
        max: float | None = None,
    ) -> None:
        super().__init__(default, doc)
        self.min, self.max = min, max

    def describe(self) -> str:
        if self.min is not None and self.max is not None:
            return f"a number in [{self.min}, {self.max}]"
        if self.min is not None:
            return f"a number >= {self.min}"
        if self.max is not None:
            return f"a number <= {self.max}"
        return "a number"

    def check(self, value: Any, path: str) -> float:
        if isinstance(value, bool):
            raise self.fail(path, value)
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise self.fail(path, value) from None
        if isinstance(value, str) or np.isnan(v):
            raise self.fail(path, value)
        if (self.min is not None and v < self.min) or (self.max is not None and v > self.max):
            raise self.fail(path, value)
        return v


class Bool(Option):
    expected = "true or false"

    def check(self, value: Any, path: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(path, value)
        return value


class Str(Option):
    expected = "a string"

    def check(self, value: Any, path: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(path, value)
        return value


class Choice(Option):
    """One of a fixed set of strings."""

    def __init__(self, choices: Sequence[str], default: Any = REQUIRED, doc: str = "") -> None:
        super().__init__(default, doc)
        self.choices = tuple(choices)

    def describe(self) -> str:
        return "one of " + ", ".join(json.dumps(c) for c in self.choices)

    def check(self, value: Any, path: str) -> str:
        if value not in self.choices or not isinstance(value, str):
            raise self.fail(path, value)
        return value


class IntList(Option):
    """A list of integers (each >= ``min`` if given)."""

    def __init__(self, default: Any = REQUIRED, doc: str = "", min: int | None = None) -> None:
        super().__init__(default, doc)
        self.item = Int(min=min)

    def describe(self) -> str:
        return f"a list of {self.item.describe().replace('an integer', 'integers')}"

    def check(self, value: Any, path: str) -> list[int]:
        if not isinstance(value, (list, tuple)):
            raise self.fail(path, value)
        return [self.item.check(v, join_path(path, i)) for i, v in enumerate(value)]


class Anything(Option):
    """Any value; the consumer checks it (e.g. nested node lists)."""


def check_options(
    schema: Mapping[str, Option], given: Mapping[str, Any], path: str,
    ignore: Sequence[str] = ("kind",),
) -> dict[str, Any]:
    """Check ``given`` against ``schema``: unknown keys, missing required ones, types.

    Returns a new dict with every schema key present (defaults filled in).
    """
    if not isinstance(given, Mapping):
        raise ConfigError(f"{path}: expected a table, got {fmt_value(given)}")
    for key in given:
        if key not in schema and key not in ignore:
            known = ", ".join(sorted(schema)) or "(none)"
            raise ConfigError(
                f"{join_path(path, str(key))}: unknown key; expected one of {known}"
            )
    out: dict[str, Any] = {}
    for key, opt in schema.items():
        p = join_path(path, key)
        if key in given:
            out[key] = opt.check(given[key], p)
        elif opt.default is REQUIRED:
            raise ConfigError(f"{p}: missing; expected {opt.describe()}")
        else:
            out[key] = opt.default
    return out
