"""Files robotics people use: ROS map_server maps, labelled places (CSV), room outlines (JSON)."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError
from spnkit.io import atomic_open

from .errors import DatasetError, check_map_cells
from .grid import GridMap

__all__ = [
    "label_points",
    "read_places_csv",
    "read_rooms_json",
    "read_ros_map",
    "write_places_csv",
    "write_rooms_json",
    "write_ros_map",
]

_REQUIRED = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")


def _atomic_write(path: Path, data: bytes) -> None:
    with atomic_open(path, "wb") as fh:
        fh.write(data)


# --------------------------------------------------------------------------- ROS maps
#: metres per pixel accepted in a map YAML (1 mm .. 10 m; outside is a unit or typing error)
RESOLUTION_RANGE = (1e-3, 10.0)


def read_ros_map(map_yaml, max_cells: int | None = None) -> GridMap:
    """Read a ROS map_server map (YAML + PGM/PNG) into a :class:`GridMap`.

    Honours ``resolution``, ``origin`` [x, y, yaw], ``negate``, ``occupied_thresh``,
    ``free_thresh`` and ``mode`` (trinary/scale: thresholds on the pixel
    occupancy p = (255 - v) / 255, or v / 255 when negated; raw: v / 100).
    """
    map_yaml = Path(map_yaml)
    if not map_yaml.exists():
        raise FileNotFoundError(f"map YAML not found: {map_yaml}")
    try:
        meta = yaml.safe_load(map_yaml.read_text())
    except yaml.YAMLError as err:
        raise DatasetError(f"{map_yaml}: not valid YAML ({err})") from err
    if not isinstance(meta, dict):
        msg = f"{map_yaml}: expected a mapping with keys {list(_REQUIRED)}, got {type(meta).__name__}"
        raise DatasetError(msg)  # noqa: TRY004 - bad file content, not a bad argument
    missing = [k for k in _REQUIRED if k not in meta]
    if missing:
        raise DatasetError(f"{map_yaml}: missing map_server key(s) {missing} "
                         f"(a ROS map YAML needs {list(_REQUIRED)})")
    try:
        res = float(meta["resolution"])
        occ_t = float(meta["occupied_thresh"])
        free_t = float(meta["free_thresh"])
    except (TypeError, ValueError) as err:
        raise DatasetError(f"{map_yaml}: resolution and thresholds must be numbers ({err})") from err
    lo, hi = RESOLUTION_RANGE
    if not (math.isfinite(res) and lo <= res <= hi):
        raise DatasetError(f"{map_yaml}: resolution must be in [{lo}, {hi}] metres/pixel, got "
                           f"{meta['resolution']!r}")
    if not (0.0 <= free_t < occ_t <= 1.0):
        raise DatasetError(f"{map_yaml}: need 0 <= free_thresh < occupied_thresh <= 1, got "
                         f"free_thresh={free_t}, occupied_thresh={occ_t}")
    origin = meta["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise DatasetError(f"{map_yaml}: origin must be [x, y, yaw], got {origin!r}")
    try:
        origin = tuple(float(v) for v in origin)
    except (TypeError, ValueError) as err:
        raise DatasetError(f"{map_yaml}: origin must be three numbers, got {meta['origin']!r}") from err
    if not all(math.isfinite(v) for v in origin):
        raise DatasetError(f"{map_yaml}: origin must be three finite numbers [x, y, yaw], got "
                           f"{meta['origin']!r}")
    negate = meta["negate"]
    if negate not in (0, 1, True, False):
        raise DatasetError(f"{map_yaml}: negate must be 0 or 1, got {negate!r}")
    mode = str(meta.get("mode", "trinary"))
    if mode not in ("trinary", "scale", "raw"):
        raise DatasetError(f"{map_yaml}: mode must be trinary, scale or raw, got {mode!r}")
    image_path = Path(str(meta["image"]))
    if not image_path.is_absolute():
        image_path = map_yaml.parent / image_path
    if not image_path.exists():
        raise FileNotFoundError(f"{map_yaml}: map image not found: {image_path}")
    try:
        with Image.open(image_path) as img:
            check_map_cells(img.height, img.width, f"map image {image_path}", max_cells)
            img.load()
            if img.mode in ("RGB", "RGBA", "P", "LA"):
                img = img.convert("RGB")
                pix = np.asarray(img, dtype=np.float64).mean(axis=2)
            else:
                pix = np.asarray(img.convert("L") if img.mode not in ("L", "I", "I;16") else img,
                                 dtype=np.float64)
    except (UnidentifiedImageError, OSError, Image.DecompressionBombError, ValueError) as err:
        if isinstance(err, DatasetError):
            raise
        raise DatasetError(f"cannot read map image {image_path}: {err}") from None
    if pix.ndim != 2 or pix.size == 0:
        raise DatasetError(f"map image {image_path} must be a non-empty 2-D image, got {pix.shape}")
    state = np.zeros(pix.shape, dtype=np.int8)
    if mode == "raw":
        p = pix / 100.0
        valid = pix <= 100
        state[valid & (p < free_t)] = 1
        state[valid & (p > occ_t)] = 2
    else:
        p = pix / 255.0 if negate else (255.0 - pix) / 255.0
        state[p < free_t] = 1
        state[p > occ_t] = 2
    return GridMap(state, res, origin)


def write_ros_map(grid: GridMap, map_yaml, image_format: str = "pgm", negate: int = 0,
                  occupied_thresh: float = 0.65, free_thresh: float = 0.196) -> Path:
    """Write ``grid`` as a ROS map_server YAML + image (``pgm`` or ``png``) beside it."""
    map_yaml = Path(map_yaml)
    if image_format not in ("pgm", "png"):
        raise ValueError(f"image_format must be 'pgm' or 'png', got {image_format!r}")
    if not 0 <= free_thresh < occupied_thresh <= 1:
        raise ValueError("need 0 <= free_thresh < occupied_thresh <= 1")
    # pixel occupancy to write per state: free 0, occupied 1, unknown between the thresholds
    p_unknown = (255 - 205) / 255
    if not free_thresh + 0.01 < p_unknown < occupied_thresh - 0.01:
        p_unknown = (free_thresh + occupied_thresh) / 2
    p = np.array([p_unknown, 0.0, 1.0])[grid.state]
    pix = np.round(p * 255 if negate else 255 - p * 255).astype(np.uint8)
    image_name = map_yaml.with_suffix("." + image_format).name
    buf = io.BytesIO()
    Image.fromarray(pix, mode="L").save(buf, format="PPM" if image_format == "pgm" else "PNG")
    _atomic_write(map_yaml.parent / image_name, buf.getvalue())
    meta = {"image": image_name, "resolution": float(grid.resolution),
            "origin": [float(v) for v in grid.origin], "negate": int(negate),
            "occupied_thresh": float(occupied_thresh), "free_thresh": float(free_thresh),
            "mode": "trinary"}
    _atomic_write(map_yaml, yaml.safe_dump(meta, sort_keys=False).encode())
    return map_yaml


# --------------------------------------------------------------------------- places CSV
def read_places_csv(places_csv) -> dict[str, np.ndarray]:
    """Read a places CSV with header ``x,y,label`` (optional ``theta``)."""
    places_csv = Path(places_csv)
    if not places_csv.exists():
        raise FileNotFoundError(f"places CSV not found: {places_csv}")
    try:
        text = places_csv.read_text(encoding="utf-8-sig")  # a BOM (Excel) is fine
    except UnicodeDecodeError as err:
        raise DatasetError(f"{places_csv}: not a text CSV file (byte {err.start}: "
                           f"{err.object[err.start:err.start + 1]!r} is not UTF-8)") from None
    if "\x00" in text:
        raise DatasetError(f"{places_csv}: not a text CSV file (it contains NUL bytes)")
    with io.StringIO(text, newline="") as fh:
        reader = csv.DictReader(fh)
        fields = [f.strip() for f in (reader.fieldnames or [])]
        missing = [k for k in ("x", "y", "label") if k not in fields]
        if missing:
            raise DatasetError(f"{places_csv}: header must contain x, y, label (optional theta); "
                             f"missing {missing}, found {fields}")
        xs, ys, th, labels = [], [], [], []
        for line, row in enumerate(reader, start=2):
            row = {k.strip(): v for k, v in row.items() if k is not None}
            try:
                vals = (float(row["x"]), float(row["y"]),
                        float(row["theta"]) if row.get("theta") not in (None, "") else 0.0)
            except (TypeError, ValueError) as err:
                raise DatasetError(f"{places_csv}:{line}: x, y, theta must be numbers ({err})") from None
            if not all(math.isfinite(v) for v in vals):
                raise DatasetError(f"{places_csv}:{line}: x, y, theta must be finite, got "
                                   f"{row['x']}, {row['y']}, {row.get('theta')}")
            xs.append(vals[0])
            ys.append(vals[1])
            th.append(vals[2])
            labels.append((row.get("label") or "").strip())
    return {"x": np.asarray(xs, float), "y": np.asarray(ys, float), "theta": np.asarray(th, float),
            "label": np.asarray(labels, dtype=str)}


def write_places_csv(path, x, y, label, theta=None) -> Path:
    """Write places as CSV with header ``x,y,theta,label``."""
    path = Path(path)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["x", "y", "theta", "label"])
    theta = np.zeros(len(x)) if theta is None else theta
    for a, b, t, lab in zip(x, y, theta, label):
        w.writerow([f"{a:.4f}", f"{b:.4f}", f"{t:.4f}", str(lab)])
    _atomic_write(path, buf.getvalue().encode())
    return path


# --------------------------------------------------------------------------- rooms JSON
def write_rooms_json(path, rooms: list[dict], **extra) -> Path:
    """Write room outlines: ``{"rooms": [{"id", "category", "polygon": [[x, y], ...]}]}``."""
    path = Path(path)
    _atomic_write(path, json.dumps({**extra, "rooms": rooms}, indent=1).encode())
    return path


def read_rooms_json(path) -> list[dict]:
    """Read room outlines; each room needs ``category`` and ``polygon`` (>= 3 points, metres)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"rooms JSON not found: {path}")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise DatasetError(f"{path}: not valid JSON ({err})") from err
    rooms = data.get("rooms") if isinstance(data, dict) else data
    if not isinstance(rooms, list):
        raise DatasetError(f"{path}: expected {{'rooms': [...]}} or a list of rooms")  # noqa: TRY004
    out = []
    for i, r in enumerate(rooms):
        if not isinstance(r, dict) or "category" not in r or "polygon" not in r:
            raise DatasetError(f"{path}: rooms[{i}] needs 'category' and 'polygon'")
        poly = np.asarray(r["polygon"], dtype=float)
        if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
            raise DatasetError(f"{path}: rooms[{i}].polygon must be >= 3 [x, y] points, "
                             f"got shape {poly.shape}")
        out.append({"id": int(r.get("id", i)), "category": str(r["category"]), "polygon": poly})
    return out


def label_points(rooms: list[dict], x, y) -> tuple[np.ndarray, np.ndarray]:
    """Label points by the room polygon containing them (doorways first); '' / -1 if none."""
    from matplotlib.path import Path as MplPath

    x = np.atleast_1d(np.asarray(x, float))
    y = np.atleast_1d(np.asarray(y, float))
    pts = np.column_stack([x, y])
    label = np.full(len(x), "", dtype=object)
    room_id = np.full(len(x), -1, dtype=np.int64)
    ordered = sorted(rooms, key=lambda r: r["category"] != "doorway")
    for r in ordered:
        inside = MplPath(r["polygon"]).contains_points(pts) & (room_id < 0)
        label[inside] = r["category"]
        room_id[inside] = r["id"]
    return label.astype(str), room_id
