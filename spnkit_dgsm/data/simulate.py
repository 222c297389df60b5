"""The simulated office building (kept importable here; the code is in :mod:`.sim`).

Each floor is a long corridor of varying width with rooms on both sides (small
and large offices, novel-kind rooms, closed filler rooms, side corridors and
alcoves), explored by a robot with a noisy 180-degree laser; see :mod:`.sim`.
"""

from .sim import (
    DEFAULT_OPTIONS,
    GENERATOR_VERSION,
    Building,
    Floor,
    Room,
    doorway_polygon,
    simulate,
    simulate_building,
)

__all__ = [
    "DEFAULT_OPTIONS",
    "GENERATOR_VERSION",
    "Building",
    "Floor",
    "Room",
    "doorway_polygon",
    "simulate",
    "simulate_building",
]
