"""Navigation of the simulated robot: rasterised obstacles, a shortest path through the
rooms it visits (breadth-first search, string pulling) and the dense poses it drives."""

from __future__ import annotations

import itertools
import math

import numpy as np
from numba import njit

from ..grid import GridMap
from .layout import Plan, Rect, Room

__all__ = ["drive", "fill_rect", "plan_path"]


# --------------------------------------------------------------------------- raster + nav
def fill_rect(state: np.ndarray, m: GridMap, r: Rect, value: int) -> None:
    h, w = state.shape
    x0, y0, x1, y1 = r
    ox, oy, _ = m.origin
    res = m.resolution
    c0 = math.floor((x0 - ox) / res + 1e-9)
    c1 = math.ceil((x1 - ox) / res - 1e-9)
    b0 = math.floor((y0 - oy) / res + 1e-9)
    b1 = math.ceil((y1 - oy) / res - 1e-9)
    c1, b1 = max(c1, c0 + 1), max(b1, b0 + 1)
    c0, c1 = max(0, c0), min(w, c1)
    b0, b1 = max(0, b0), min(h, b1)
    if c1 > c0 and b1 > b0:
        state[h - b1: h - b0, c0:c1] = value


@njit(cache=True)
def _bfs(free, r0, c0, r1, c1):
    h, w = free.shape
    parent = np.full(h * w, -1, np.int64)
    queue = np.empty(h * w, np.int64)
    start = r0 * w + c0
    goal = r1 * w + c1
    parent[start] = start
    queue[0] = start
    head, tail = 0, 1
    dr = np.array([-1, 1, 0, 0, -1, -1, 1, 1])
    dc = np.array([0, 0, -1, 1, -1, 1, -1, 1])
    while head < tail:
        cur = queue[head]
        head += 1
        if cur == goal:
            break
        r = cur // w
        c = cur % w
        for k in range(8):
            nr = r + dr[k]
            nc = c + dc[k]
            if 0 <= nr < h and 0 <= nc < w and free[nr, nc]:
                n = nr * w + nc
                if parent[n] < 0:
                    parent[n] = cur
                    queue[tail] = n
                    tail += 1
    if parent[goal] < 0:
        return np.empty(0, np.int64)
    path = [goal]
    cur = goal
    while cur != start:
        cur = parent[cur]
        path.append(cur)
    out = np.empty(len(path), np.int64)
    for i in range(len(path)):
        out[i] = path[len(path) - 1 - i]
    return out


@njit(cache=True)
def _los(free, r0, c0, r1, c1):
    n = int(max(abs(r1 - r0), abs(c1 - c0)) * 2) + 1
    for k in range(n + 1):
        t = k / n
        r = round(r0 + (r1 - r0) * t)
        c = round(c0 + (c1 - c0) * t)
        if not free[r, c]:
            return False
    return True


@njit(cache=True)
def _string_pull(free, rows, cols):
    n = rows.shape[0]
    keep = [0]
    i = 0
    while i < n - 1:
        j = i + 1
        while j + 1 < n and _los(free, rows[i], cols[i], rows[j + 1], cols[j + 1]):
            j += 1
        keep.append(j)
        i = j
    out = np.empty(len(keep), np.int64)
    for k in range(len(keep)):
        out[k] = keep[k]
    return out


# --------------------------------------------------------------------------- the robot
def plan_path(plan: Plan, nav_free: np.ndarray, clearance: np.ndarray, m: GridMap,
               rng: np.random.Generator) -> np.ndarray:
    """Waypoint polyline (K, 2) through the corridor and the visited rooms."""
    x0, x1 = plan.x_range
    wps: list[tuple[float, float]] = []

    def corridor_point(x: float) -> tuple[float, float]:
        hn = plan._corridor_hw(x, 1) or 0.8
        hs = plan._corridor_hw(x, -1) or 0.8
        return x, (hn - hs) / 2 + rng.normal(0, 0.12)

    events = []
    for room, door in plan.doors:
        if room.visited:
            events.append(((door[0] + door[2]) / 2, ("room", room, door)))
    for s in plan.stubs:
        if max(s[3] - s[1], s[2] - s[0]) > 2.0 and rng.random() < 0.85:
            events.append(((s[0] + s[2]) / 2, ("stub", s)))
    events.sort(key=lambda e: e[0])
    wps.append(corridor_point(x0 + 0.6))
    last_x = x0 + 0.6
    for ex, ev in events:
        while ex - last_x > 6.0:
            last_x += rng.uniform(3.0, 6.0)
            wps.append(corridor_point(last_x))
        wps.append(corridor_point(ex))
        last_x = ex
        if ev[0] == "room":
            room, door = ev[1], ev[2]
            cx = (door[0] + door[2]) / 2
            inside = (cx, (door[1] + door[3]) / 2 + room.side * 0.75)
            wps.append(inside)
            wps += _room_points(room, clearance, m, rng)
            wps.append(inside)
            wps.append(corridor_point(cx))
        else:
            s = ev[1]
            wps.append(((s[0] + s[2]) / 2, s[1] + 0.5 if s[1] >= 0 else s[3] - 0.5))
            wps.append(corridor_point(ex))
    while x1 - 0.6 - last_x > 6.0:
        last_x += rng.uniform(3.0, 6.0)
        wps.append(corridor_point(last_x))
    wps.append(corridor_point(x1 - 0.6))
    # connect with BFS on the clearance mask, then pull the string
    pts: list[np.ndarray] = []
    h, w = nav_free.shape
    cells = []
    for x, y in wps:
        r, c = m.world_to_pixel(x, y)
        r, c = int(r), int(c)
        if not (0 <= r < h and 0 <= c < w) or not nav_free[r, c]:
            r, c = _nearest_free(nav_free, r, c)
        cells.append((r, c))
    for (ra, ca), (rb, cb) in itertools.pairwise(cells):
        p = _bfs(nav_free, ra, ca, rb, cb)
        if p.size == 0:
            continue
        rows, cols = p // w, p % w
        keep = _string_pull(nav_free, rows, cols)
        xs, ys = m.pixel_to_world(rows[keep], cols[keep])
        seg = np.stack([xs, ys], axis=1)
        pts.append(seg if not pts else seg[1:])
    return np.concatenate(pts, axis=0)


def _nearest_free(free: np.ndarray, r: int, c: int) -> tuple[int, int]:
    rr, cc = np.nonzero(free)
    k = int(np.argmin((rr - r) ** 2 + (cc - c) ** 2))
    return int(rr[k]), int(cc[k])


def _room_points(room: Room, clearance: np.ndarray, m: GridMap, rng: np.random.Generator):
    x0, y0, x1, y1 = room.rect
    n = {"elevator": 2, "kitchen": 2}.get(room.category, 3)
    out = []
    for _ in range(n):
        for _try in range(40):
            x, y = rng.uniform(x0 + 0.4, x1 - 0.4), rng.uniform(y0 + 0.4, y1 - 0.4)
            r, c = m.world_to_pixel(x, y)
            if clearance[int(r), int(c)] >= 0.42 or (_try > 30 and clearance[int(r), int(c)] > 0.3):
                out.append((float(x), float(y)))
                break
    return out


def drive(path: np.ndarray, opts: dict) -> tuple[np.ndarray, np.ndarray]:
    """Dense poses (T, 3) along the polyline and a flag for scans taken at each pose."""
    step = 0.05
    poses = []
    turn_step = math.radians(opts["scan_turn_step"])
    heading = None
    for a, b in itertools.pairwise(path):
        d = b - a
        ln = float(np.hypot(*d))
        if ln < 1e-6:
            continue
        th = math.atan2(d[1], d[0])
        if heading is not None:  # turn on the spot
            diff = (th - heading + math.pi) % (2 * math.pi) - math.pi
            k = int(abs(diff) // turn_step)
            for i in range(1, k + 1):
                poses.append((a[0], a[1], heading + diff * i / (k + 1), 1.0))
        heading = th
        n = max(1, int(ln / step))
        for i in range(n):
            t = i / n
            poses.append((a[0] + d[0] * t, a[1] + d[1] * t, th, 0.0))
    poses.append((path[-1][0], path[-1][1], heading or 0.0, 0.0))
    arr = np.asarray(poses)
    return arr[:, :3], arr[:, 3] > 0
