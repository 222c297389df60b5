"""A seeded simulated office building, explored by a robot with a 180-degree laser.

Each floor is a long corridor of varying width with rooms on both sides (small
and large offices, novel-kind rooms, closed filler rooms, side corridors and
alcoves). Furniture is drawn as it looks at laser height: desks and tables as
legs or side panels, chairs as their five-star bases, shelves, counters and
sofas as solid blocks. A robot drives along the corridor and into the rooms it
visits, scanning with a noisy 180-degree laser; the scans are integrated into a
log-odds map with (slightly noisy) known poses. Places are sampled along the
path and observed from the map as it was at that moment (visible within 5 m).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy import ndimage

from .dataset import KNOWN_CLASSES, NOVEL_CLASSES, Dataset
from .grid import GridMap, local_grids, virtual_scan
from .mapping import OccupancyMapper, cast_rays

__all__ = [
    "DEFAULT_OPTIONS",
    "GENERATOR_VERSION",
    "Building",
    "Floor",
    "simulate",
    "simulate_building",
]

GENERATOR_VERSION = "1.1"

DEFAULT_OPTIONS: dict = {
    "resolution": 0.05,
    "small_offices": (3, 4),  # visited rooms per floor, inclusive range
    "large_offices": (3, 4),
    "novel_rooms": None,  # None: the built-in plan (a few of each kind across the building)
    "place_step": 0.24,  # metres of path between places
    "door_place_step": 0.2,  # ... while in a door opening (the robot slows down)
    "scan_step": 0.1,  # metres of travel between laser scans
    "scan_turn_step": 12.0,  # degrees of rotation between scans when turning on the spot
    "laser_beams": 181,
    "laser_fov": 180.0,
    "laser_max_range": 7.0,
    "range_noise": 0.01,  # metres (standard deviation), plus 0.3% of the range
    "drop_rate": 0.03,  # fraction of dropped beams
    "spurious_rate": 0.004,  # fraction of beams with a short spurious echo
    "pose_noise_xy": 0.01,  # metres, pose error used when integrating
    "pose_noise_theta": 0.15,  # degrees
    "scan_max_range": 10.0,  # cap of the 360-degree virtual scan per place
    "robot_radius": 0.28,
    # quarter turns (counterclockwise) of each floor's map frame. "aligned": every floor's map
    # shares one orientation (as in a real building mapped floor by floor); "turned" (or None,
    # the old default): half of the floors are turned by 180 degrees (corridors keep the
    # building axis); a list, e.g. [0, 1, 2, 3], makes the corridors of some floors run
    # north-south, much harder for map-frame models
    "floor_turns": "aligned",
}

_NOVEL_PLAN = ("kitchen", "meeting_room", "large_meeting_room", "elevator", "living_room",
               "elevator", "kitchen", "meeting_room")

Rect = tuple[float, float, float, float]  # x0, y0, x1, y1 (x0 < x1, y0 < y1)


# --------------------------------------------------------------------------- data classes
@dataclass
class Room:
    id: int
    category: str
    rect: Rect
    visited: bool = False
    door: Rect | None = None  # the door gap in the wall (world)
    side: int = 1  # +1 north of the corridor, -1 south

    def polygon(self) -> list[list[float]]:
        x0, y0, x1, y1 = self.rect
        return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


@dataclass
class Floor:
    """One simulated floor: true map, robot map, rooms, trajectory and places."""

    index: int
    truth: GridMap
    robot_map: GridMap
    rooms: list[Room]
    trajectory: np.ndarray  # (T, 3) x, y, theta of the driven path
    places: dict  # arrays: x, y, theta, label, room_id
    corridor: list = field(default_factory=list)  # corridor rectangles
    doorways: list = field(default_factory=list)  # (id, rectangle) labelled doorway


@dataclass
class Building:
    floors: list[Floor]
    dataset: Dataset
    options: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- furniture
class _Room:
    """Furniture layout in a room-local frame: u along the corridor, v into the room."""

    def __init__(self, rng: np.random.Generator, width: float, depth: float, door_u: float,
                 door_w: float) -> None:
        self.rng, self.w, self.d = rng, width, depth
        self.draw: list[Rect] = []  # occupied at laser height
        self.block: list[Rect] = [(door_u - 0.15, 0.0, door_u + door_w + 0.15, door_w + 0.45)]
        self.nav_block: list[Rect] = []  # footprints the robot must not drive through
        self.door_u, self.door_w = door_u, door_w

    def _free(self, r: Rect, margin: float = 0.06) -> bool:
        if r[0] < -1e-9 or r[1] < -1e-9 or r[2] > self.w + 1e-9 or r[3] > self.d + 1e-9:
            return False
        for b in self.block:
            if r[0] < b[2] + margin and b[0] < r[2] + margin and r[1] < b[3] + margin and \
                    b[1] < r[3] + margin:
                return False
        return True

    def try_place(self, length: float, depth: float, wall: str | None, tries: int = 25,
                  gap: float = 0.0) -> Rect | None:
        """Find a free spot for a box; ``wall`` in back/left/right/front/None (free-standing)."""
        rng = self.rng
        for _ in range(tries):
            if wall == "back":
                u = rng.uniform(0, max(1e-6, self.w - length))
                r = (u, self.d - depth - gap, u + length, self.d - gap)
            elif wall == "front":
                u = rng.uniform(0, max(1e-6, self.w - length))
                r = (u, gap, u + length, gap + depth)
            elif wall in ("left", "right"):
                v = rng.uniform(0, max(1e-6, self.d - length))
                r = (gap, v, gap + depth, v + length) if wall == "left" else \
                    (self.w - depth - gap, v, self.w - gap, v + length)
            else:
                u = rng.uniform(0.4, max(0.41, self.w - length - 0.4))
                v = rng.uniform(0.6, max(0.61, self.d - depth - 0.4))
                r = (u, v, u + length, v + depth)
            if self._free(r):
                self.block.append(r)
                return r
        return None

    # primitives -------------------------------------------------------------
    def solid(self, r: Rect) -> None:
        self.draw.append(r)
        self.nav_block.append(r)

    def legs(self, r: Rect, leg: float = 0.05, mid: bool = False) -> None:
        x0, y0, x1, y1 = r
        pts = [(x0, y0), (x1 - leg, y0), (x0, y1 - leg), (x1 - leg, y1 - leg)]
        if mid:
            xm = (x0 + x1 - leg) / 2
            pts += [(xm, y0), (xm, y1 - leg)]
        for px, py in pts:
            self.draw.append((px, py, px + leg, py + leg))
        self.nav_block.append(r)

    def chair(self, cu: float, cv: float) -> None:
        rng = self.rng
        rad = rng.uniform(0.24, 0.3)
        phase = rng.uniform(0, 2 * math.pi)
        for k in range(5):
            a = phase + k * 2 * math.pi / 5
            px, py = cu + rad * math.cos(a), cv + rad * math.sin(a)
            self.draw.append((px - 0.025, py - 0.025, px + 0.025, py + 0.025))
        self.draw.append((cu - 0.03, cv - 0.03, cu + 0.03, cv + 0.03))
        self.nav_block.append((cu - rad, cv - rad, cu + rad, cv + rad))

    def desk(self, wall: str, length=None, depth=None) -> Rect | None:
        rng = self.rng
        length = rng.uniform(1.1, 1.8) if length is None else length
        depth = rng.uniform(0.6, 0.8) if depth is None else depth
        r = self.try_place(length, depth, wall)
        if r is None:
            return None
        if rng.random() < 0.5:  # side panels
            x0, y0, x1, y1 = r
            if wall in ("left", "right"):
                self.draw += [(x0, y0, x1, y0 + 0.04), (x0, y1 - 0.04, x1, y1)]
            else:
                self.draw += [(x0, y0, x0 + 0.04, y1), (x1 - 0.04, y0, x1, y1)]
            self.nav_block.append(r)
        else:
            self.legs(r)
        if rng.random() < 0.6:  # drawer unit under one end
            x0, y0, x1, y1 = r
            if wall in ("left", "right"):
                s = y0 + 0.05 if rng.random() < 0.5 else y1 - 0.5
                self.draw.append((x0 + 0.05, s, x0 + 0.5, s + 0.45))
            else:
                s = x0 + 0.05 if rng.random() < 0.5 else x1 - 0.5
                self.draw.append((s, y0 + 0.05, s + 0.45, y0 + 0.5))
        if rng.random() < 0.85:  # chair in front of the desk
            x0, y0, x1, y1 = r
            t = rng.uniform(0.3, 0.7)
            cu, cv = {"back": (x0 + t * (x1 - x0), y0 - 0.3), "front": (x0 + t * (x1 - x0), y1 + 0.3),
                      "left": (x1 + 0.3, y0 + t * (y1 - y0)),
                      "right": (x0 - 0.3, y0 + t * (y1 - y0))}[wall]
            c = (cu - 0.3, cv - 0.3, cu + 0.3, cv + 0.3)
            if self._free(c, margin=0.0):
                self.block.append(c)
                self.chair(cu, cv)
        return r

    def box(self, length_range, depth_range, wall, count=1, prob=1.0) -> None:
        for _ in range(count):
            if self.rng.random() > prob:
                continue
            r = self.try_place(self.rng.uniform(*length_range), self.rng.uniform(*depth_range),
                               wall)
            if r is not None:
                self.solid(r)

    def table_with_chairs(self, length, width, free_standing=True, legs_mid=False) -> None:
        rng = self.rng
        r = self.try_place(length, width, None if free_standing else "back", tries=40)
        if r is None:
            return
        self.legs(r, mid=legs_mid)
        x0, y0, x1, y1 = r
        n = max(1, int((x1 - x0) / 0.65))
        for side_v in (y0 - 0.3, y1 + 0.3):
            for k in range(n):
                if rng.random() < 0.75:
                    cu = x0 + (k + 0.5) * (x1 - x0) / n + rng.normal(0, 0.05)
                    c = (cu - 0.28, side_v - 0.28, cu + 0.28, side_v + 0.28)
                    if self._free(c, margin=0.0):
                        self.block.append(c)
                        self.chair(cu, side_v)


def _walls_choice(rng, options=("back", "left", "right")):
    return options[int(rng.integers(len(options)))]


def _furnish(category: str, room: _Room) -> None:
    rng = room.rng
    if category == "small_office":
        room.desk(_walls_choice(rng))
        if rng.random() < 0.3:
            room.desk(_walls_choice(rng))  # shared small office
        room.box((0.8, 2.2), (0.3, 0.45), _walls_choice(rng), count=2, prob=0.7)
        room.box((0.4, 0.6), (0.4, 0.6), _walls_choice(rng, ("back", "left", "right", "front")),
                 prob=0.5)
    elif category == "large_office":
        room.desk(_walls_choice(rng))
        if rng.random() < 0.7:
            room.desk(_walls_choice(rng))
        if rng.random() < 0.45:
            room.table_with_chairs(rng.uniform(0.8, 1.4), rng.uniform(0.7, 1.0))
        room.box((0.8, 2.4), (0.3, 0.45), _walls_choice(rng), count=3, prob=0.6)
        if rng.random() < 0.25:
            room.box((1.4, 2.0), (0.75, 0.9), _walls_choice(rng))  # sofa
        room.box((0.4, 0.6), (0.4, 0.6), _walls_choice(rng, ("back", "left", "right", "front")),
                 prob=0.5)
    elif category == "kitchen":
        walls = ["back", "left", "right"]
        rng.shuffle(walls)
        for w in walls[: int(rng.integers(1, 3))]:
            length = (room.d if w != "back" else room.w) * rng.uniform(0.6, 1.0)
            r = room.try_place(length, rng.uniform(0.58, 0.65), w)
            if r is not None:
                room.solid(r)
        room.box((0.6, 0.75), (0.6, 0.75), _walls_choice(rng), prob=0.9)  # fridge
        if rng.random() < 0.6:
            room.table_with_chairs(rng.uniform(0.7, 1.2), rng.uniform(0.6, 0.9))
    elif category == "meeting_room":
        room.table_with_chairs(min(room.w - 1.4, rng.uniform(1.8, 3.0)), rng.uniform(0.9, 1.3),
                               legs_mid=True)
        room.box((0.8, 1.6), (0.4, 0.55), _walls_choice(rng), prob=0.6)
    elif category == "large_meeting_room":
        for _ in range(int(rng.integers(1, 3))):
            room.table_with_chairs(min(room.w - 1.4, rng.uniform(2.5, 4.5)),
                                   rng.uniform(1.0, 1.6), legs_mid=True)
        room.box((1.0, 2.0), (0.4, 0.6), _walls_choice(rng), count=2, prob=0.6)
    elif category == "living_room":
        for _ in range(int(rng.integers(2, 4))):
            w = _walls_choice(rng)
            r = room.try_place(rng.uniform(1.5, 2.4), rng.uniform(0.8, 0.95), w)
            if r is not None:
                room.solid(r)
        room.box((0.75, 0.9), (0.75, 0.9), None, count=2, prob=0.7)  # armchairs
        r = room.try_place(rng.uniform(0.8, 1.2), rng.uniform(0.5, 0.7), None)
        if r is not None:
            room.legs(r)
        room.box((0.3, 0.4), (0.3, 0.4), _walls_choice(rng), count=2, prob=0.7)  # plants
    elif category in ("elevator", "closed", "open"):
        if category == "open":  # an unvisited room seen through its open door
            room.desk(_walls_choice(rng))
            room.box((0.8, 2.0), (0.3, 0.45), _walls_choice(rng), prob=0.6)
    else:  # pragma: no cover - internal
        raise ValueError(category)


# --------------------------------------------------------------------------- floor plan
_WIDTHS = {
    "small_office": (2.3, 3.5),
    "large_office": (3.1, 5.0),
    "kitchen": (2.6, 4.0),
    "meeting_room": (3.4, 5.0),
    "large_meeting_room": (5.5, 8.0),
    "living_room": (4.5, 7.0),
    "elevator": (2.0, 2.6),
    "closed": (1.6, 4.5),
    "open": (2.4, 4.0),
    "stub": (1.4, 2.4),
    "alcove": (1.5, 3.5),
}
_DEPTH_LIMIT = {"small_office": (3.0, 4.6), "large_office": (3.9, 6.5)}


class _Plan:
    def __init__(self, rng: np.random.Generator, index: int, categories: list[str]) -> None:
        self.rng = rng
        self.index = index
        self.walls: list[Rect] = []
        self.carve: list[Rect] = []
        self.draw: list[Rect] = []
        self.nav_block: list[Rect] = []
        self.rooms: list[Room] = []
        self.corridor: list[Rect] = []
        self.doors: list[tuple[Room, Rect]] = []
        self.stubs: list[Rect] = []
        self.corr_main: list[Rect] = []
        self._build(categories)

    def _slots(self, cats: list[str]) -> list[tuple[str, float]]:
        return [(c, float(self.rng.uniform(*_WIDTHS[c]))) for c in cats]

    def _build(self, visited: list[str]) -> None:
        rng = self.rng
        t = 0.12  # inner wall thickness
        to = 0.2  # outer wall thickness
        fillers = ["closed"] * int(rng.integers(3, 6)) + ["open"] * int(rng.integers(1, 3)) + \
            ["stub"] * int(rng.integers(2, 4)) + ["alcove"] * int(rng.integers(0, 2))
        cats = list(visited) + fillers
        rng.shuffle(cats)
        north: list[str] = []
        south: list[str] = []
        for c in cats:
            (north if len(north) <= len(south) else south).append(c)
            if rng.random() < 0.3:  # unbalance a little
                north, south = south, north
        sides = {1: self._slots(north), -1: self._slots(south)}
        length = max(sum(w for _, w in s) for s in sides.values())
        for s in sides.values():  # pad the shorter side with closed rooms
            while length - sum(w for _, w in s) > 1.6:
                s.append(("closed", min(length - sum(w for _, w in s), rng.uniform(1.6, 4.0))))
            if s:
                cat, w = s[-1]
                s[-1] = (cat, w + length - sum(w2 for _, w2 in s))
        end_w = rng.uniform(0.0, 2.5), rng.uniform(0.0, 2.5)
        x_start = end_w[0]
        self.x_range = (0.0, x_start + length + end_w[1])
        depth = {1: rng.uniform(3.6, 6.0), -1: rng.uniform(3.6, 6.0)}
        # corridor half-widths: piecewise constant per group of slots
        for side, slots in sides.items():
            x = x_start
            hw = rng.uniform(0.75, 1.35)
            for cat, w in slots:
                if rng.random() < 0.25:
                    hw = float(np.clip(hw + rng.normal(0, 0.3), 0.7, 1.45))
                y_front = side * hw
                y_back = side * (hw + depth[side])
                self._slot(side, cat, x, x + w, y_front, y_back, t)
                piece = (x, min(0, y_front), x + w, max(0, y_front))
                self.corridor.append(piece)
                self.corr_main.append(piece)
                x += w
        # corridor ends and outer shell
        x0, x1 = self.x_range
        hmax = max(depth.values()) + 1.6
        hw_end = [rng.uniform(0.75, 1.3), rng.uniform(0.75, 1.3)]
        for piece in ((x0, -hw_end[0], x_start, hw_end[0]),
                      (x_start + length, -hw_end[1], x1, hw_end[1])):
            self.corridor.append(piece)
            self.corr_main.append(piece)
        # walls closing the corridor ends (beside the end pieces)
        self.walls.append((x0 - to, -hmax, x0, hmax))
        self.walls.append((x1, -hmax, x1 + to, hmax))
        for (a, b), hw in zip(((x0, x_start), (x_start + length, x1)), hw_end):
            if b - a > 1e-6:
                self.walls.append((a, hw, b, hw + t))
                self.walls.append((a, -hw - t, b, -hw))
                self.walls.append((a, hw + t, b, hmax))  # solid filler (not visible)
                self.walls.append((a, -hmax, b, -hw - t))
        self.walls.append((x0 - to, hmax, x1 + to, hmax + to))
        self.walls.append((x0 - to, -hmax - to, x1 + to, -hmax))
        self.bounds = (x0 - to - 0.5, -hmax - to - 0.5, x1 + to + 0.5, hmax + to + 0.5)
        # corridor clutter along the walls (benches, bins, printers, cabinets)
        placed: list[float] = []
        for _ in range(int(rng.integers(3, 9))):
            cx = rng.uniform(x0 + 0.5, x1 - 0.5)
            if any(abs(cx - p) < 2.0 for p in placed):
                continue
            side = 1 if rng.random() < 0.5 else -1
            hw = self._corridor_hw(cx, side)
            if hw is None:
                continue
            ln, dp = rng.uniform(0.3, 1.2), rng.uniform(0.25, 0.45)
            y_in = side * hw
            r = (cx, min(y_in, y_in - side * dp), cx + ln, max(y_in, y_in - side * dp))
            if not any(_overlap(r, _grow(d, 0.5)) for _, d in self.doors) and \
                    not any(_overlap(r, _grow(s, 0.3)) for s in self.stubs):
                self.draw.append(r)
                self.nav_block.append(r)
                placed.append(cx)

    def _corridor_hw(self, x: float, side: int) -> float | None:
        for r in self.corr_main:
            if r[0] <= x <= r[2] and ((side > 0 and r[3] > 0) or (side < 0 and r[1] < 0)):
                return abs(r[3] if side > 0 else r[1])
        return None

    def _slot(self, side: int, cat: str, xa: float, xb: float, y_front: float, y_back: float,
              t: float) -> None:
        rng = self.rng
        lo, hi = min(y_front, y_back), max(y_front, y_back)
        hmax = 8.0
        # dividing walls at both slot ends (full height to the shell, overlaps are harmless)
        self.walls.append((xa - t / 2, lo if side > 0 else -hmax, xa + t / 2, hmax if side > 0 else hi))
        self.walls.append((xb - t / 2, lo if side > 0 else -hmax, xb + t / 2, hmax if side > 0 else hi))
        back = (xa, y_back, xb, y_back + side * 0.2)
        self.walls.append((back[0], min(back[1], back[3]), back[2], max(back[1], back[3])))
        beyond = (xa, y_back + side * 0.2, xb, side * hmax)
        self.walls.append((beyond[0], min(beyond[1], beyond[3]), beyond[2], max(beyond[1], beyond[3])))
        if cat in ("stub", "alcove"):
            # an opening without front wall: a side corridor (ends at a wall) or alcove
            deep = rng.uniform(2.5, abs(y_back - y_front)) if cat == "stub" else rng.uniform(0.8, 2.0)
            y_end = y_front + side * deep
            self.walls.append((xa, min(y_end, y_back), xb, max(y_end, y_back)))
            r = (xa + t / 2, min(y_front, y_end), xb - t / 2, max(y_front, y_end))
            self.corridor.append(r)
            self.stubs.append(r)
            if cat == "alcove" and rng.random() < 0.6:  # a bench or printer in it
                ln = min(xb - xa - 0.4, rng.uniform(0.6, 1.4))
                yb = y_end - side * rng.uniform(0.4, 0.6)
                f = (xa + 0.2, min(yb, y_end), xa + 0.2 + ln, max(yb, y_end))
                self.draw.append(f)
                self.nav_block.append(f)
            return
        # front wall with a door
        fw = (xa, min(y_front, y_front + side * t), xb, max(y_front, y_front + side * t))
        self.walls.append(fw)
        u0 = xa + t / 2
        width = xb - xa - t
        depth = abs(y_back - y_front) - t
        if cat == "elevator":
            dep = rng.uniform(1.4, 2.1)
            wid = min(width, rng.uniform(1.3, 1.9))
            ex0 = u0 + (width - wid) / 2
            yb = y_front + side * (t + dep)
            self.walls.append((xa, min(yb, y_back), xb, max(yb, y_back)))  # shaft behind the car
            self.walls.append((xa, min(y_front, yb), ex0, max(y_front, yb)))
            self.walls.append((ex0 + wid, min(y_front, yb), xb, max(y_front, yb)))
            u0, width, depth = ex0, wid, dep
        elif cat in _DEPTH_LIMIT:
            # a cupboard wall or corridor nook may shorten offices, so depths overlap
            lo_d, hi_d = _DEPTH_LIMIT[cat]
            target = float(np.clip(rng.uniform(lo_d, hi_d), 2.6, depth))
            if depth - target > 0.4:
                yb = y_front + side * (t + target)
                self.walls.append((xa, min(yb, y_back), xb, max(yb, y_back)))
                depth = target
        door_w = {"elevator": (0.9, 1.1), "large_meeting_room": (0.9, 1.6),
                  "meeting_room": (0.85, 1.2)}.get(cat, (0.8, 1.0))
        dw = float(min(width - 0.3, rng.uniform(*door_w)))
        if cat == "elevator":
            du = (width - dw) / 2
        elif rng.random() < 0.6:
            du = rng.uniform(0.08, 0.5) if rng.random() < 0.5 else width - dw - rng.uniform(0.08, 0.5)
        else:
            du = rng.uniform(0.1, max(0.11, width - dw - 0.1))
        du = float(np.clip(du, 0.05, width - dw - 0.05))
        interior = (u0, min(y_front + side * t, y_front + side * (t + depth)), u0 + width,
                    max(y_front + side * t, y_front + side * (t + depth)))
        visited = cat not in ("closed", "open")
        room = Room(len(self.rooms), cat, interior, visited=visited, side=side)
        is_open = cat != "closed"
        if is_open:
            door = (u0 + du, fw[1], u0 + du + dw, fw[3])
            room.door = door
            self.carve.append(door)
            self.doors.append((room, door))
        self.rooms.append(room)
        # furniture, transformed from the room frame (u along x, v into the room)
        layout = _Room(rng, width, depth, du, dw)
        _furnish(cat, layout)
        if is_open and cat != "elevator":  # door leaf swung open against the wall
            hinge_left = rng.random() < 0.5
            ul = du - 0.05 if hinge_left else du + dw + 0.01
            layout.draw.append((ul, 0.0, ul + 0.04, dw * rng.uniform(0.85, 1.0)))
        yi = y_front + side * t

        def to_world(r: Rect) -> Rect:
            a, b = yi + side * r[1], yi + side * r[3]
            return (u0 + r[0], min(a, b), u0 + r[2], max(a, b))

        self.draw += [to_world(r) for r in layout.draw]
        self.nav_block += [to_world(r) for r in layout.nav_block]


def _overlap(a: Rect, b: Rect) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _grow(r: Rect, m: float) -> Rect:
    return (r[0] - m, r[1] - m, r[2] + m, r[3] + m)


# --------------------------------------------------------------------------- raster + nav
def _fill(state: np.ndarray, m: GridMap, r: Rect, value: int) -> None:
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
def _plan_path(plan: _Plan, nav_free: np.ndarray, clearance: np.ndarray, m: GridMap,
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


def _drive(path: np.ndarray, opts: dict) -> tuple[np.ndarray, np.ndarray]:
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


def _label_at(plan: _Plan, x: float, y: float) -> tuple[str | None, int]:
    for room, door in plan.doors:
        d = doorway_polygon(door)
        if d[0] <= x <= d[2] and d[1] <= y <= d[3]:
            return "doorway", 1000 + room.id
    for room in plan.rooms:
        r = room.rect
        if r[0] <= x <= r[2] and r[1] <= y <= r[3]:
            if room.category in ("open", "closed"):
                return None, -1
            return room.category, room.id
    for r in plan.corridor:
        if r[0] <= x <= r[2] and r[1] <= y <= r[3]:
            return "corridor", 2000
    return None, -1


def doorway_polygon(door: Rect) -> Rect:
    """Region labelled doorway: the door gap extended 0.25 m into both rooms."""
    return (door[0], door[1] - 0.25, door[2], door[3] + 0.25)


def _rot_rect(r: Rect, k: int) -> Rect:
    xs, ys = _rot_xy(np.array([r[0], r[2]]), np.array([r[1], r[3]]), k)
    return (float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max()))


def _rot_xy(x, y, k: int):
    x, y = np.asarray(x, float), np.asarray(y, float)
    for _ in range(k % 4):
        x, y = -y, x
    return x, y


def _rot_map(m: GridMap, k: int) -> GridMap:
    x0, x1, y0, y1 = m.bounds()
    xs, ys = _rot_xy(np.array([x0, x1]), np.array([y0, y1]), k)
    return GridMap(np.ascontiguousarray(np.rot90(m.state, k)), m.resolution,
                   (float(xs.min()), float(ys.min()), 0.0))


def _rotate_floor(f: Floor, k: int) -> Floor:
    """Turn a floor by k * 90 degrees counterclockwise about the world origin (exact)."""
    if k % 4 == 0:
        return f
    p = dict(f.places)
    p["x"], p["y"] = _rot_xy(p["x"], p["y"], k)
    p["theta"] = (np.asarray(p["theta"]) + k * math.pi / 2 + math.pi) % (2 * math.pi) - math.pi
    p["polar"] = np.roll(p["polar"], 14 * k, axis=-1)
    p["cartesian"] = np.ascontiguousarray(np.rot90(p["cartesian"], k, axes=(-2, -1)))
    p["scan"] = np.roll(p["scan"], p["scan"].shape[-1] // 4 * k, axis=-1)
    tx, ty = _rot_xy(f.trajectory[:, 0], f.trajectory[:, 1], k)
    traj = np.column_stack([tx, ty, f.trajectory[:, 2] + k * math.pi / 2])
    rooms = [Room(r.id, r.category, _rot_rect(r.rect, k), r.visited,
                  None if r.door is None else _rot_rect(r.door, k), r.side) for r in f.rooms]
    return Floor(f.index, _rot_map(f.truth, k), _rot_map(f.robot_map, k), rooms, traj, p,
                 [_rot_rect(r, k) for r in f.corridor],
                 [(i, _rot_rect(r, k)) for i, r in f.doorways])


def _simulate_floor(index: int, categories: list[str], rng: np.random.Generator, opts: dict,
                    progress=None) -> Floor:
    plan = _Plan(rng, index, categories)
    res = opts["resolution"]
    bx0, by0, bx1, by1 = plan.bounds
    w = math.ceil((bx1 - bx0) / res)
    h = math.ceil((by1 - by0) / res)
    truth = GridMap(np.ones((h, w), np.int8), res, (bx0, by0, 0.0))
    st = truth.state
    for r in plan.walls:
        _fill(st, truth, r, 2)
    for r in plan.carve:
        _fill(st, truth, r, 1)
    for r in plan.draw:
        _fill(st, truth, r, 2)
    block = st == 2
    for r in plan.nav_block:
        tmp = np.zeros_like(st)
        _fill(tmp, truth, r, 1)
        block |= tmp.astype(bool)
    clearance = ndimage.distance_transform_edt(~block) * res
    nav_free = clearance >= opts["robot_radius"]
    path = _plan_path(plan, nav_free, clearance, truth, rng)
    poses, turning = _drive(path, opts)

    fov = math.radians(opts["laser_fov"])
    beams = np.linspace(-fov / 2, fov / 2, opts["laser_beams"])
    mapper = OccupancyMapper(res, ((bx1 - bx0), (by1 - by0)), (bx0, by0))
    max_r = opts["laser_max_range"]
    places = {"x": [], "y": [], "theta": [], "label": [], "room_id": [], "polar": [],
              "cartesian": [], "scan": []}
    since_scan = np.inf
    since_place = np.inf
    prev = None
    for t in range(poses.shape[0]):
        x, y, th = poses[t]
        moved = 0.0 if prev is None else float(np.hypot(x - prev[0], y - prev[1]))
        prev = (x, y)
        since_scan += moved
        since_place += moved
        if since_scan >= opts["scan_step"] or turning[t] or t == 0:
            since_scan = 0.0
            rng_ = cast_rays(truth, (x, y, th), beams, max_r)
            noisy = rng_ + rng.normal(0, opts["range_noise"], beams.shape) + \
                rng.normal(0, 0.003, beams.shape) * np.minimum(rng_, max_r)
            noisy[~np.isfinite(rng_)] = max_r
            spurious = rng.random(beams.shape) < opts["spurious_rate"]
            noisy[spurious] = rng.uniform(0.3, 1.0, int(spurious.sum())) * np.minimum(
                noisy[spurious], max_r)
            noisy[rng.random(beams.shape) < opts["drop_rate"]] = np.nan
            est = (x + rng.normal(0, opts["pose_noise_xy"]), y + rng.normal(0, opts["pose_noise_xy"]),
                   th + math.radians(rng.normal(0, opts["pose_noise_theta"])))
            mapper.integrate(noisy, beams, est, max_range=max_r)
        label, room_id = _label_at(plan, x, y)
        step = opts["door_place_step"] if label == "doorway" else opts["place_step"]
        if turning[t] or label is None or since_place < step:
            continue
        since_place = since_place - step if since_place < 2 * step else 0.0  # keep the mean spacing
        window = mapper.window(x, y, max(opts["scan_max_range"], 5.1) + 0.2)
        polar, cart = local_grids(window, x=x, y=y)
        scan = virtual_scan(window, x=x, y=y, max_range=opts["scan_max_range"])
        for key, val in (("x", x), ("y", y), ("theta", th), ("label", label),
                         ("room_id", room_id), ("polar", polar), ("cartesian", cart),
                         ("scan", scan)):
            places[key].append(val)
        if progress is not None:
            progress(1)
    out = {k: np.asarray(v) for k, v in places.items()}
    doorways = [(room.id + 1000, doorway_polygon(d)) for room, d in plan.doors]
    return Floor(index, truth, mapper.map(), plan.rooms, poses, out, list(plan.corridor), doorways)


def _novel_plan(floors: int, novel_rooms) -> list[list[str]]:
    if novel_rooms is not None:
        plan = [list(v) for v in novel_rooms]
        if len(plan) != floors:
            raise ValueError(f"novel_rooms must give one list per floor ({floors}), got {len(plan)}")
        for v in plan:
            for c in v:
                if c not in NOVEL_CLASSES:
                    raise ValueError(f"unknown novel room kind {c!r}; expected one of {NOVEL_CLASSES}")
        return plan
    n = max(len(NOVEL_CLASSES), 2 * floors)
    out: list[list[str]] = [[] for _ in range(floors)]
    for i in range(n):
        out[i % floors].append(_NOVEL_PLAN[i % len(_NOVEL_PLAN)])
    return out


def _floor_turns(spec, floors: int, root: np.random.Generator) -> np.ndarray:
    """Quarter turns of each floor's map frame for the ``floor_turns`` option."""
    # drawn whatever the option, so the floors' contents do not depend on it
    turned = np.resize(root.permutation([0, 2, 0, 2]), floors)  # 0 or 180 degrees
    if isinstance(spec, str) or spec is None:
        if spec is None or spec == "turned":
            return turned
        if spec == "aligned":
            return np.zeros(floors, dtype=int)
        raise ValueError(f"floor_turns must be 'aligned', 'turned' or one quarter-turn count "
                         f"per floor, got {spec!r}")
    turns = np.asarray(spec, dtype=int)
    if turns.shape != (floors,):
        raise ValueError(f"floor_turns must give one quarter-turn count per floor ({floors}), "
                         f"got {spec!r}")
    return turns


def simulate_building(floors: int = 4, seed: int = 0, progress: bool = False,
                      **options) -> Building:
    """Simulate a building and keep the maps, rooms and trajectories (see :func:`simulate`)."""
    unknown = set(options) - set(DEFAULT_OPTIONS)
    if unknown:
        raise TypeError(f"unknown simulate option(s) {sorted(unknown)}; "
                        f"valid options: {sorted(DEFAULT_OPTIONS)}")
    if not isinstance(floors, (int, np.integer)) or floors < 1:
        raise ValueError(f"floors must be a positive integer, got {floors!r}")
    opts = {**DEFAULT_OPTIONS, **options}
    root = np.random.default_rng(np.random.SeedSequence([int(seed), 7031]))
    seeds = root.integers(0, 2**63 - 1, size=floors)
    novel = _novel_plan(floors, opts["novel_rooms"])
    turns = _floor_turns(opts["floor_turns"], floors, root)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=floors * 600, desc="simulating places", unit="place")
    result = []
    for k in range(floors):
        rng = np.random.default_rng(int(seeds[k]))
        cats = ["small_office"] * int(rng.integers(opts["small_offices"][0],
                                                   opts["small_offices"][1] + 1))
        cats += ["large_office"] * int(rng.integers(opts["large_offices"][0],
                                                    opts["large_offices"][1] + 1))
        cats += novel[k]
        floor = _simulate_floor(k, cats, rng, opts, bar.update if bar else None)
        result.append(_rotate_floor(floor, int(turns[k])))
    if bar is not None:
        bar.total = bar.n
        bar.refresh()
        bar.close()
    parts = []
    for f in result:
        p = f.places
        parts.append(Dataset(polar=p["polar"], cartesian=p["cartesian"], scan=p["scan"],
                             label=p["label"], floor=np.full(len(p["x"]), f.index),
                             x=p["x"], y=p["y"], theta=p["theta"], room_id=p["room_id"]))
    meta_opts = {k: (list(v) if isinstance(v, tuple) else v) for k, v in opts.items()}
    meta_opts["novel_rooms"] = novel
    meta_opts["floor_turns_deg"] = [int(t) * 90 for t in turns]
    metadata = {
        "source": "simulated",
        "generator": "spnkit_dgsm.data.simulate",
        "generator_version": GENERATOR_VERSION,
        "seed": int(seed),
        "floors": int(floors),
        "parameters": meta_opts,
        "known_classes": list(KNOWN_CLASSES),
        "novel_classes": list(NOVEL_CLASSES),
        "scan_max_range": float(opts["scan_max_range"]),
        "resolution": float(opts["resolution"]),
    }
    ds = Dataset.concatenate(parts, metadata=metadata)
    return Building(result, ds, opts)


def simulate(floors: int = 4, seed: int = 0, progress: bool = False, **options) -> Dataset:
    """Simulate an office building explored by a robot; return its place dataset.

    ``options`` override :data:`DEFAULT_OPTIONS` (map resolution, rooms per
    floor, novel room plan, place spacing, laser and pose noise, ...). The same
    ``floors``, ``seed`` and options always give the same data.
    """
    return simulate_building(floors, seed, progress=progress, **options).dataset
