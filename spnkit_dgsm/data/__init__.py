"""DGSM data: simulated office building, real-robot loaders and the polar-grid pipeline."""

from pathlib import Path as _Path

import spnkit as _spnkit

# the jitted ray casting inlines helpers and constants from other modules (grid,
# geometry): drop the package's cached kernels when any of those sources changed
_PKG = _Path(__file__).resolve().parent.parent
_spnkit.purge_stale_numba_cache(_PKG, [*(_PKG / "data").rglob("*.py"), _PKG / "geometry.py"])

from .dataset import KNOWN_CLASSES, NOVEL_CLASSES, Dataset
from .errors import DatasetError
from .grid import (
    ANGLE_EDGES,
    CART_CELLS,
    CART_EXTENT,
    N_ANGLES,
    N_RINGS,
    RING_EDGES,
    GridMap,
    cartesian_from_map,
    local_grids,
    polar_from_map,
    virtual_scan,
)
from .logs import LaserScan, from_log, read_bag, read_carmen
from .mapping import OccupancyMapper
from .rosmap import read_ros_map, write_ros_map
from .simulate import GENERATOR_VERSION, simulate, simulate_building
from .sources import default_dataset, from_ros_map, write_building

__all__ = [
    "ANGLE_EDGES",
    "CART_CELLS",
    "CART_EXTENT",
    "GENERATOR_VERSION",
    "KNOWN_CLASSES",
    "NOVEL_CLASSES",
    "N_ANGLES",
    "N_RINGS",
    "RING_EDGES",
    "Dataset",
    "DatasetError",
    "GridMap",
    "LaserScan",
    "OccupancyMapper",
    "cartesian_from_map",
    "default_dataset",
    "from_log",
    "from_ros_map",
    "local_grids",
    "polar_from_map",
    "read_bag",
    "read_carmen",
    "read_ros_map",
    "simulate",
    "simulate_building",
    "virtual_scan",
    "write_building",
    "write_ros_map",
]
