"""The simulated robot on one floor: a noisy 180-degree laser, a log-odds map built with
slightly noisy poses, and the places sampled along its path (observed in the map as it
was at that moment)."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from ..grid import GridMap, local_grids, virtual_scan
from ..mapping import OccupancyMapper, cast_rays
from .layout import Floor, Plan, doorway_polygon, label_at
from .navigation import drive, fill_rect, plan_path

__all__ = ["simulate_floor"]


def simulate_floor(index: int, categories: list[str], rng: np.random.Generator, opts: dict,
                    progress=None) -> Floor:
    plan = Plan(rng, index, categories)
    res = opts["resolution"]
    bx0, by0, bx1, by1 = plan.bounds
    w = math.ceil((bx1 - bx0) / res)
    h = math.ceil((by1 - by0) / res)
    truth = GridMap(np.ones((h, w), np.int8), res, (bx0, by0, 0.0))
    st = truth.state
    for r in plan.walls:
        fill_rect(st, truth, r, 2)
    for r in plan.carve:
        fill_rect(st, truth, r, 1)
    for r in plan.draw:
        fill_rect(st, truth, r, 2)
    block = st == 2
    for r in plan.nav_block:
        tmp = np.zeros_like(st)
        fill_rect(tmp, truth, r, 1)
        block |= tmp.astype(bool)
    clearance = ndimage.distance_transform_edt(~block) * res
    nav_free = clearance >= opts["robot_radius"]
    path = plan_path(plan, nav_free, clearance, truth, rng)
    poses, turning = drive(path, opts)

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
        label, room_id = label_at(plan, x, y)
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
