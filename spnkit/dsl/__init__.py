"""Declarative structure DSL: configs in TOML, YAML, JSON or dicts (docs/dsl.md).

- :func:`load_config(path_or_dict, overrides=None)` -> :class:`NetworkSpec` (checked);
- ``spec.build(seed)`` or :func:`build(config, seed=0, overrides=None)` ->
  :class:`BuiltNetwork` (root, variables, class variable and names, block outputs);
- :class:`NetworkBuilder`: the same from Python.
"""

from .build import BlockOutputs, BuiltNetwork, Variable, build_network, structure_counts
from .builder import NetworkBuilder
from .loader import apply_overrides, build, load_config, loads_config, read_config
from .spec import BlockSpec, KindSpec, NetworkSpec, RootSpec, VariableSpec, check_config

__all__ = [
    "BlockOutputs",
    "BlockSpec",
    "BuiltNetwork",
    "KindSpec",
    "NetworkBuilder",
    "NetworkSpec",
    "RootSpec",
    "Variable",
    "VariableSpec",
    "apply_overrides",
    "build",
    "build_network",
    "check_config",
    "load_config",
    "loads_config",
    "read_config",
    "structure_counts",
]
