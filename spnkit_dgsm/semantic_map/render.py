"""The semantic map picture (``semantic_map.png``) and the bare map image for the viewer."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..data.grid import GridMap
from .core import SemanticMap

__all__ = ["class_color", "crop_box", "image_frame", "map_rgb", "write_png"]

#: unknown, empty, occupied (as the data figures draw them, unknown a little lighter)
STATE_RGB = np.array([[200, 200, 200], [255, 255, 255], [30, 30, 30]], dtype=np.uint8)
NOVEL_COLOR = "#000000"


def class_color(label: str) -> str:
    """The class colours of the data figures (:data:`spnkit_dgsm.data.plots.CLASS_COLORS`)."""
    from ..data.plots import CLASS_COLORS

    return CLASS_COLORS.get(label, "#17becf")


def image_frame(grid: GridMap, x, y) -> tuple[np.ndarray, np.ndarray]:
    """World points in the map image's frame (axes along its rows and columns, metres).

    The same as the map frame when the map's yaw is 0 (the usual case).
    """
    ox, oy, yaw = grid.origin
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = np.asarray(x, float) - ox, np.asarray(y, float) - oy
    return ox + c * dx + s * dy, oy - s * dx + c * dy


def crop_box(grid: GridMap, u, v, margin: float = 1.0) -> tuple[int, int, int, int]:
    """Pixel box (row0, row1, col0, col1) around the mapped cells and the places."""
    h, w = grid.shape
    rows, cols = np.nonzero(grid.state != 0)
    res, (ox, oy, _) = grid.resolution, grid.origin
    pc = np.floor((np.asarray(u) - ox) / res).astype(int)
    pr = h - 1 - np.floor((np.asarray(v) - oy) / res).astype(int)
    rows, cols = np.concatenate([rows, pr]), np.concatenate([cols, pc])
    m = round(margin / res)
    return (max(int(rows.min()) - m, 0), min(int(rows.max()) + m + 1, h),
            max(int(cols.min()) - m, 0), min(int(cols.max()) + m + 1, w))


def _extent(grid: GridMap, box) -> tuple[float, float, float, float]:
    r0, r1, c0, c1 = box
    res, (ox, oy, _) = grid.resolution, grid.origin
    h = grid.shape[0]
    return ox + c0 * res, ox + c1 * res, oy + (h - r1) * res, oy + (h - r0) * res


def map_rgb(grid: GridMap, box) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The cropped occupancy map as an RGB image and its extent (u0, u1, v0, v1) in metres."""
    r0, r1, c0, c1 = box
    return STATE_RGB[np.clip(grid.state[r0:r1, c0:c1], 0, 2)], _extent(grid, box)


def _scale_length(width_m: float) -> float:
    for v in (20.0, 10.0, 5.0, 2.0, 1.0, 0.5):
        if v <= width_m / 5:
            return v
    return 0.2


def _rgba(smap: SemanticMap) -> np.ndarray:
    from matplotlib.colors import to_rgba

    rgba = np.array([to_rgba(class_color(c)) for c in smap.predicted])
    rgba[:, 3] = np.clip(smap.confidence, 0.15, 1.0)
    return rgba


def _title(smap: SemanticMap) -> str:
    ev = smap.evaluation()
    head = smap.input.name
    if "rate" in ev:
        head += f": classification rate {100 * ev['rate']:.1f}% per pose"
        if "smoothed_rate" in ev:
            head += f", {100 * ev['smoothed_rate']:.1f}% smoothed over {smap.options.smooth}"
        head += f" ({ev['n_known']} labelled places)"
    return head


def write_png(smap: SemanticMap, path, dpi: int = 110) -> Path:
    """Draw the semantic map: occupancy map, places by class (opacity = confidence), novel
    places crossed, the path, a legend, a scale bar and the floor's name."""
    import matplotlib
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    inp = smap.input
    u, v = image_frame(inp.grid, inp.x, inp.y)
    box = crop_box(inp.grid, u, v)
    rgb, ext = map_rgb(inp.grid, box)
    w_m, h_m = ext[1] - ext[0], ext[3] - ext[2]
    fig_w = float(np.clip(w_m / 2.2, 6.0, 16.0))
    fig, ax = plt.subplots(figsize=(fig_w + 2.6, float(np.clip(fig_w * h_m / w_m, 3.0, 12.0)) + 0.9))
    ax.imshow(rgb, extent=ext, interpolation="nearest", origin="upper")
    if inp.path is not None and len(inp.path):
        pu, pv = image_frame(inp.grid, inp.path[:, 0], inp.path[:, 1])
        ax.plot(pu, pv, "-", color="#777777", lw=0.5, alpha=0.7, zorder=2)
    # a marker about 0.22 m across (the place spacing of the simulator), in points squared
    size = float(np.clip((0.22 * fig_w * 72.0 / w_m) ** 2, 4.0, 120.0))
    ax.scatter(u, v, s=size, c=_rgba(smap), edgecolors="none", zorder=3)
    nov = smap.novel
    if nov.any():
        ax.scatter(u[nov], v[nov], s=size * 0.9, marker="x", color=NOVEL_COLOR, lw=0.7, zorder=4)
    handles = [Patch(color=class_color(c), label=c.replace("_", " ")) for c in smap.classes]
    handles.append(Line2D([], [], marker="x", ls="", color=NOVEL_COLOR,
                          label=f"novel: log P(x) < {smap.threshold:.0f}\n"
                                f"({100 * smap.options.novelty_quantile:g}% quantile of training)"))
    if inp.path is not None:
        handles.append(Line2D([], [], color="#777777", lw=0.8, label="robot path"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              title="most probable class\n(opacity: its probability)", title_fontsize=8,
              frameon=False)
    bar = _scale_length(w_m)
    ax.add_artist(AnchoredSizeBar(ax.transData, bar, f"{bar:g} m", "lower right", pad=0.4,
                                  sep=3, frameon=True, size_vertical=bar / 25))
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (map frame)", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(_title(smap), fontsize=10)
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
