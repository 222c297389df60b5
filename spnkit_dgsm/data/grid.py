"""Occupancy maps and robot-centric local grids (polar and Cartesian).

Conventions (shared by the simulator and every loader):

* A map is a 2-D ``int8`` array of cell states, ``0`` unknown, ``1`` free,
  ``2`` occupied, stored like the image it comes from: row 0 is the top
  (north), column 0 the west. ``origin = (x, y, yaw)`` is the world pose of
  the lower-left corner of the lower-left pixel (ROS map_server convention),
  ``resolution`` is metres per pixel. World frame: x east, y north, metres.
* The polar grid has :data:`N_RINGS` rings (first axis) and :data:`N_ANGLES`
  angle bins (second axis). Ring ``r`` spans radii ``RING_EDGES[r]`` to
  ``RING_EDGES[r + 1]``; angle bin ``j`` holds directions ``atan2(dy, dx)``
  from ``ANGLE_EDGES[j]`` to ``ANGLE_EDGES[j + 1]`` degrees in the map frame.
* The Cartesian local grid is :data:`CART_CELLS` x :data:`CART_CELLS` cells of
  ``CART_EXTENT / CART_CELLS`` metres centred on the robot, row 0 north,
  column 0 west. Cells outside the 5.0524 m disc are unknown.
* A local cell is occupied if more than 1% of its area is visible occupied map,
  else empty if more than 1% is visible free map, else unknown. The area is
  measured with a polar sample lattice that is finer than the map pixels.
* Visibility: rays leave the robot position; they pass through free and unknown
  map cells, see the first run of occupied cells and stop behind it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..geometry import (
    ANGLE_EDGES,
    CART_CELLS,
    CART_EXTENT,
    EMPTY,
    MAX_RADIUS,
    N_ANGLES,
    N_RINGS,
    OCCUPIED,
    RING_EDGES,
    SCAN_BEAMS,
    UNKNOWN,
    ring_edges,
)

__all__ = [
    "ANGLE_EDGES",
    "CART_CELLS",
    "CART_EXTENT",
    "EMPTY",
    "N_ANGLES",
    "N_RINGS",
    "OCCUPIED",
    "RING_EDGES",
    "UNKNOWN",
    "GridMap",
    "cartesian_from_map",
    "local_grids",
    "polar_from_map",
    "ring_edges",
    "scan_angles",
    "virtual_scan",
]



@dataclass
class GridMap:
    """An occupancy map: ``state`` (H, W) int8 image-oriented, plus its geometry."""

    state: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        state = np.asarray(self.state)
        if state.ndim != 2:
            raise ValueError(f"map state must be 2-D (rows, cols), got shape {state.shape}")
        self.state = np.ascontiguousarray(state, dtype=np.int8)
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ValueError(f"map resolution must be a positive number, got {self.resolution!r}")
        origin = tuple(float(v) for v in self.origin)
        if len(origin) == 2:
            origin = (*origin, 0.0)
        if len(origin) != 3:
            raise ValueError(f"map origin must be [x, y, yaw], got {self.origin!r}")
        self.origin = origin  # type: ignore[assignment]

    @property
    def shape(self) -> tuple[int, int]:
        return self.state.shape  # type: ignore[return-value]

    def _params(self) -> tuple[float, float, float, float, float]:
        ox, oy, yaw = self.origin
        return ox, oy, math.cos(yaw), math.sin(yaw), float(self.resolution)

    def world_to_pixel(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) integer pixel indices of world points (may lie outside the image)."""
        ox, oy, c, s, res = self._params()
        dx = np.asarray(x, dtype=float) - ox
        dy = np.asarray(y, dtype=float) - oy
        u = c * dx + s * dy
        v = -s * dx + c * dy
        col = np.floor(u / res).astype(np.int64)
        row = self.state.shape[0] - 1 - np.floor(v / res).astype(np.int64)
        return row, col

    def pixel_to_world(self, row, col) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates of pixel centres."""
        ox, oy, c, s, res = self._params()
        u = (np.asarray(col, dtype=float) + 0.5) * res
        v = (self.state.shape[0] - 1 - np.asarray(row, dtype=float) + 0.5) * res
        return ox + c * u - s * v, oy + s * u + c * v

    def contains(self, x, y) -> np.ndarray:
        """True where world points fall inside the image."""
        row, col = self.world_to_pixel(x, y)
        h, w = self.state.shape
        return (row >= 0) & (row < h) & (col >= 0) & (col < w)

    def value_at(self, x, y) -> np.ndarray:
        """Cell state at world points (unknown outside the image)."""
        row, col = self.world_to_pixel(x, y)
        h, w = self.state.shape
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        out = np.zeros(np.shape(row), dtype=np.int8)
        out[inside] = self.state[row[inside], col[inside]]
        return out

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the image in the world (yaw ignored)."""
        ox, oy, _ = self.origin
        h, w = self.state.shape
        return ox, ox + w * self.resolution, oy, oy + h * self.resolution


# --------------------------------------------------------------------------- lattice
@dataclass(frozen=True)
class _Lattice:
    cos_a: np.ndarray  # (nA,)
    sin_a: np.ndarray
    radii: np.ndarray  # (nR,)
    weight: np.ndarray  # (nR,) area per sample = r * dr * dphi
    ring_of: np.ndarray  # (nR,) ring index or -1
    cart_of: np.ndarray  # (nA, nR) flat Cartesian cell index or -1
    sub: int  # fine angles per polar angle bin
    polar_area: np.ndarray  # (N_RINGS,) area of one polar cell
    cart_area: float


@functools.lru_cache(maxsize=8)
def _lattice(resolution: float) -> _Lattice:
    # angular spacing at the outer edge about one map pixel, radial step half a pixel
    sub = int(min(24, max(8, math.ceil(2 * math.pi * MAX_RADIUS / (N_ANGLES * resolution)))))
    step = float(min(0.025, max(0.01, resolution / 2)))
    n_a = N_ANGLES * sub
    dphi = 2 * math.pi / n_a
    phi = -math.pi + (np.arange(n_a) + 0.5) * dphi
    radii, widths, rings = [], [], []
    inner = RING_EDGES[0]
    k = max(4, math.ceil(inner / step))
    for i in range(k):
        radii.append((i + 0.5) * inner / k)
        widths.append(inner / k)
        rings.append(-1)
    for r in range(N_RINGS):
        a, b = RING_EDGES[r], RING_EDGES[r + 1]
        m = max(4, math.ceil((b - a) / step))
        for i in range(m):
            radii.append(a + (i + 0.5) * (b - a) / m)
            widths.append((b - a) / m)
            rings.append(r)
    radii_a = np.asarray(radii)
    weight = radii_a * np.asarray(widths) * dphi
    cell = CART_EXTENT / CART_CELLS
    xs = np.cos(phi)[:, None] * radii_a[None, :]
    ys = np.sin(phi)[:, None] * radii_a[None, :]
    col = np.floor((xs + CART_EXTENT / 2) / cell).astype(np.int64)
    row = np.floor((CART_EXTENT / 2 - ys) / cell).astype(np.int64)
    ok = (col >= 0) & (col < CART_CELLS) & (row >= 0) & (row < CART_CELLS)
    cart_of = np.where(ok, row * CART_CELLS + col, -1)
    polar_area = (RING_EDGES[1:] ** 2 - RING_EDGES[:-1] ** 2) * math.pi / N_ANGLES
    return _Lattice(np.cos(phi), np.sin(phi), radii_a, weight, np.asarray(rings, dtype=np.int64),
                    cart_of.astype(np.int64), sub, polar_area, cell * cell)


# --------------------------------------------------------------------------- kernels
@njit(cache=True, inline="always")
def _lookup(state, ox, oy, c, s, res, x, y):
    dx = x - ox
    dy = y - oy
    u = c * dx + s * dy
    v = -s * dx + c * dy
    col = math.floor(u / res)
    row = state.shape[0] - 1 - math.floor(v / res)
    if row < 0 or row >= state.shape[0] or col < 0 or col >= state.shape[1]:
        return 0
    return state[row, col]


@njit(cache=True)
def _local_one(state, ox, oy, c, s, res, x, y, cos_a, sin_a, radii, weight, ring_of, cart_of,
               sub, polar_area, cart_area, n_rings, n_cart, polar_out, cart_out):
    n_a = cos_a.shape[0]
    n_r = radii.shape[0]
    occ_p = np.zeros((n_rings, n_a // sub))
    free_p = np.zeros((n_rings, n_a // sub))
    occ_c = np.zeros(n_cart * n_cart)
    free_c = np.zeros(n_cart * n_cart)
    for a in range(n_a):
        in_wall = False
        j = a // sub
        for k in range(n_r):
            v = _lookup(state, ox, oy, c, s, res, x + cos_a[a] * radii[k], y + sin_a[a] * radii[k])
            if v == 2:
                in_wall = True
            elif in_wall:
                break
            if v == 0:
                continue
            w = weight[k]
            r = ring_of[k]
            ci = cart_of[a, k]
            if v == 2:
                if r >= 0:
                    occ_p[r, j] += w
                if ci >= 0:
                    occ_c[ci] += w
            else:
                if r >= 0:
                    free_p[r, j] += w
                if ci >= 0:
                    free_c[ci] += w
    for r in range(n_rings):
        thr = 0.01 * polar_area[r]
        for j in range(n_a // sub):
            if occ_p[r, j] > thr:
                polar_out[r, j] = 2
            elif free_p[r, j] > thr:
                polar_out[r, j] = 1
            else:
                polar_out[r, j] = 0
    thr = 0.01 * cart_area
    for i in range(n_cart * n_cart):
        if occ_c[i] > thr:
            cart_out[i // n_cart, i % n_cart] = 2
        elif free_c[i] > thr:
            cart_out[i // n_cart, i % n_cart] = 1
        else:
            cart_out[i // n_cart, i % n_cart] = 0


def _local_many_impl(state, ox, oy, c, s, res, xs, ys, cos_a, sin_a, radii, weight, ring_of,
                     cart_of, sub, polar_area, cart_area, n_rings, n_cart, polar_out, cart_out):
    for i in prange(xs.shape[0]):
        _local_one(state, ox, oy, c, s, res, xs[i], ys[i], cos_a, sin_a, radii, weight, ring_of,
                   cart_of, sub, polar_area, cart_area, n_rings, n_cart, polar_out[i], cart_out[i])


def _scan_many_impl(state, ox, oy, c, s, res, xs, ys, cos_b, sin_b, step, max_range, out):
    n_steps = math.ceil(max_range / step)
    for i in prange(xs.shape[0]):
        for b in range(cos_b.shape[0]):
            out[i, b] = max_range
            for k in range(n_steps + 1):
                r = k * step
                if r > max_range:
                    break
                v = _lookup(state, ox, oy, c, s, res, xs[i] + cos_b[b] * r, ys[i] + sin_b[b] * r)
                if v == 2:
                    out[i, b] = r
                    break


# parallel versions for batches, serial ones for single places (no thread start-up cost)
_local_many = njit(cache=True, parallel=True)(_local_many_impl)
_local_serial = njit(cache=True)(_local_many_impl)
_scan_many = njit(cache=True, parallel=True)(_scan_many_impl)
_scan_serial = njit(cache=True)(_scan_many_impl)
_PARALLEL_MIN = 16


# --------------------------------------------------------------------------- public API
def _as_map(occupancy, resolution, origin) -> GridMap:
    if isinstance(occupancy, GridMap):
        return occupancy
    if resolution is None:
        raise ValueError("resolution is required when occupancy is an array")
    state = np.asarray(occupancy)
    if state.size and (state.min() < 0 or state.max() > 2):
        raise ValueError("occupancy values must be 0 (unknown), 1 (free) or 2 (occupied), "
                         f"got range [{state.min()}, {state.max()}]")
    return GridMap(state, float(resolution), tuple(origin) if origin is not None else (0, 0, 0))


def _xy(x, y) -> tuple[np.ndarray, np.ndarray, bool]:
    scalar = np.ndim(x) == 0 and np.ndim(y) == 0
    xs = np.atleast_1d(np.asarray(x, dtype=np.float64)).ravel()
    ys = np.atleast_1d(np.asarray(y, dtype=np.float64)).ravel()
    if xs.shape != ys.shape:
        raise ValueError(f"x and y must have the same length, got {xs.shape} and {ys.shape}")
    return np.ascontiguousarray(xs), np.ascontiguousarray(ys), scalar


def local_grids(occupancy, resolution=None, origin=None, x=0.0, y=0.0):
    """Polar (…, 21, 56) and Cartesian (…, 36, 36) int8 local grids visible from (x, y).

    ``occupancy`` is a :class:`GridMap` or a state array (then pass ``resolution``
    and ``origin``). ``x``/``y`` may be scalars or arrays of positions.
    """
    m = _as_map(occupancy, resolution, origin)
    xs, ys, scalar = _xy(x, y)
    lat = _lattice(float(m.resolution))
    ox, oy, c, s, res = m._params()
    polar = np.zeros((xs.shape[0], N_RINGS, N_ANGLES), dtype=np.int8)
    cart = np.zeros((xs.shape[0], CART_CELLS, CART_CELLS), dtype=np.int8)
    if xs.shape[0]:
        kernel = _local_many if xs.shape[0] >= _PARALLEL_MIN else _local_serial
        kernel(m.state, ox, oy, c, s, res, xs, ys, lat.cos_a, lat.sin_a, lat.radii,
                    lat.weight, lat.ring_of, lat.cart_of, lat.sub, lat.polar_area, lat.cart_area,
                    N_RINGS, CART_CELLS, polar, cart)
    if scalar:
        return polar[0], cart[0]
    return polar, cart


def polar_from_map(occupancy, resolution=None, origin=None, x=0.0, y=0.0) -> np.ndarray:
    """Polar grid (21 rings, 56 angle bins) of what is visible from (x, y) within 5 m."""
    return local_grids(occupancy, resolution, origin, x, y)[0]


def cartesian_from_map(occupancy, resolution=None, origin=None, x=0.0, y=0.0) -> np.ndarray:
    """36 x 36 Cartesian local grid (row 0 north) of what is visible from (x, y) within 5 m."""
    return local_grids(occupancy, resolution, origin, x, y)[1]


def scan_angles(n_beams: int = SCAN_BEAMS) -> np.ndarray:
    """Beam directions of the virtual scan in radians: ``-pi + i * 2 pi / n_beams``."""
    return -math.pi + np.arange(n_beams) * (2 * math.pi / n_beams)


def virtual_scan(occupancy, resolution=None, origin=None, x=0.0, y=0.0, n_beams: int = SCAN_BEAMS,
                 max_range: float = 10.0) -> np.ndarray:
    """360-degree virtual range scan: distance to the first occupied cell along each beam.

    Beam ``i`` points at ``-180 + i * 360 / n_beams`` degrees (map frame). Beams
    that meet no occupied cell within ``max_range`` (crossing free or unknown
    cells, or leaving the map) report ``max_range``. Distances are measured in
    steps of a quarter pixel.
    """
    m = _as_map(occupancy, resolution, origin)
    xs, ys, scalar = _xy(x, y)
    ang = scan_angles(n_beams)
    ox, oy, c, s, res = m._params()
    out = np.zeros((xs.shape[0], n_beams), dtype=np.float32)
    if xs.shape[0]:
        kernel = _scan_many if xs.shape[0] >= _PARALLEL_MIN else _scan_serial
        kernel(m.state, ox, oy, c, s, res, xs, ys, np.cos(ang), np.sin(ang), res / 4,
                   float(max_range), out)
    return out[0] if scalar else out
