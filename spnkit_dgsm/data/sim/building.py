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

import math

import numpy as np

from ...geometry import KNOWN_CLASSES, N_ANGLES, NOVEL_CLASSES
from ..dataset import Dataset
from ..grid import GridMap
from .layout import Building, Floor, Rect, Room
from .robot import simulate_floor

__all__ = ["DEFAULT_OPTIONS", "GENERATOR_VERSION", "simulate", "simulate_building"]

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
    p["polar"] = np.roll(p["polar"], N_ANGLES // 4 * k, axis=-1)
    p["cartesian"] = np.ascontiguousarray(np.rot90(p["cartesian"], k, axes=(-2, -1)))
    p["scan"] = np.roll(p["scan"], p["scan"].shape[-1] // 4 * k, axis=-1)
    tx, ty = _rot_xy(f.trajectory[:, 0], f.trajectory[:, 1], k)
    traj = np.column_stack([tx, ty, f.trajectory[:, 2] + k * math.pi / 2])
    rooms = [Room(r.id, r.category, _rot_rect(r.rect, k), r.visited,
                  None if r.door is None else _rot_rect(r.door, k), r.side) for r in f.rooms]
    return Floor(f.index, _rot_map(f.truth, k), _rot_map(f.robot_map, k), rooms, traj, p,
                 [_rot_rect(r, k) for r in f.corridor],
                 [(i, _rot_rect(r, k)) for i, r in f.doorways])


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
        floor = simulate_floor(k, cats, rng, opts, bar.update if bar else None)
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
