"""The simulated office building, in parts: :mod:`.layout` (floors, rooms, furniture,
labels), :mod:`.navigation` (obstacles, paths, driving), :mod:`.robot` (laser, mapping,
places) and :mod:`.building` (the options, turned floor frames, the whole building).
"""

from .building import DEFAULT_OPTIONS, GENERATOR_VERSION, simulate, simulate_building
from .layout import Building, Floor, Room, doorway_polygon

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
