"""Log-odds occupancy mapping with known poses, and a simulated laser range finder."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .grid import GridMap, _lookup

__all__ = ["OccupancyMapper", "cast_rays"]


@njit(cache=True)
def _integrate(logodds, ox, oy, res, sx, sy, stheta, ranges, angles, max_range, hit, miss, clamp,
               free_on_max):
    h, w = logodds.shape
    c0 = math.floor((sx - ox) / res)
    r0 = h - 1 - math.floor((sy - oy) / res)
    for b in range(ranges.shape[0]):
        rng = ranges[b]
        if not np.isfinite(rng) or rng <= 0.0:
            continue
        is_hit = rng < max_range
        if not is_hit and not free_on_max:
            continue
        rng = min(rng, max_range)
        a = stheta + angles[b]
        ex = sx + rng * math.cos(a)
        ey = sy + rng * math.sin(a)
        c1 = math.floor((ex - ox) / res)
        r1 = h - 1 - math.floor((ey - oy) / res)
        # Bresenham from (r0, c0) to (r1, c1)
        dc = abs(c1 - c0)
        dr = -abs(r1 - r0)
        sc = 1 if c0 < c1 else -1
        sr = 1 if r0 < r1 else -1
        err = dc + dr
        c = c0
        r = r0
        while True:
            if c == c1 and r == r1:
                break
            if 0 <= r < h and 0 <= c < w:
                v = logodds[r, c] + miss
                logodds[r, c] = max(-clamp, v)
            e2 = 2 * err
            if e2 >= dr:
                err += dr
                c += sc
            if e2 <= dc:
                err += dc
                r += sr
        if 0 <= r1 < h and 0 <= c1 < w:
            if is_hit:
                v = logodds[r1, c1] + hit
                logodds[r1, c1] = min(clamp, v)
            else:
                v = logodds[r1, c1] + miss
                logodds[r1, c1] = max(-clamp, v)


@njit(cache=True)
def _cast(state, ox, oy, c, s, res, x, y, theta, angles, step, max_range, out):
    n_steps = math.ceil(max_range / step)
    for b in range(angles.shape[0]):
        a = theta + angles[b]
        ca = math.cos(a)
        sa = math.sin(a)
        out[b] = np.inf
        for k in range(1, n_steps + 1):
            r = k * step
            if _lookup(state, ox, oy, c, s, res, x + ca * r, y + sa * r) == 2:
                out[b] = r
                break


def cast_rays(truth: GridMap, pose, angles: np.ndarray, max_range: float) -> np.ndarray:
    """Exact-map laser: range to the first occupied cell per beam (``inf`` if none)."""
    ox, oy, c, s, res = truth._params()
    out = np.empty(len(angles), dtype=np.float64)
    _cast(truth.state, ox, oy, c, s, res, float(pose[0]), float(pose[1]), float(pose[2]),
          np.ascontiguousarray(angles, dtype=np.float64), res / 3, float(max_range), out)
    return out


class OccupancyMapper:
    """Integrate laser scans taken at known poses into a log-odds occupancy grid.

    ``size = (width_m, height_m)`` with ``origin = (x, y)`` the world position of
    the lower-left map corner. ``integrate(ranges, angles, pose)`` takes beam
    ranges (metres; ``nan``/``<= 0`` = dropped beam, ``>= max_range`` = no echo)
    and beam angles relative to the sensor heading; ``pose = (x, y, theta)`` is
    the sensor pose in the world. ``grid()`` returns the image-oriented state
    array (0 unknown, 1 free, 2 occupied).
    """

    def __init__(self, resolution: float, size: tuple[float, float],
                 origin: tuple[float, float] = (0.0, 0.0), hit: float = 0.85,
                 miss: float = -0.25, clamp: float = 5.0, occupied_above: float = 0.3,
                 free_below: float = -0.3, free_on_max: bool = True) -> None:
        if not resolution > 0:
            raise ValueError(f"resolution must be positive, got {resolution!r}")
        width, height = (float(v) for v in size)
        if not (width > 0 and height > 0):
            raise ValueError(f"size must be (width_m, height_m) > 0, got {size!r}")
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        cols = math.ceil(width / resolution)
        rows = math.ceil(height / resolution)
        self.log_odds = np.zeros((rows, cols), dtype=np.float64)
        self.hit, self.miss, self.clamp = float(hit), float(miss), float(clamp)
        self.occupied_above, self.free_below = float(occupied_above), float(free_below)
        self.free_on_max = bool(free_on_max)
        self.n_scans = 0

    def integrate(self, ranges, angles, pose, max_range: float = 30.0) -> None:
        """Add one scan taken from sensor pose ``(x, y, theta)``."""
        ranges = np.ascontiguousarray(ranges, dtype=np.float64).ravel()
        angles = np.ascontiguousarray(angles, dtype=np.float64).ravel()
        if ranges.shape != angles.shape:
            raise ValueError(f"ranges and angles must have the same length, got {ranges.shape} "
                             f"and {angles.shape}")
        x, y, theta = (float(v) for v in pose)
        _integrate(self.log_odds, self.origin[0], self.origin[1], self.resolution, x, y, theta,
                   ranges, angles, float(max_range), self.hit, self.miss, self.clamp,
                   self.free_on_max)
        self.n_scans += 1

    def grid(self) -> np.ndarray:
        """State array (rows, cols) int8: 0 unknown, 1 free, 2 occupied; row 0 = top."""
        out = np.zeros(self.log_odds.shape, dtype=np.int8)
        out[self.log_odds < self.free_below] = 1
        out[self.log_odds > self.occupied_above] = 2
        return out

    def map(self) -> GridMap:
        """The current map as a :class:`GridMap`."""
        return GridMap(self.grid(), self.resolution, (*self.origin, 0.0))

    def window(self, x: float, y: float, radius: float) -> GridMap:
        """The square part of the current map within ``radius`` of (x, y), as a GridMap."""
        res = self.resolution
        rows, cols = self.log_odds.shape
        c0 = max(0, math.floor((x - radius - self.origin[0]) / res))
        c1 = min(cols, math.ceil((x + radius - self.origin[0]) / res) + 1)
        b0 = max(0, math.floor((y - radius - self.origin[1]) / res))  # from the bottom
        b1 = min(rows, math.ceil((y + radius - self.origin[1]) / res) + 1)
        if c1 <= c0 or b1 <= b0:
            return GridMap(np.zeros((1, 1), np.int8), res, (x, y, 0.0))
        lo = self.log_odds[rows - b1: rows - b0, c0:c1]
        out = np.zeros(lo.shape, dtype=np.int8)
        out[lo < self.free_below] = 1
        out[lo > self.occupied_above] = 2
        return GridMap(out, res, (self.origin[0] + c0 * res, self.origin[1] + b0 * res, 0.0))
