"""Save and load networks as model files (the format: :mod:`spnkit.modelfile`).

Loading checks and validates the stored arrays themselves and lays them out with the
builder :func:`spnkit.compile` uses (``CompiledSPN.from_arrays``, no IR nodes), so a
file can never produce an invalid network. This module imports :mod:`spnkit.compiled`;
nothing there imports it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .compiled import CompiledSPN
from .compiled import compile as _compile
from .modelfile import (
    FORMAT,
    FORMAT_VERSION,
    atomic_open,
    check_output_dir,
    check_output_path,
    read_model,
)
from .structure.nodes import Node

__all__ = ["FORMAT", "FORMAT_VERSION", "atomic_open", "check_output_dir", "check_output_path",
           "from_arrays", "load", "save"]


def save(net: Any, path: str | os.PathLike, metadata: dict[str, Any] | None = None) -> None:
    """Write a compiled network (``CompiledSPN``) or an IR root to ``path`` (atomic).

    ``metadata`` (JSON-serialisable) is merged over ``net.metadata`` and stored.
    """
    if isinstance(net, Node):
        net = _compile(net)
    if not isinstance(net, CompiledSPN):
        raise TypeError(f"save: expected a CompiledSPN or a Node, got {type(net).__name__}")
    net.save(path, metadata=metadata)


def load(path: str | os.PathLike, leaf_types: dict[str, type] | None = None) -> CompiledSPN:
    """Load a model written by :func:`save`; returns a ``CompiledSPN``.

    Corrupt, truncated, foreign or newer-version files raise
    :class:`~spnkit.errors.ModelFileError`.
    """
    path = Path(path)
    doc, arrays = read_model(path)
    return CompiledSPN.from_arrays(arrays, doc, leaf_types, source=path)


def from_arrays(arrays: dict[str, np.ndarray], doc: dict[str, Any],
                leaf_types: dict[str, type] | None = None,
                source: Any = "arrays") -> CompiledSPN:
    """A ``CompiledSPN`` from the output of ``CompiledSPN.to_arrays`` (checked; see
    ``CompiledSPN.from_arrays``). ``doc`` holds at least ``node_names`` and
    ``leaf_types`` (and ``metadata``); inconsistent input raises
    :class:`~spnkit.errors.ModelFileError` naming ``source``."""
    return CompiledSPN.from_arrays(arrays, doc, leaf_types, source=source)
