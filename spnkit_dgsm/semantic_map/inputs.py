"""Where the places of a semantic map come from: a ROS map with places or a trajectory,
a robot log (ROS bag, CARMEN), or the simulated building.

Every loader returns a :class:`MapInput`: the occupancy map drawn under the places,
the places (map frame, metres) with their polar grids, and the true labels where
the input has them (``''`` otherwise). Grids come from the existing data pipeline
(:mod:`spnkit_dgsm.data`): ray-cast in the static map for map inputs, as the robot saw
them at the time for logs and the simulator.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..data.grid import GridMap
from ..data.sources import inside_free

__all__ = ["MapInput", "from_data_dir", "from_log_file", "from_map_places", "from_map_trajectory",
           "from_simulation", "read_poses_csv", "spaced"]


@dataclass
class MapInput:
    """Places to label on one floor."""

    name: str  # shown on the map (floor name)
    grid: GridMap  # occupancy map drawn under the places
    x: np.ndarray  # (N,) map frame, metres
    y: np.ndarray
    theta: np.ndarray
    polar: np.ndarray  # (N, 21, 56) int8
    label: np.ndarray  # (N,) true class, '' where unknown
    kind: str = "places"  # "places" (no order) or "trajectory" (poses in driving order)
    path: np.ndarray | None = None  # (T, 2) driven path to draw, if any
    source: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.x)
        self.polar = np.asarray(self.polar, dtype=np.int8).reshape(n, *np.shape(self.polar)[1:])
        self.label = np.asarray(self.label, dtype=str)
        for key in ("y", "theta", "label", "polar"):
            if len(getattr(self, key)) != n:
                raise ValueError(f"MapInput.{key}: expected {n} rows (as x), "
                                 f"got {len(getattr(self, key))}")
        if n == 0:
            raise ValueError(f"{self.name}: no places to label (the input has no place inside "
                             "the map's free space)")

    @property
    def has_labels(self) -> bool:
        return bool(np.any(self.label != ""))


def _labels(raw: np.ndarray, label_map) -> tuple[np.ndarray, np.ndarray]:
    """Map user labels to classes; '' stays unlabelled. Returns (labels, keep)."""
    from ..data.sources import resolve_labels

    raw = np.asarray(raw, dtype=str)
    out = np.full(len(raw), "", dtype=object)
    keep = np.ones(len(raw), dtype=bool)
    has = raw != ""
    if has.any():
        mapped, keep_l, _ = resolve_labels(raw[has], label_map)
        out[has] = mapped
        keep[np.flatnonzero(has)[~keep_l]] = False
    return out.astype(str), keep


def read_poses_csv(path) -> dict[str, np.ndarray]:
    """Poses CSV with a header: ``x,y`` and optional ``theta``, ``label`` (other columns ignored)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"trajectory CSV not found: {path}")
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        fields = [f.strip() for f in (reader.fieldnames or [])]
        if "x" not in fields or "y" not in fields:
            raise ValueError(f"{path}: header must contain x, y (optional theta, label); "
                             f"found {fields}")
        out: dict[str, list] = {"x": [], "y": [], "theta": [], "label": []}
        for line, row in enumerate(reader, start=2):
            row = {k.strip(): v for k, v in row.items() if k is not None}
            try:
                out["x"].append(float(row["x"]))
                out["y"].append(float(row["y"]))
                out["theta"].append(float(row.get("theta") or 0.0))
            except (TypeError, ValueError) as err:
                raise ValueError(f"{path}:{line}: x, y, theta must be numbers ({err})") from err
            out["label"].append((row.get("label") or "").strip())
    return {k: np.asarray(v, dtype=str if k == "label" else float) for k, v in out.items()}


def spaced(x, y, spacing: float) -> np.ndarray:
    """Indices of the poses kept every ``spacing`` metres of travel (the first one always)."""
    if spacing <= 0:
        return np.arange(len(x))
    keep, travelled = [0] if len(x) else [], 0.0
    for i in range(1, len(x)):
        travelled += float(np.hypot(x[i] - x[i - 1], y[i] - y[i - 1]))
        if travelled >= spacing - 1e-9:  # float sums of equal steps
            keep.append(i)
            travelled = 0.0
    return np.asarray(keep, dtype=np.int64)


def _name(path, name: str | None) -> str:
    """A floor's name: given, else its folder (``.../floor4/map.yaml``) or file stem."""
    if name:
        return name
    p = Path(path)
    return p.parent.name if p.stem in ("map", "floor") and p.parent.name else p.stem


def from_map_places(map_yaml, places_csv, label_map=None, name: str | None = None) -> MapInput:
    """Places of a CSV (``x,y[,theta],label``; empty label = unknown) in a ROS map."""
    from ..data.grid import polar_from_map
    from ..data.rosmap import read_places_csv, read_ros_map

    grid = read_ros_map(map_yaml)
    places = read_places_csv(places_csv)
    labels, keep = _labels(places["label"], label_map)
    sel = keep & inside_free(grid, places["x"], places["y"], str(places_csv), noun="place")[0]
    x, y = places["x"][sel], places["y"][sel]
    return MapInput(_name(map_yaml, name), grid, x, y, places["theta"][sel],
                    polar_from_map(grid, x=x, y=y), labels[sel], kind="places",
                    source={"map": str(map_yaml), "places": str(places_csv)})


def from_data_dir(data_dir, label_map=None) -> list[MapInput]:
    """Every floor of a data directory (see :func:`spnkit_dgsm.data.sources.find_floors`)."""
    from ..data.sources import find_floors

    return [from_map_places(y, c, label_map, name) for name, y, c in find_floors(data_dir)]


def from_map_trajectory(map_yaml, poses_csv, spacing: float = 0.5, label_map=None,
                        name: str | None = None) -> MapInput:
    """Poses of a trajectory CSV, one every ``spacing`` metres, observed in a ROS map."""
    from ..data.grid import polar_from_map
    from ..data.rosmap import read_ros_map

    grid = read_ros_map(map_yaml)
    poses = read_poses_csv(poses_csv)
    if len(poses["x"]) == 0:
        raise ValueError(f"{poses_csv}: expected at least one pose, got none")
    path = np.column_stack([poses["x"], poses["y"]])
    idx = spaced(poses["x"], poses["y"], spacing)
    labels, keep = _labels(poses["label"][idx], label_map)
    x, y = poses["x"][idx], poses["y"][idx]
    sel = keep & inside_free(grid, x, y, str(poses_csv), noun="pose")[0]
    x, y = x[sel], y[sel]
    return MapInput(_name(map_yaml, name), grid, x, y, poses["theta"][idx][sel],
                    polar_from_map(grid, x=x, y=y), labels[sel], kind="trajectory", path=path,
                    source={"map": str(map_yaml), "trajectory": str(poses_csv),
                            "spacing_m": float(spacing)})


def from_log_file(log, fmt: str = "auto", spacing: float = 0.5, rooms_json=None, label_map=None,
                  resolution: float = 0.05, name: str | None = None, **bag_options) -> MapInput:
    """Poses along a ROS bag or CARMEN log, every ``spacing`` metres, as the robot saw them.

    The map drawn underneath integrates every scan of the log; a rooms JSON labels the
    poses (polygon containing them), as ``spnkit-dgsm data from-log`` does.
    """
    from ..data.logs import from_log, map_from_scans, read_bag, read_carmen

    ds = from_log(log, rooms_json=rooms_json, label_map=label_map, fmt=fmt,
                  resolution=resolution, place_step=spacing, **bag_options)
    scans = read_bag(log, **bag_options) if ds.metadata["format"] == "bag" else read_carmen(log)
    grid = map_from_scans(scans, resolution)
    path = np.asarray([s.pose[:2] for s in scans])
    return MapInput(name or Path(log).stem, grid, ds.x, ds.y, ds.theta, ds.polar, ds.label,
                    kind="trajectory", path=path,
                    source={"log": str(log), "format": ds.metadata["format"],
                            "spacing_m": float(spacing)})


def from_simulation(seed: int = 2, floor: int = 0, floors: int = 1, **options) -> MapInput:
    """One floor of a simulated building: the robot's map, its path and the places on it.

    The default seed 2 is neither the evaluation building (seed 0, the default data set
    that ``spnkit-dgsm train`` uses) nor the development building (seed 1), so a model
    trained on the default data is evaluated on places it has never seen.
    """
    from ..data.simulate import simulate_building

    if not 0 <= floor < floors:
        raise ValueError(f"--floor: expected a floor in [0, {floors}), got {floor}")
    building = simulate_building(floors, seed, progress=False, **options)
    f = building.floors[floor]
    p = f.places
    return MapInput(f"simulated building (seed {seed}), floor {floor}", f.robot_map, p["x"],
                    p["y"], p["theta"], p["polar"], p["label"], kind="trajectory",
                    path=np.asarray(f.trajectory)[:, :2],
                    source={"simulated": True, "seed": int(seed), "floor": int(floor),
                            "options": {k: v for k, v in options.items()}})
