"""The geometry of DGSM's local grids and its class lists: one source of truth.

Every other module (the data pipeline, the model, the structure plugin, the
baselines) imports these names from here.

* Polar grid: :data:`N_RINGS` rings (first axis) x :data:`N_ANGLES` angle bins
  (second axis). Ring ``r`` spans radii ``RING_EDGES[r]`` to ``RING_EDGES[r + 1]``
  metres; angle bin ``j`` holds directions from ``ANGLE_EDGES[j]`` to
  ``ANGLE_EDGES[j + 1]`` degrees. Cell ``(r, j)`` is network variable
  ``r * N_ANGLES + j`` (:data:`N_CELLS` cells); the class variable follows them.
* Cell states: :data:`UNKNOWN` 0, :data:`EMPTY` 1, :data:`OCCUPIED` 2
  (:data:`N_STATES`); ``-1`` marks a missing (masked) cell.
* Cartesian local grid: :data:`CART_CELLS` x :data:`CART_CELLS` cells over
  :data:`CART_EXTENT` metres.
* The paper's views: :data:`N_VIEWS` views of consecutive angle bins (45 degrees).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ANGLE_EDGES",
    "CART_CELLS",
    "CART_EXTENT",
    "EMPTY",
    "KNOWN_CLASSES",
    "MAX_RADIUS",
    "NOVEL_CLASSES",
    "N_ANGLES",
    "N_CELLS",
    "N_RINGS",
    "N_STATES",
    "N_VIEWS",
    "OCCUPIED",
    "RING_EDGES",
    "SCAN_BEAMS",
    "UNKNOWN",
    "ring_edges",
]

UNKNOWN, EMPTY, OCCUPIED = 0, 1, 2
N_STATES = 3


def ring_edges(start: float = 0.3, first_width: float = 0.04, growth: float = 1.15,
               max_radius: float = 5.0) -> np.ndarray:
    """Ring edges: from ``start``, widths ``first_width * growth**k``, until past ``max_radius``."""
    edges = [start]
    width = first_width
    while edges[-1] < max_radius:
        edges.append(edges[-1] + width)
        width *= growth
    return np.asarray(edges, dtype=np.float64)


RING_EDGES = ring_edges()
N_RINGS = len(RING_EDGES) - 1
N_ANGLES = 56
N_CELLS = N_RINGS * N_ANGLES
ANGLE_EDGES = np.linspace(-180.0, 180.0, N_ANGLES + 1)
MAX_RADIUS = float(RING_EDGES[-1])
N_VIEWS = 8
CART_CELLS = 36
CART_EXTENT = 10.0
SCAN_BEAMS = 360

#: the place classes a model is trained on, in report order
KNOWN_CLASSES: tuple[str, ...] = ("corridor", "doorway", "small_office", "large_office")
#: the classes that are novel to a model trained on KNOWN_CLASSES
NOVEL_CLASSES: tuple[str, ...] = (
    "kitchen", "meeting_room", "large_meeting_room", "elevator", "living_room",
)
