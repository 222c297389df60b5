"""Matplotlib figures: floor maps with rooms, polar grids (polar and unrolled), Cartesian grids."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Polygon

from .grid import ANGLE_EDGES, CART_EXTENT, RING_EDGES, GridMap

__all__ = [
    "CLASS_COLORS",
    "plot_cartesian",
    "plot_floor",
    "plot_polar",
    "plot_polar_unrolled",
    "plot_sample",
    "save_figure",
]

#: unknown (grey), empty (white), occupied (black)
STATE_CMAP = ListedColormap(["#a0a0a0", "#ffffff", "#000000"])
CLASS_COLORS = {
    "corridor": "#1f77b4",
    "doorway": "#ff7f0e",
    "small_office": "#2ca02c",
    "large_office": "#d62728",
    "kitchen": "#9467bd",
    "meeting_room": "#8c564b",
    "large_meeting_room": "#e377c2",
    "elevator": "#7f7f7f",
    "living_room": "#bcbd22",
}


def _color(label: str) -> str:
    return CLASS_COLORS.get(label, "#17becf")


def plot_floor(grid: GridMap, rooms=(), trajectory=None, places=None, labels=None, ax=None,
               title: str | None = None):
    """Draw a map with room polygons coloured by class, the trajectory and the places.

    ``rooms``: iterable of ``(category, polygon)`` with polygons in metres;
    ``trajectory``: (T, >=2) array; ``places``: (N, 2) positions, coloured by ``labels``.
    """
    if ax is None:
        h, w = grid.shape
        _fig, ax = plt.subplots(figsize=(min(18, 2 + w * grid.resolution / 3.5),
                                        min(10, 1.5 + h * grid.resolution / 3.5)))
    x0, x1, y0, y1 = grid.bounds()
    ax.imshow(grid.state, cmap=STATE_CMAP, vmin=0, vmax=2, extent=(x0, x1, y0, y1),
              interpolation="nearest", origin="upper")
    seen = set()
    for category, poly in rooms:
        lab = category if category not in seen else None
        seen.add(category)
        ax.add_patch(Polygon(np.asarray(poly), closed=True, facecolor=_color(category), alpha=0.25,
                             edgecolor=_color(category), lw=1.0, label=lab))
    if trajectory is not None and len(trajectory):
        t = np.asarray(trajectory)
        ax.plot(t[:, 0], t[:, 1], "-", color="#444444", lw=0.6, alpha=0.8, label="trajectory")
    if places is not None and len(places):
        p = np.asarray(places)
        labels = np.asarray(labels) if labels is not None else np.full(len(p), "")
        for lab in np.unique(labels):
            sel = labels == lab
            ax.scatter(p[sel, 0], p[sel, 1], s=5, color=_color(str(lab)), zorder=3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title)
    if rooms:
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    return ax


def plot_polar(polar: np.ndarray, ax=None, title: str | None = None):
    """Draw a (21, 56) polar grid as a polar image (north up, east right)."""
    if ax is None:
        _, ax = plt.subplots(subplot_kw={"projection": "polar"}, figsize=(4, 4))
    theta = np.deg2rad(ANGLE_EDGES)
    ax.pcolormesh(theta, RING_EDGES, np.asarray(polar), cmap=STATE_CMAP, vmin=0, vmax=2,
                  shading="flat")
    ax.set_ylim(0, RING_EDGES[-1])
    ax.set_yticklabels([])
    ax.set_xticklabels([])
    ax.grid(False)
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_polar_unrolled(polar: np.ndarray, ax=None, title: str | None = None):
    """Draw the (21, 56) polar grid as an array: rings up, angle bins along x."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 2.6))
    ax.imshow(np.asarray(polar), cmap=STATE_CMAP, vmin=0, vmax=2, origin="lower",
              aspect="auto", interpolation="nearest",
              extent=(ANGLE_EDGES[0], ANGLE_EDGES[-1], -0.5, polar.shape[0] - 0.5))
    ax.set_xlabel("direction [deg]")
    ax.set_ylabel("ring")
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_cartesian(cart: np.ndarray, ax=None, title: str | None = None):
    """Draw a 36 x 36 Cartesian local grid (row 0 north)."""
    if ax is None:
        _, ax = plt.subplots(figsize=(3.5, 3.5))
    e = CART_EXTENT / 2
    ax.imshow(np.asarray(cart), cmap=STATE_CMAP, vmin=0, vmax=2, extent=(-e, e, -e, e),
              interpolation="nearest", origin="upper")
    ax.plot([0], [0], "r^", ms=4)
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_sample(dataset, index: int, title: str | None = None):
    """One place: polar image, unrolled polar array, Cartesian grid and virtual scan."""
    fig = plt.figure(figsize=(13, 3.6))
    label = str(dataset.label[index])
    head = title or (f"#{index} {label} (floor {int(dataset.floor[index])}, "
                     f"x={dataset.x[index]:.1f}, y={dataset.y[index]:.1f})")
    fig.suptitle(head, fontsize=10)
    ax1 = fig.add_subplot(1, 4, 1, projection="polar")
    plot_polar(dataset.polar[index], ax=ax1, title="polar grid")
    ax2 = fig.add_subplot(1, 4, 2)
    plot_polar_unrolled(dataset.polar[index], ax=ax2, title="unrolled 21 x 56")
    ax3 = fig.add_subplot(1, 4, 3)
    plot_cartesian(dataset.cartesian[index], ax=ax3, title="Cartesian 36 x 36")
    ax4 = fig.add_subplot(1, 4, 4, projection="polar")
    scan = np.asarray(dataset.scan[index])
    ang = -np.pi + np.arange(scan.shape[0]) * 2 * np.pi / scan.shape[0]
    ax4.plot(np.append(ang, ang[0]), np.append(scan, scan[0]), lw=0.8)
    ax4.set_title("virtual 360 scan", fontsize=9)
    ax4.set_yticklabels([])
    fig.subplots_adjust(left=0.03, right=0.98, bottom=0.15, top=0.82, wspace=0.3)
    return fig


def save_figure(fig, path) -> Path:
    """Save and close a figure (PNG), creating the directory."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
