"""Semantic maps: every place of a floor labelled by a trained DGSM, as a picture, tables
and an interactive viewer.

>>> smap = build_semantic_map(model, from_simulation(seed=2))     # doctest: +SKIP
>>> write_semantic_map(smap, "m/")                                 # doctest: +SKIP

writes ``semantic_map.png``, ``places.csv``, ``places.geojson``, ``summary.json`` and
``index.html`` (see :mod:`.viewer`). ``spnkit-dgsm map`` is the command line.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .core import MapOptions, SemanticMap, build_semantic_map, smooth_posterior, view_columns
from .inputs import (
    MapInput,
    from_log_file,
    from_map_places,
    from_map_trajectory,
    from_simulation,
    read_poses_csv,
)

__all__ = [
    "OUTPUT_FILES",
    "MapInput",
    "MapOptions",
    "SemanticMap",
    "build_semantic_map",
    "check_writable",
    "from_log_file",
    "from_map_places",
    "from_map_trajectory",
    "from_simulation",
    "read_poses_csv",
    "smooth_posterior",
    "view_columns",
    "write_semantic_map",
]

OUTPUT_FILES = ("semantic_map.png", "places.csv", "places.geojson", "summary.json", "index.html")


def check_writable(out_dir) -> Path:
    """Create ``out_dir`` if needed and make sure files can be written there (before long work)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: expected a directory, got an existing file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ValueError(f"--out {out}: cannot write there ({err.strerror or err})") from err
    return out


def write_semantic_map(smap: SemanticMap, out_dir) -> dict[str, Path]:
    """Write the picture, the tables and the viewer of ``smap`` into ``out_dir``."""
    from .export import write_csv, write_geojson, write_summary
    from .render import write_png
    from .viewer import write_html

    out = check_writable(out_dir)
    return {
        "png": write_png(smap, out / "semantic_map.png"),
        "csv": write_csv(smap, out / "places.csv"),
        "geojson": write_geojson(smap, out / "places.geojson"),
        "summary": write_summary(smap, out / "summary.json"),
        "html": write_html(smap, out / "index.html"),
    }
