"""Semantic maps of each fold's test floor for the ``reproduce`` report.

Used from :func:`spnkit_dgsm.reproduce.reproduce`::

    maps = ReportMaps(out_dir, dataset)
    summary = run_protocol(dataset, opts, on_fold=maps.on_fold)  # fold model -> maps/<floor>/
    maps.name_folds(summary)                                      # real floor names in the tables
    path = write_report(summary, out_dir, context)
    maps.link()                                                   # report.html/.md link the maps

The map under the places is the floor's ROS map (``--data``), the simulator's robot
map (re-simulated from the data set's recorded seed and options, checked against the
stored places), or else a mosaic of the places' own Cartesian local grids.
"""

from __future__ import annotations

import html
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..data.grid import CART_CELLS, CART_EXTENT, GridMap
from .core import MapOptions, build_semantic_map
from .inputs import MapInput

__all__ = ["ReportMaps", "mosaic_map"]


def mosaic_map(x, y, cartesian) -> GridMap:
    """An occupancy map stitched from local Cartesian grids (36 x 36, row 0 north) at (x, y):
    occupied where at least a third of the places seeing a cell saw it occupied."""
    res = CART_EXTENT / CART_CELLS
    half = CART_EXTENT / 2
    x0, y0 = float(np.min(x)) - half - res, float(np.min(y)) - half - res
    w = int(np.ceil((float(np.max(x)) + half + res - x0) / res)) + 1
    h = int(np.ceil((float(np.max(y)) + half + res - y0) / res)) + 1
    occ = np.zeros((h, w))
    seen = np.zeros((h, w))
    for px, py, cart in zip(x, y, cartesian):
        c0 = round((px - half - x0) / res)
        r0 = h - round((py + half - y0) / res)
        r0, c0 = min(max(r0, 0), h - CART_CELLS), min(max(c0, 0), w - CART_CELLS)
        win = np.asarray(cart)
        seen[r0:r0 + CART_CELLS, c0:c0 + CART_CELLS] += win > 0
        occ[r0:r0 + CART_CELLS, c0:c0 + CART_CELLS] += win == 2
    state = np.where(seen == 0, 0, np.where(occ * 3 >= seen, 2, 1)).astype(np.int8)
    return GridMap(state, res, (x0, y0, 0.0))


class ReportMaps:
    """Collects one semantic map per fold (the fold's model on its test floor)."""

    def __init__(self, out_dir, dataset, completions: int = 40, enabled: bool = True) -> None:
        self.out = Path(out_dir)
        self.dataset = dataset
        self.completions = completions
        self.enabled = enabled
        self.maps: list[dict[str, Any]] = []
        self._building = None

    # ------------------------------------------------------------------ floors
    def floor_name(self, floor: int) -> str:
        from ..data.sources import floor_name

        return floor_name(self.dataset, floor)

    def _simulated_floor(self, floor: int, sel: np.ndarray):
        meta = self.dataset.metadata
        if meta.get("source") != "simulated":
            return None
        if self._building is None:
            from ..data.simulate import DEFAULT_OPTIONS, simulate_building

            params = {k: v for k, v in meta.get("parameters", {}).items() if k in DEFAULT_OPTIONS}
            try:
                self._building = simulate_building(int(meta["floors"]), int(meta["seed"]),
                                                   **params)
            except (KeyError, TypeError, ValueError) as err:
                warnings.warn(f"cannot re-simulate the building for the report maps ({err}); "
                              "drawing mosaics of the local grids instead", stacklevel=2)
                self._building = False
        if not self._building or floor >= len(self._building.floors):
            return None
        f = self._building.floors[floor]
        same = len(f.places["x"]) == int(sel.sum()) and np.allclose(
            f.places["x"], self.dataset.x[sel]) and np.allclose(f.places["y"], self.dataset.y[sel])
        return f if same else None

    def floor_input(self, floor: int) -> MapInput:
        """Every place of ``floor`` (known and novel classes) over the best map there is."""
        ds = self.dataset
        sel = ds.floor == floor
        name = self.floor_name(floor)
        args = (ds.x[sel], ds.y[sel], ds.theta[sel], ds.polar[sel], ds.label[sel])
        yaml_path = ds.metadata.get("floor_maps", {}).get(str(int(floor)))
        if yaml_path and Path(yaml_path).exists():
            from ..data.rosmap import read_ros_map

            return MapInput(name, read_ros_map(yaml_path), *args, kind="places",
                            source={"map": yaml_path})
        sim = self._simulated_floor(floor, sel)
        if sim is not None:
            return MapInput(name, sim.robot_map, *args, kind="trajectory",
                            path=np.asarray(sim.trajectory)[:, :2], source={"simulated": True})
        return MapInput(name, mosaic_map(ds.x[sel], ds.y[sel], ds.cartesian[sel]), *args,
                        kind="places", source={"map": "mosaic of the places' local grids"})

    # ------------------------------------------------------------------ hooks
    def on_fold(self, k: int, res: dict) -> None:
        """``run_protocol(on_fold=...)``: write the fold's test floor map with its model."""
        if not self.enabled:
            return
        import time

        from . import write_semantic_map
        from .cli import _slug

        t0 = time.perf_counter()
        floor = int(res["floor"])
        inp = self.floor_input(floor)
        smap = build_semantic_map(res["model"], inp,
                                  MapOptions(completions=self.completions, progress=False))
        sub = f"maps/{_slug(inp.name)}"
        write_semantic_map(smap, self.out / sub)
        self.maps.append({"fold": k + 1, "floor": floor, "name": inp.name, "dir": sub,
                          "n": len(inp.x), "evaluation": smap.evaluation(),
                          "seconds": time.perf_counter() - t0})

    def name_folds(self, summary: dict) -> None:
        """Give every fold of ``summary`` its floor's name (``floor_name``)."""
        for f in summary.get("folds", []):
            f["floor_name"] = self.floor_name(int(f["floor"]))

    @property
    def seconds(self) -> float:
        return float(sum(m["seconds"] for m in self.maps))

    def _lines(self) -> list[tuple[str, str, str]]:
        out = []
        for m in self.maps:
            ev = m["evaluation"]
            rate = f"classification rate {100 * ev['rate']:.1f}%" if "rate" in ev else "no labels"
            out.append((m["dir"], m["name"], f"fold {m['fold']}: {m['n']} places, {rate}"))
        return out

    def link(self) -> None:
        """Add a 'Semantic maps of the test floors' section to report.html and report.md."""
        if not self.maps:
            return
        from .export import _text

        lines = self._lines()
        page = self.out / "report.html"
        if page.exists():
            items = "".join(
                f"<li><a href='{html.escape(d)}/index.html'>{html.escape(n)}</a> "
                f"({html.escape(t)}; <a href='{html.escape(d)}/semantic_map.png'>PNG</a>)</li>"
                for d, n, t in lines)
            block = (f"<h2 id='semantic-maps'>Semantic maps of the test floors</h2>"
                     f"<p>Each fold's model labels every place of its test floor; open a map to "
                     f"inspect a place (drawn in {self.seconds:.0f} s in all).</p>"
                     f"<ul class='semantic-maps'>{items}</ul>\n")
            text = page.read_text(encoding="utf-8")
            at = text.find("<h2>Figures</h2>")
            at = at if at >= 0 else (text.rfind("</body>") if "</body>" in text else len(text))
            _text(page, text[:at] + block + text[at:])
        md = self.out / "report.md"
        if md.exists():
            extra = ["", "## Semantic maps of the test floors", "",
                     f"Each fold's model on its test floor (drawn in {self.seconds:.0f} s in all):",
                     ""]
            extra += [f"- [{n}]({d}/index.html) ({t}; [PNG]({d}/semantic_map.png))"
                      for d, n, t in lines]
            _text(md, md.read_text(encoding="utf-8").rstrip("\n") + "\n" + "\n".join(extra) + "\n")
