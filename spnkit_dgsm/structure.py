"""Build the DGSM network from its DSL config (``configs/dgsm.toml``).

The DGSM estimator never builds nodes itself: it loads the packaged config (or the
user's), applies the estimator's structure overrides through the DSL's key paths,
builds it with the seed and compiles it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import spnkit
from spnkit.dsl import build

from .plugin import dgsm_config_path

__all__ = ["DGSMNetwork", "build_dgsm_network", "set_class_prior"]

#: DGSM estimator parameter -> DSL key paths it overrides.
OVERRIDE_KEYS: dict[str, tuple[str, ...]] = {
    "views": ("blocks[views].partition.views",),
    "view_mixtures": ("blocks[views].generator.mixtures", "blocks[views].generator.input_mixtures"),
    "view_top_sums": ("blocks[views].generator.top_sums",),
    "class_decompositions": ("blocks[place].generator.decompositions",),
    "class_subsets": ("blocks[place].generator.subsets",),
    "class_mixtures": ("blocks[place].generator.mixtures",),
}


@dataclass
class DGSMNetwork:
    """A compiled DGSM network and where its class variable is."""

    network: Any
    class_var: int
    class_names: tuple[str, ...]
    built: Any

    def set_class_prior(self, net: Any, prior: np.ndarray) -> None:
        """Put ``prior`` (one value per class, in class order) on the root sum's weights."""
        set_class_prior(net, prior)


def set_class_prior(net: Any, prior: np.ndarray) -> None:
    """Put ``prior`` (one value per class, in class order) on the root sum's weights."""
    prior = np.asarray(prior, dtype=np.float64)
    root = int(net.root_index)
    pos = int(np.searchsorted(net.sum_nodes, root))
    if pos >= net.sum_nodes.size or net.sum_nodes[pos] != root:
        raise ValueError("the DGSM root is not a sum node; cannot set a class prior")
    lo, hi = int(net.sum_edge_ptr[pos]), int(net.sum_edge_ptr[pos + 1])
    if hi - lo != prior.size:
        raise ValueError(
            f"class prior: expected {hi - lo} values (one per root child), got {prior.size}"
        )
    w = np.array(net.weights, dtype=np.float64)
    w[lo:hi] = prior
    net.set_weights(w)


def build_dgsm_network(
    n_classes: int,
    class_names: list[str] | tuple[str, ...],
    config: str | Path | dict | None = None,
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
) -> DGSMNetwork:
    """Build and compile the DGSM network for ``class_names`` from a DSL config.

    ``overrides`` maps DGSM parameter names (``views``, ``view_mixtures``, ...; see
    :data:`OVERRIDE_KEYS`) or raw DSL key paths to values.
    """
    if len(class_names) != n_classes:
        raise ValueError(f"expected {n_classes} class names, got {len(class_names)}")
    source = dgsm_config_path() if config is None else config
    dsl_overrides: dict[str, Any] = {"root.classes": list(class_names)}
    for key, value in (overrides or {}).items():
        for path in OVERRIDE_KEYS.get(key, (key,)):
            dsl_overrides[path] = value
    views = (overrides or {}).get("views")
    if views is not None and "class_subsets" not in (overrides or {}) and config is None:
        # the packaged config splits the views into 4 subsets: fewer views, fewer subsets
        dsl_overrides["blocks[place].generator.subsets"] = max(2, min(4, int(views)))
    built = build(source, seed=seed, overrides=dsl_overrides)
    if built.class_var is None:
        raise ValueError(
            f"config {source}: expected a class_sum root (the DGSM class variable), got none"
        )
    net = spnkit.compile(built.root)
    return DGSMNetwork(net, int(built.class_var), tuple(built.class_names), built)
