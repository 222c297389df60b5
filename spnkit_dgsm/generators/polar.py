"""Polar region-graph generator (Poon-Domingos style, on a cyclic polar image).

The inputs of a block are cells of a polar grid of ``rings x angles`` cells; the
cell of variable ``v`` is ``c = v - origin``, ring ``c // angles``, angle bin
``c % angles`` (the DGSM layout: ``var = ring * 56 + angle``). The inputs must form a
rectangle: a contiguous range of rings times a contiguous *cyclic* range of angle
bins (e.g. one DGSM view: 21 rings x 7 bins) or every angle bin (the whole ring
band, which wraps 55 -> 0).

A **region** is a ring range x an angle arc. Every region that is not a leaf patch
has several **decompositions**, each into two sub-regions:

- along the ring axis at up to ``ring_cuts`` cut points (the ones nearest the
  middle; ``0`` = ``cuts``);
- along the angle axis at up to ``angle_cuts`` cut points (an arc), or, for a full
  circle, into two half circles starting at ``cyclic_starts`` evenly spaced angle
  bins (so half circles that wrap across bin ``angles - 1`` -> 0 exist).

A decomposition gives one product per pair of the two parts' sums; the region's
``sums`` sums mix the products of all its decompositions (``top_sums`` at the top
region: the block's outputs). Sub-regions are shared: the same rectangle reached
through different decompositions is one set of sums (a DAG, not a tree).

A **leaf patch** (at most ``leaf_rings`` x ``leaf_angles`` cells) gets ``leaf_sums``
sums over ``leaf_components`` products; each product holds one sum per cell over
that cell's input nodes (its indicators): a small mixture of fully factorised
patch distributions. A single-cell patch's sums sit directly over its input nodes.

**Locality.** With ``ring_cuts, angle_cuts >= 2`` (and ``cyclic_starts >= 2`` on a full circle),
every pair of horizontally or vertically adjacent cells of the block (including the
pair across the wrap) shares a sum whose scope is one leaf patch or just the pair:
a ring cut never separates an angle-adjacent pair, an angle cut never separates a
ring-adjacent pair, and of two distinct cut points at most one falls between the
pair. :func:`adjacent_meeting_sizes` measures this on any network.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from spnkit.dsl.schema import Int
from spnkit.generators import InputGroup, make_sum
from spnkit.generators.common import WEIGHTS_OPTION
from spnkit.structure.nodes import Node, Product, topological_order

__all__ = ["POLAR_OPTIONS", "PolarRegion", "adjacent_meeting_sizes", "generate_polar",
           "polar_regions"]

POLAR_OPTIONS = {
    "rings": Int(default=21, min=1, doc="rings of the polar grid"),
    "angles": Int(default=56, min=1, doc="angle bins of the polar grid (cyclic)"),
    "origin": Int(default=0, min=0, doc="variable index of cell (ring 0, angle 0)"),
    "sums": Int(default=4, min=1, doc="sums per inner region"),
    "top_sums": Int(default=1, min=1, doc="sums of the top region (the block's outputs)"),
    "cuts": Int(default=2, min=1, doc="cut points per axis per region (nearest the middle)"),
    "ring_cuts": Int(default=0, min=0, doc="cut points along the rings (0: cuts)"),
    "angle_cuts": Int(default=0, min=0, doc="cut points along the angles (0: cuts)"),
    "cyclic_starts": Int(default=2, min=1,
                         doc="start bins of the half-circle splits of a full circle"),
    "decompositions": Int(default=0, min=0,
                          doc="at most this many decompositions per region (0: no cap)"),
    "leaf_rings": Int(default=1, min=1, doc="rings of a leaf patch (at most)"),
    "leaf_angles": Int(default=2, min=1, doc="angle bins of a leaf patch (at most)"),
    "leaf_sums": Int(default=None, min=1, doc="sums per leaf patch (default: sums)"),
    "leaf_components": Int(default=2, min=1,
                           doc="factorised products per multi-cell leaf patch"),
    "weights": WEIGHTS_OPTION,
}

#: (first ring, number of rings, first angle bin, number of angle bins)
PolarRegion = tuple[int, int, int, int]


def _central_cuts(length: int, k: int) -> list[int]:
    """Up to ``k`` distinct cut points 1..length-1, nearest the middle first."""
    cand = sorted(range(1, length), key=lambda c: (abs(2 * c - length), c))
    return cand[:k]


def _block_rectangle(cells: Sequence[tuple[int, int]], angles: int) -> PolarRegion:
    """The rectangle (ring range x cyclic arc) the cells fill, or ValueError."""
    rings = sorted({r for r, _ in cells})
    bins = sorted({a for _, a in cells})
    r0, h = rings[0], len(rings)
    if rings != list(range(r0, r0 + h)):
        raise ValueError(f"polar: the inputs' rings {rings[:6]}... are not a contiguous range")
    w = len(bins)
    if w == angles:
        a0 = 0
    else:
        present = set(bins)
        starts = [a for a in bins if (a - 1) % angles not in present]
        if len(starts) != 1:
            raise ValueError(f"polar: the inputs' angle bins {bins[:8]}... are not one "
                             "contiguous (cyclic) range")
        a0 = starts[0]
    if len(cells) != h * w or len(set(cells)) != len(cells):
        raise ValueError(f"polar: the inputs are not a full rectangle of {h} rings x {w} "
                         f"angle bins ({len(cells)} cells given, {h * w} expected)")
    return (r0, h, a0, w)


def _normal(region: PolarRegion, angles: int) -> PolarRegion:
    r0, h, a0, w = region
    return (r0, h, 0 if w == angles else a0 % angles, w)


def _decompositions(region: PolarRegion, opts: dict[str, Any]
                    ) -> list[tuple[PolarRegion, PolarRegion]]:
    angles = opts["angles"]
    ring_cuts, angle_cuts = opts["ring_cuts"] or opts["cuts"], opts["angle_cuts"] or opts["cuts"]
    r0, h, a0, w = region
    ring_d = [((r0, c, a0, w), (r0 + c, h - c, a0, w)) for c in _central_cuts(h, ring_cuts)]
    if w == angles and w > 1:
        n = min(opts["cyclic_starts"], angles)
        half = angles // 2
        starts = sorted({(k * half) // n for k in range(n)}) if half else [0]
        ang_d = [((r0, h, s, half), (r0, h, (s + half) % angles, angles - half))
                 for s in starts]
    else:
        ang_d = [((r0, h, a0, c), (r0, h, (a0 + c) % angles, w - c))
                 for c in _central_cuts(w, angle_cuts)]
    # interleave the axes (the longer first) so a cap keeps both
    first, second = (ang_d, ring_d) if w >= h else (ring_d, ang_d)
    out = [d for pair in itertools.zip_longest(first, second) for d in pair if d is not None]
    cap = opts["decompositions"]
    out = [tuple(_normal(p, angles) for p in d) for d in out]
    return out[:cap] if cap else out


def _is_leaf(region: PolarRegion, opts: dict[str, Any]) -> bool:
    _, h, _, w = region
    if h * w == 1:
        return True
    return h <= opts["leaf_rings"] and w <= opts["leaf_angles"] and w < opts["angles"]


def polar_regions(top: PolarRegion, opts: dict[str, Any]
                  ) -> tuple[list[PolarRegion], dict[PolarRegion, list]]:
    """Every region reachable from ``top`` (breadth first) and its decompositions."""
    order = [top]
    seen = {top}
    decomps: dict[PolarRegion, list] = {}
    i = 0
    while i < len(order):
        reg = order[i]
        i += 1
        ds = [] if _is_leaf(reg, opts) else _decompositions(reg, opts)
        decomps[reg] = ds
        for d in ds:
            for part in d:
                if part not in seen:
                    seen.add(part)
                    order.append(part)
    return order, decomps


def _region_cells(region: PolarRegion, angles: int) -> list[tuple[int, int]]:
    r0, h, a0, w = region
    return [(r, (a0 + j) % angles) for r in range(r0, r0 + h) for j in range(w)]


def generate_polar(inputs: Sequence[InputGroup], options: dict[str, Any],
                   rng: np.random.Generator) -> tuple[Node, ...]:
    """Build a polar region-graph SPN over ``inputs`` (cells); returns the top sums."""
    opts = {k: options.get(k, o.default) for k, o in POLAR_OPTIONS.items()}
    rings, angles, origin = opts["rings"], opts["angles"], opts["origin"]
    wmode = opts["weights"]
    n_sums, n_leaf = opts["sums"], opts["leaf_sums"] or opts["sums"]
    if not inputs:
        raise ValueError("the polar generator needs at least one input")
    pos: dict[tuple[int, int], InputGroup] = {}
    for g in inputs:
        if g.var is None:
            raise ValueError("polar: every input must be one variable (a grid cell); got a "
                             "part of another block")
        c = g.var - origin
        if not 0 <= c < rings * angles:
            raise ValueError(f"polar: variable {g.var} is not a cell of the {rings} x {angles} "
                             f"grid starting at variable {origin}")
        if (c // angles, c % angles) in pos:
            raise ValueError(f"polar: variable {g.var} is given twice")
        pos[(c // angles, c % angles)] = g
    top = _normal(_block_rectangle(list(pos), angles), angles)
    order, decomps = polar_regions(top, opts)

    def group_nodes(cell: tuple[int, int]) -> tuple[Node, ...]:
        return tuple(pos[cell])

    built: dict[PolarRegion, tuple[Node, ...]] = {}
    for reg in sorted(order, key=lambda r: r[1] * r[3]):  # parts before the regions they split
        n_out = opts["top_sums"] if reg == top else (n_leaf if not decomps[reg] else n_sums)
        if not decomps[reg]:
            cells = _region_cells(reg, angles)
            if len(cells) == 1:
                base = group_nodes(cells[0])
            else:
                base = tuple(Product([make_sum(group_nodes(c), rng, wmode) if len(pos[c]) > 1
                                      else pos[c][0] for c in cells])
                             for _ in range(opts["leaf_components"]))
            built[reg] = tuple(make_sum(base, rng, wmode) for _ in range(n_out))
            continue
        prods = [Product([x, y]) for a, b in decomps[reg] for x in built[a] for y in built[b]]
        built[reg] = tuple(make_sum(prods, rng, wmode) for _ in range(n_out))
    return built[top]


def adjacent_meeting_sizes(root: Node, rings: int, angles: int, origin: int = 0,
                           cells: Sequence[int] | None = None) -> dict[tuple[int, int], int]:
    """For each pair of adjacent cells, the size of the smallest sum scope holding both.

    Pairs are (ring, a)-(ring, a+1 mod angles) and (ring, a)-(ring+1, a), as variable
    indices ``origin + ring * angles + a``; only pairs whose both cells are in ``cells``
    (default: every cell in ``root``'s scope). Pairs that share no sum are absent.
    """
    scope = root.scope if cells is None else set(cells)
    pairs = []
    for r in range(rings):
        for a in range(angles):
            v = origin + r * angles + a
            for u in (origin + r * angles + (a + 1) % angles,
                      origin + (r + 1) * angles + a if r + 1 < rings else None):
                if u is not None and u != v and v in scope and u in scope:
                    pairs.append((v, u))
    best: dict[tuple[int, int], int] = {}
    masks = sorted({n.scope_mask for n in topological_order(root) if n.kind == "sum"},
                   key=int.bit_count)
    remaining = set(pairs)
    for m in masks:
        if not remaining:
            break
        size = m.bit_count()
        hit = [p for p in remaining if (m >> p[0]) & 1 and (m >> p[1]) & 1]
        for p in hit:
            best[p] = size
            remaining.discard(p)
    return best
