"""Datasets from files: ROS maps + labelled places, the simulator's output, the cached default."""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path

import numpy as np
import yaml

from .dataset import KNOWN_CLASSES, NOVEL_CLASSES, Dataset
from .grid import GridMap, local_grids, virtual_scan
from .rosmap import (
    read_places_csv,
    read_ros_map,
    write_places_csv,
    write_rooms_json,
    write_ros_map,
)

__all__ = [
    "default_cache_dir",
    "default_dataset",
    "find_floors",
    "floor_name",
    "from_ros_map",
    "inside_free",
    "load_floors",
    "load_label_map",
    "resolve_labels",
    "write_building",
]


def load_label_map(label_map) -> tuple[dict[str, str | None], list[str] | None, list[str] | None]:
    """Normalise a label map: a dict ``{user: class or None}`` or a JSON/YAML file.

    A file may hold the flat mapping or ``{"classes": {...}, "known": [...], "novel": [...]}``.
    Returns ``(mapping, known, novel)`` (``known``/``novel`` may be None).
    """
    if label_map is None:
        return {}, None, None
    if isinstance(label_map, (str, os.PathLike)):
        path = Path(label_map)
        if not path.exists():
            raise FileNotFoundError(f"label map file not found: {path}")
        try:
            label_map = yaml.safe_load(path.read_text())  # YAML is a superset of JSON
        except yaml.YAMLError as err:
            raise ValueError(f"{path}: label map is not valid JSON/YAML ({err})") from err
    if not isinstance(label_map, dict):
        raise TypeError(f"label_map must be a mapping of user labels to classes, got "
                        f"{type(label_map).__name__}")
    known = novel = None
    if "classes" in label_map and isinstance(label_map["classes"], dict):
        known = label_map.get("known")
        novel = label_map.get("novel")
        label_map = label_map["classes"]
    mapping = {str(k): (None if v is None else str(v)) for k, v in label_map.items()}
    return mapping, (list(known) if known else None), (list(novel) if novel else None)


def resolve_labels(labels: np.ndarray, label_map=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Map user labels to model classes. Returns (labels, keep mask, class metadata)."""
    mapping, known, novel = load_label_map(label_map)
    labels = np.asarray(labels, dtype=str)
    if mapping:
        unknown = sorted(set(labels.tolist()) - set(mapping))
        if unknown:
            raise ValueError(f"labels {unknown} are not in the label map; map each user label to a "
                             f"class (or to null to drop it). Mapped labels: {sorted(mapping)}")
        out = np.asarray([mapping[v] or "" for v in labels], dtype=str)
        keep = np.asarray([mapping[v] is not None for v in labels])
    else:
        allowed = set(KNOWN_CLASSES) | set(NOVEL_CLASSES)
        unknown = sorted(set(labels.tolist()) - allowed)
        if unknown:
            raise ValueError(f"unknown labels {unknown}; expected one of {sorted(allowed)} or pass "
                             f"label_map={{'your label': 'class', ...}} to map them")
        out, keep = labels, np.ones(len(labels), dtype=bool)
    known = known or [c for c in KNOWN_CLASSES]
    targets = sorted(set(out[keep].tolist()))
    novel = novel or sorted(set(NOVEL_CLASSES) | {t for t in targets if t not in known})
    return out, keep, {"known_classes": list(known), "novel_classes": list(novel)}


def _observe(grid: GridMap, x, y, scan_max_range: float):
    polar, cart = local_grids(grid, x=x, y=y)
    scan = virtual_scan(grid, x=x, y=y, max_range=scan_max_range)
    return polar, cart, scan


def inside_free(grid, x, y, what: str, noun: str = "point") -> tuple[np.ndarray, int, int]:
    """(mask of the positions inside ``grid`` and not in an occupied cell, how many are
    outside, how many in occupied cells); warns when any are skipped (``what`` names the
    source in the warning)."""
    inside = grid.contains(x, y)
    in_wall = inside & (grid.value_at(x, y) == 2)
    n_out, n_wall = int((~inside).sum()), int(in_wall.sum())
    if n_out or n_wall:
        warnings.warn(f"{what}: skipped {n_out} {noun}(s) outside the map and {n_wall} inside "
                      f"occupied cells (of {len(x)})", stacklevel=3)
    return inside & ~in_wall, n_out, n_wall


def from_ros_map(map_yaml, places_csv, label_map=None, floor: int = 0,
                 scan_max_range: float = 10.0) -> Dataset:
    """Dataset from a ROS map (YAML + image) and labelled places (CSV ``x,y[,theta],label``).

    Local polar/Cartesian grids are what is visible from each place in the map
    within 5 m; the 360-degree virtual scan is ray-cast in the same map. Places
    outside the map or inside occupied cells are skipped with a warning.
    ``label_map`` maps user labels to model classes (see :func:`load_label_map`).
    """
    grid = read_ros_map(map_yaml)
    places = read_places_csv(places_csv)
    labels, keep, classes = resolve_labels(places["label"], label_map)
    x, y = places["x"], places["y"]
    free, n_out, n_wall = inside_free(grid, x, y, str(places_csv), noun="place")
    sel = keep & free
    polar, cart, scan = _observe(grid, x[sel], y[sel], scan_max_range)
    meta = {"source": "ros_map", "map_yaml": str(map_yaml), "places_csv": str(places_csv),
            "scan_max_range": float(scan_max_range), "resolution": grid.resolution,
            "skipped_outside": n_out, "skipped_in_wall": n_wall, **classes}
    return Dataset(polar=polar, cartesian=cart, scan=scan, label=labels[sel],
                   floor=np.full(int(sel.sum()), floor), x=x[sel], y=y[sel],
                   theta=places["theta"][sel], metadata=meta)


def _places_for(yaml_path: Path, flat: bool) -> Path | None:
    """The places CSV of a map: ``<stem>.csv``, ``<stem>_places.csv`` (``floor0_map.yaml`` ->
    ``floor0_places.csv`` too) or, in a folder per floor, ``places.csv`` or its only CSV."""
    stem = yaml_path.stem
    base = stem.removesuffix("_map")
    names = [f"{stem}.csv", f"{stem}_places.csv", f"{base}.csv", f"{base}_places.csv"]
    if not flat:
        names.append("places.csv")
    for n in dict.fromkeys(names):
        if (yaml_path.parent / n).exists():
            return yaml_path.parent / n
    if not flat:
        csvs = sorted(yaml_path.parent.glob("*.csv"))
        if len(csvs) == 1:
            return csvs[0]
    return None


def find_floors(data_dir) -> list[tuple[str, Path, Path]]:
    """``(name, map YAML, places CSV)`` of every floor in ``data_dir``, sorted by name.

    Two layouts: flat (``floor4.yaml`` + ``floor4.csv`` or ``floor4_places.csv``; the
    name is the file stem without ``_map``) or one folder per floor (``floor4/map.yaml``,
    or any single ``*.yaml``, with ``places.csv`` or its only CSV; the name is the folder).
    Maps without a places file are skipped with a warning (e.g. the simulator's
    ``*_truth.yaml``); none at all is an error naming what was looked for.
    """
    root = Path(data_dir)
    if not root.is_dir():
        raise FileNotFoundError(f"--data {root}: expected a directory of floors, got "
                                + ("a file" if root.exists() else "nothing there"))
    found: list[tuple[str, Path, Path]] = []
    lonely: list[str] = []
    for y in sorted(root.glob("*.yaml")):
        csv_path = _places_for(y, flat=True)
        stem = y.stem.removesuffix("_map")
        (found.append((stem, y, csv_path)) if csv_path else lonely.append(y.name))
    for sub in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        maps = sorted(sub.glob("*.yaml"))
        if not maps:
            continue
        y = sub / "map.yaml" if (sub / "map.yaml").exists() else maps[0]
        if len(maps) > 1 and y.name != "map.yaml":
            lonely.append(f"{sub.name}/ (several *.yaml, none named map.yaml)")
            continue
        csv_path = _places_for(y, flat=False)
        (found.append((sub.name, y, csv_path)) if csv_path else
         lonely.append(f"{sub.name}/{y.name}"))
    if not found:
        raise FileNotFoundError(
            f"--data {root}: expected floors as <name>.yaml + <name>.csv (or <name>_places.csv), "
            f"or one folder per floor holding map.yaml and its places CSV; found "
            + (f"maps without places files: {', '.join(lonely)}" if lonely else "no *.yaml map"))
    if lonely:
        warnings.warn(f"--data {root}: skipped maps without a places file: {', '.join(lonely)}",
                      stacklevel=2)
    return sorted(found, key=lambda f: f[0])


def load_floors(data_dir, label_map=None) -> Dataset:
    """One dataset of every floor in ``data_dir`` (see :func:`find_floors`).

    Floors are numbered 0, 1, ... in name order; ``metadata["floor_names"]`` maps each
    number (as a string) to its name and ``metadata["floor_maps"]`` to its map YAML.
    """
    floors = find_floors(data_dir)
    parts = []
    for k, (_name, y, csv_path) in enumerate(floors):
        parts.append(from_ros_map(y, csv_path, label_map=label_map, floor=k))
    meta = json.loads(json.dumps(parts[0].metadata, default=str))
    meta.update(source="ros_maps", data_dir=str(data_dir),
                floor_names={str(k): f[0] for k, f in enumerate(floors)},
                floor_maps={str(k): str(f[1]) for k, f in enumerate(floors)},
                floor_places={str(k): str(f[2]) for k, f in enumerate(floors)})
    for key in ("map_yaml", "places_csv"):
        meta.pop(key, None)
    return Dataset.concatenate(parts, metadata=meta)


def floor_name(dataset, floor: int) -> str:
    """The name of floor ``floor`` of a dataset (its folder or file name), or ``floor N``."""
    return str(dataset.metadata.get("floor_names", {}).get(str(int(floor)), f"floor {floor}"))


def _rect_poly(r) -> list[list[float]]:
    x0, y0, x1, y1 = (round(float(v), 4) for v in r)
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def floor_rooms(floor) -> list[dict]:
    """Room outlines of a simulated floor (doorways, rooms, corridor pieces)."""
    rooms = [{"id": i, "category": "doorway", "polygon": _rect_poly(r)} for i, r in floor.doorways]
    for r in floor.rooms:
        cat = r.category if r.category not in ("open", "closed") else "other"
        rooms.append({"id": r.id, "category": cat, "polygon": _rect_poly(r.rect),
                      "visited": bool(r.visited)})
    rooms += [{"id": 2000, "category": "corridor", "polygon": _rect_poly(r)}
              for r in floor.corridor]
    return rooms


def write_building(building, out_dir, image_format: str = "pgm") -> dict[str, list[Path]]:
    """Write each floor (robot map YAML + image, true map, places CSV, rooms JSON) and the dataset."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[Path]] = {"maps": [], "places": [], "rooms": [], "dataset": []}
    for f in building.floors:
        stem = f"floor{f.index}"
        written["maps"].append(write_ros_map(f.robot_map, out / f"{stem}_map.yaml", image_format))
        write_ros_map(f.truth, out / f"{stem}_truth.yaml", image_format)
        p = f.places
        written["places"].append(write_places_csv(out / f"{stem}_places.csv", p["x"], p["y"],
                                                  p["label"], p["theta"]))
        written["rooms"].append(write_rooms_json(out / f"{stem}_rooms.json", floor_rooms(f),
                                                 floor=f.index, frame="map", units="m"))
    written["dataset"].append(building.dataset.save(out / "dataset.npz"))
    return written


def default_cache_dir() -> Path:
    """``$SPNKIT_DGSM_CACHE`` or ``~/.cache/spnkit_dgsm``."""
    env = os.environ.get("SPNKIT_DGSM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "spnkit_dgsm"


QUICK_OPTIONS = {"place_step": 0.6, "door_place_step": 0.4, "small_offices": (2, 3),
                 "large_offices": (2, 3)}


def default_dataset(cache_dir=None, quick: bool = False, progress: bool = False,
                    **sim_options) -> Dataset:
    """The default simulated dataset (4 floors, seed 0 unless overridden), cached on disk.

    ``quick=True`` gives a smaller set (sparser places, fewer offices) for fast
    runs. The cache key covers the generator version and every option, so
    changing either makes a new file.
    """
    from .simulate import DEFAULT_OPTIONS, GENERATOR_VERSION, simulate

    opts = {"floors": 4, "seed": 0, **DEFAULT_OPTIONS, **(QUICK_OPTIONS if quick else {}),
            **sim_options}
    key_src = json.dumps({"version": GENERATOR_VERSION, **opts}, sort_keys=True, default=list)
    key = hashlib.sha256(key_src.encode()).hexdigest()[:16]
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / f"simulated_{key}.npz"
    if path.exists():
        try:
            return Dataset.load(path)
        except ValueError:
            pass  # unreadable cache file: regenerate
    floors, seed = opts.pop("floors"), opts.pop("seed")
    ds = simulate(floors=floors, seed=seed, progress=progress, **opts)
    ds.save(path)
    return ds
