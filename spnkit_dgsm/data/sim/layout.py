"""Simulated floor layouts: rooms along a corridor, their furniture at laser height, labels.

:class:`Plan` draws a floor (corridor pieces, rooms on both sides, doors, side corridors
and alcoves) and the rectangles to raster; :func:`label_at` names the place class at a
point; :class:`Room`, :class:`Floor` and :class:`Building` hold the simulator's output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..dataset import Dataset
from ..grid import GridMap

__all__ = ["Building", "Floor", "Plan", "Rect", "Room", "doorway_polygon", "label_at"]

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


class Plan:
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


def label_at(plan: Plan, x: float, y: float) -> tuple[str | None, int]:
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
