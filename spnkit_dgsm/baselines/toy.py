"""A tiny, structured toy data set with the DGSM Dataset contract (for tests and examples).

Every place is a rectangular room (a disc for some novel classes) whose size depends
on the class, seen from a random position and heading. The 360-degree scan is ray
cast exactly; the polar and Cartesian grids follow from the scan (empty before the
hit, occupied at the hit, unknown behind it). Much simpler than the simulator in
:mod:`spnkit_dgsm.data`, but with the same arrays, so baselines can be tested without it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..geometry import N_ANGLES

#: class -> (width range, length range) in metres; None width marks a disc of that radius.
TOY_ROOMS: dict[str, tuple[tuple[float, float] | None, tuple[float, float]]] = {
    "corridor": ((1.6, 2.4), (14.0, 22.0)),
    "doorway": ((0.8, 1.2), (2.5, 4.0)),
    "small_office": ((2.8, 3.6), (3.0, 4.2)),
    "large_office": ((5.0, 6.5), (6.0, 8.5)),
    "kitchen": (None, (2.0, 3.0)),
    "meeting_room": ((4.0, 4.6), (9.0, 11.0)),
}
N_BEAMS = 360


def polar_ring_edges() -> np.ndarray:
    """The 22 ring edges of the DGSM polar grid (0.3 m, widths 0.04 m x 1.15^k)."""
    edges, width = [0.3], 0.04
    while edges[-1] <= 5.0:
        edges.append(edges[-1] + width)
        width *= 1.15
    return np.asarray(edges)


@dataclass
class ToyDataset:
    """Arrays of the DGSM Dataset contract, with ``subset`` and ``len``."""

    polar: np.ndarray
    cartesian: np.ndarray
    scan: np.ndarray
    label: np.ndarray
    floor: np.ndarray
    metadata: dict[str, Any] = field(default_factory=lambda: {"scan_max_range": 10.0})

    def __len__(self) -> int:
        return len(self.label)

    def subset(self, mask: np.ndarray) -> ToyDataset:
        """The samples where ``mask`` is True (or at the given indices)."""
        return ToyDataset(
            self.polar[mask],
            self.cartesian[mask],
            self.scan[mask],
            self.label[mask],
            self.floor[mask],
            dict(self.metadata),
        )


def _scan(rng: np.random.Generator, room, max_range: float) -> np.ndarray:
    width, length = room
    heading = rng.uniform(0, 2 * np.pi)
    ang = np.deg2rad(-180.0 + np.arange(N_BEAMS)) - heading
    dx, dy = np.cos(ang), np.sin(ang)
    if width is None:
        r = rng.uniform(*length)
        px, py = rng.uniform(-0.5, 0.5, 2) * r
        b = px * dx + py * dy
        t = -b + np.sqrt(b**2 - (px**2 + py**2 - r**2))
    else:
        w, h = rng.uniform(*width), rng.uniform(*length)
        px, py = rng.uniform(-0.3, 0.3) * w, rng.uniform(-0.3, 0.3) * h
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(dx > 0, (w / 2 - px) / dx, np.where(dx < 0, (-w / 2 - px) / dx, np.inf))
            ty = np.where(dy > 0, (h / 2 - py) / dy, np.where(dy < 0, (-h / 2 - py) / dy, np.inf))
        t = np.minimum(tx, ty)
    return np.minimum(t + rng.normal(0, 0.01, N_BEAMS), max_range).clip(0.05, max_range)


def _polar(scan: np.ndarray, edges: np.ndarray, n_angles: int = N_ANGLES) -> np.ndarray:
    centre = (-180.0 + (np.arange(n_angles) + 0.5) * 360.0 / n_angles).round().astype(int)
    hit = scan[(centre + 180) % N_BEAMS]
    lo, hi = edges[:-1, None], edges[1:, None]
    grid = np.where(hi <= hit[None], 1, np.where(lo <= hit[None], 2, 0))
    return grid.astype(np.int8)


def _cartesian(scan: np.ndarray, size: int = 36, extent: float = 10.0) -> np.ndarray:
    s = extent / size
    c = (np.arange(size) - (size - 1) / 2) * s
    x, y = np.meshgrid(c, -c)
    d = np.hypot(x, y)
    beam = (np.round(np.degrees(np.arctan2(y, x))).astype(int) + 180) % N_BEAMS
    hit = scan[beam]
    grid = np.where(d < hit - s / 2, 1, np.where(d <= hit + s / 2, 2, 0))
    return grid.astype(np.int8)


def toy_dataset(
    n_per_class: int = 20,
    classes: tuple[str, ...] = ("corridor", "doorway", "small_office", "large_office"),
    floors: tuple[int, ...] = (1, 2, 3),
    seed: int = 0,
    max_range: float = 10.0,
) -> ToyDataset:
    """``n_per_class`` places of every class on every floor (deterministic for a seed)."""
    unknown = [c for c in classes if c not in TOY_ROOMS]
    if unknown:
        raise ValueError(f"unknown toy classes {unknown}; choose from {sorted(TOY_ROOMS)}")
    rng = np.random.default_rng(seed)
    edges = polar_ring_edges()
    scans, labels, fl = [], [], []
    for f in floors:
        for c in classes:
            for _ in range(n_per_class):
                scans.append(_scan(rng, TOY_ROOMS[c], max_range))
                labels.append(c)
                fl.append(f)
    scan = np.asarray(scans, dtype=np.float32)
    return ToyDataset(
        polar=np.stack([_polar(s, edges) for s in scan]),
        cartesian=np.stack([_cartesian(s) for s in scan]),
        scan=scan,
        label=np.asarray(labels),
        floor=np.asarray(fl, dtype=int),
        metadata={"scan_max_range": max_range},
    )
