"""spnkit_dgsm's structure plugin (entry point ``dgsm`` in group ``spnkit``).

Registers, through the same hooks a third party uses:

- partition ``polar_views``: the polar grid's cells (variable ``ring * angles +
  angle``) split into ``views`` views of consecutive angle bins over all rings
  (default 21 rings x 56 angles, 8 views of 7 bins = 45 degrees);
- generator ``dgsm_view``: the dense generator with the paper's per-view defaults
  (1 decomposition, 2 subsets, 4 mixtures, 4 mixtures per single cell, 14 top sums);
- generator ``dgsm_class``: the dense generator with the paper's per-class defaults
  over the views' outputs (4 decompositions, 4 subsets, 5 mixtures, raw inputs,
  1 top sum);
- generator ``polar``: a polar region graph over grid cells (contiguous ring x angle
  regions, several decompositions each, leaf patches; see
  :mod:`spnkit_dgsm.generators.polar`);
- leaf kind ``polar_cell``: a three-state indicator cell (unknown 0, empty 1,
  occupied 2; a masked cell is missing and marginalised).

The DGSM network itself is ``configs/dgsm.toml`` (see :func:`dgsm_config_path`).
"""

from __future__ import annotations

import copy
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from spnkit import hookimpl
from spnkit.dsl.schema import Int
from spnkit.generators import DENSE_OPTIONS, generate_dense
from spnkit.plugins import Category
from spnkit.structure.nodes import Indicator

from . import hookspecs as spnkit_hookspecs
from .generators.polar import POLAR_OPTIONS, generate_polar
from .geometry import N_ANGLES, N_RINGS, N_STATES, N_VIEWS

__all__ = ["CLASS_DEFAULTS", "VIEW_DEFAULTS", "dgsm_config_path", "polar_views",
           "spnkit_categories", "spnkit_hookspecs"]

#: DGSM's completion baselines: a plugin category under spnkit's registration rules
spnkit_categories = [Category("completion_baselines", "spnkit_dgsm_register_completion_baselines",
                              "completion baseline")]

RINGS, ANGLES, VIEWS = N_RINGS, N_ANGLES, N_VIEWS
POLAR_STATES = N_STATES

VIEW_DEFAULTS = {"decompositions": 1, "subsets": 2, "mixtures": 4, "input_dist": "mixture",
                 "input_mixtures": 4, "top_sums": 14}
CLASS_DEFAULTS = {"decompositions": 4, "subsets": 4, "mixtures": 5, "input_dist": "raw",
                  "top_sums": 1}


def dgsm_config_path(name: str = "dgsm") -> Path:
    """Path of a shipped DGSM structure config: ``configs/<name>.toml`` (default ``dgsm``;
    also ``dgsm_polar``, ``dgsm_polar_grid``)."""
    path = Path(str(resources.files("spnkit_dgsm") / "configs" / f"{name}.toml"))
    if not path.is_file():
        shipped = sorted(p.stem for p in path.parent.glob("*.toml"))
        raise ValueError(f"dgsm_config_path: no shipped config {name!r}; expected one of "
                         f"{shipped}")
    return path


def polar_views(n: int, options: dict[str, Any], rng: np.random.Generator) -> list[list[int]]:
    """Split ``rings x angles`` polar cells into ``views`` views of consecutive angle bins.

    View ``v`` holds the angle bins ``a`` with ``((a - offset) mod angles) // (angles /
    views) == v``, over all rings; cell ``(ring, a)`` is input ``ring * angles + a``.
    """
    rings, angles, views, offset = (options["rings"], options["angles"], options["views"],
                                    options["offset"])
    if n != rings * angles:
        raise ValueError(f"polar_views expects rings x angles = {rings} x {angles} = "
                         f"{rings * angles} inputs, got {n}")
    if angles % views:
        raise ValueError(f"views: expected a divisor of angles = {angles}, got {views}")
    width = angles // views
    out: list[list[int]] = [[] for _ in range(views)]
    for ring in range(rings):
        for a in range(angles):
            out[((a - offset) % angles) // width].append(ring * angles + a)
    return [sorted(v) for v in out]


def _with_defaults(defaults: dict[str, Any]) -> dict[str, Any]:
    opts = {}
    for key, opt in DENSE_OPTIONS.items():
        o = copy.copy(opt)
        if key in defaults:
            o.default = defaults[key]
        opts[key] = o
    return opts


def polar_cell_inputs(var: int, options: dict[str, Any], rng: np.random.Generator) -> list:
    return [Indicator(var, s, POLAR_STATES) for s in range(POLAR_STATES)]


@hookimpl
def spnkit_register_partitions(register):
    register("polar_views", polar_views,
             options={"rings": Int(default=RINGS, min=1, doc="rings of the polar grid"),
                      "angles": Int(default=ANGLES, min=1, doc="angle bins of the polar grid"),
                      "views": Int(default=VIEWS, min=1, doc="views (must divide angles)"),
                      "offset": Int(default=0, min=0, doc="first angle bin of view 0")},
             description="polar grid cells into views of consecutive angle bins over all rings")


@hookimpl
def spnkit_register_generators(register):
    register("dgsm_view", generate_dense, options=_with_defaults(VIEW_DEFAULTS),
             description="dense generator with the DGSM per-view defaults")
    register("dgsm_class", generate_dense, options=_with_defaults(CLASS_DEFAULTS),
             description="dense generator with the DGSM per-class defaults (over views)")
    register("polar", generate_polar, options=POLAR_OPTIONS,
             description="polar region graph: ring x angle regions, several decompositions "
                         "each (cyclic angles), leaf patches")


@hookimpl
def spnkit_register_leaf_kinds(register):
    register("polar_cell", Indicator, inputs=polar_cell_inputs, options={},
             num_states=lambda o: POLAR_STATES,
             description="polar grid cell: unknown 0, empty 1, occupied 2 (indicators)")
