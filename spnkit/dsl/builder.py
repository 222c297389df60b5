"""Python API equivalent to a config file: :class:`NetworkBuilder`.

Every method adds the same table a config would hold, so ``builder.config`` is a
plain config dict and ``builder.build(seed)`` goes through the same checks::

    nb = NetworkBuilder("toy")
    nb.variables("x", count=4, leaf="indicator", states=2)
    nb.block("mix", over="x", generator={"kind": "dense", "mixtures": 2})
    net = nb.build(seed=0)
"""

from __future__ import annotations

import copy
from typing import Any

from .loader import build as _build
from .spec import NetworkSpec, check_config

__all__ = ["NetworkBuilder"]


class NetworkBuilder:
    """Collects variables, blocks and a root; ``spec()``/``build()`` check and build them."""

    def __init__(self, name: str = "network", description: str = "", seed: int = 0) -> None:
        self.config: dict[str, Any] = {"name": name, "description": description, "seed": seed,
                                       "variables": {}, "blocks": []}

    def variables(self, name: str, count: int = 1, leaf: str = "indicator", **options: Any
                  ) -> NetworkBuilder:
        """Declare a group of ``count`` variables with a leaf kind and its options."""
        self.config["variables"][name] = {"count": count, "leaf": leaf, **options}
        return self

    def block(self, name: str, over: str | list[str], generator: dict[str, Any] | str,
              partition: dict[str, Any] | str | None = None, per_class: bool = False
              ) -> NetworkBuilder:
        """Add a block made by ``generator`` over variable groups or earlier blocks."""
        b: dict[str, Any] = {"name": name, "over": over, "generator": generator}
        if partition is not None:
            b["partition"] = partition
        if per_class:
            b["per_class"] = True
        self.config["blocks"].append(b)
        return self

    def root(self, kind: str = "output", **options: Any) -> NetworkBuilder:
        """Set the root (``kind`` output, sum, product or class_sum, plus its keys)."""
        self.config["root"] = {"kind": kind, **options}
        return self

    def class_root(self, classes: int | list[str], var: str = "class", over: str | None = None,
                   prior: list[float] | None = None) -> NetworkBuilder:
        """A class_sum root: ``sum_c prior_c * [Y = c] * block_c``."""
        r: dict[str, Any] = {"kind": "class_sum", "var": var, "classes": classes}
        if over is not None:
            r["over"] = over
        if prior is not None:
            r["prior"] = prior
        self.config["root"] = r
        return self

    def spec(self, registry: Any = None) -> NetworkSpec:
        """Check the collected config."""
        return check_config(copy.deepcopy(self.config), registry=registry)

    def build(self, seed: int | None = 0, registry: Any = None):
        """Check and build; returns a :class:`spnkit.dsl.BuiltNetwork`."""
        return _build(copy.deepcopy(self.config), seed=seed, registry=registry)
