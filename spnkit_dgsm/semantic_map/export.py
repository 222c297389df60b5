"""``places.csv``, ``places.geojson`` and ``summary.json`` of a semantic map (map frame, metres)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from .core import SemanticMap

__all__ = ["place_rows", "write_csv", "write_geojson", "write_summary"]


def _text(path: Path, text: str) -> Path:
    from spnkit.io import atomic_open

    with atomic_open(path, "w") as fh:
        fh.write(text)
    return path


def place_rows(smap: SemanticMap) -> tuple[list[str], list[list[Any]]]:
    """Column names and one row per place: position, prediction, posteriors, log P(x),
    novelty, the smoothed prediction (with smoothing) and the true label (if any)."""
    inp = smap.input
    per_pose = np.asarray(smap.classes)[np.argmax(smap.proba, axis=1)]
    cols = ["index", "x", "y", "theta", "predicted", "confidence"]
    cols += [f"p_{c}" for c in smap.classes] + ["log_px", "novel"]
    smoothed = smap.smoothed is not None
    if smoothed:
        cols += ["smoothed_predicted", "smoothed_confidence"]
    if inp.has_labels:
        cols += ["true_label"]
    rows = []
    for i in range(len(inp.x)):
        row = [i, round(float(inp.x[i]), 4), round(float(inp.y[i]), 4),
               round(float(inp.theta[i]), 4), str(per_pose[i]),
               round(float(smap.proba[i].max()), 6)]
        row += [round(float(p), 6) for p in smap.proba[i]]
        row += [round(float(smap.log_px[i]), 4), bool(smap.novel[i])]
        if smoothed:
            row += [str(smap.predicted[i]), round(float(smap.confidence[i]), 6)]
        if inp.has_labels:
            row += [str(inp.label[i])]
        rows.append(row)
    return cols, rows


def write_csv(smap: SemanticMap, path) -> Path:
    cols, rows = place_rows(smap)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    w.writerows(rows)
    return _text(Path(path), buf.getvalue())


def write_geojson(smap: SemanticMap, path) -> Path:
    """A FeatureCollection of points; coordinates are map-frame metres (not WGS 84)."""
    cols, rows = place_rows(smap)
    features = []
    for row in rows:
        props = dict(zip(cols, row))
        features.append({"type": "Feature", "id": props["index"],
                         "geometry": {"type": "Point", "coordinates": [props["x"], props["y"]]},
                         "properties": props})
    doc = {"type": "FeatureCollection", "name": smap.input.name,
           "frame": "map", "units": "m", "classes": smap.classes,
           "novelty_threshold": smap.threshold, "features": features}
    return _text(Path(path), json.dumps(doc, indent=None, separators=(",", ":")))


def summary(smap: SemanticMap) -> dict[str, Any]:
    """What the map holds and, with true labels, how right it is."""
    o = smap.options
    pred = smap.predicted
    return {
        "name": smap.input.name, "kind": smap.input.kind, "source": smap.input.source,
        "n_places": len(pred), "classes": smap.classes,
        "predicted_counts": {c: int((pred == c).sum()) for c in smap.classes},
        "novelty_threshold": smap.threshold, "novelty_quantile": o.novelty_quantile,
        "n_novel": int(smap.novel.sum()), "smooth": int(o.smooth),
        "completions": {"places": len(smap.completion_index), "views": int(o.views),
                        "cap": o.completions},
        "evaluation": smap.evaluation(),
    }


def write_summary(smap: SemanticMap, path) -> Path:
    from ..report import to_jsonable

    return _text(Path(path), json.dumps(to_jsonable(summary(smap)), indent=1))
