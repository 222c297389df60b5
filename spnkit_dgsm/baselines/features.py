"""Geometric features of a 360-degree range scan (Mozos, Stachniss & Burgard, ICRA 2005).

The features the SVM baselines of the DGSM paper were trained on. Beam ``i`` of a scan
points at ``-180 + i * 360 / n_beams`` degrees, its value is the range in metres,
capped at ``max_range``.

Set A works on the raw beam lengths; set B on the polygon whose vertices are the beam
end points (in beam order, so counter-clockwise). Definitions used here (each is
unit-tested on a circle, a square and a long rectangle):

Set A
    ``beam_mean``, ``beam_std``: mean and (population) standard deviation of the lengths.
    ``diff_mean``, ``diff_std``: mean and std of ``|l[i+1] - l[i]|`` (circular).
    ``diff_mean_clip<t>``, ``diff_std_clip<t>``: the same with lengths clipped at ``t`` m.
    ``gaps_<t>``: number of consecutive pairs with ``|l[i+1] - l[i]| > t`` m.
    ``rel_gaps_<t>``: number of consecutive pairs with ``min/max < t``.
    ``kurtosis``: excess kurtosis of the lengths (0 when all lengths are equal).
    ``min2_distance``, ``min2_angle``: distance between the end points of the two
    shortest beams and the angle between them (degrees, in [0, 180]).
    ``norm_mean``, ``norm_std``: mean and std of ``l / max(l)``.
    ``max_range_fraction``: share of beams at the maximum range.

Set B (``A`` area, ``P`` perimeter, ``mu_pq`` central area moments of the polygon)
    ``area``, ``perimeter``, ``area_per_perimeter``.
    ``compactness``: ``A**2 / (2 pi (mu20 + mu02))`` (1 for a disc, 3/pi for a square).
    ``eccentricity``: ``sqrt((mu20 - mu02)**2 + 4 mu11**2) / (mu20 + mu02)``.
    ``ellipse_major``, ``ellipse_minor``, ``ellipse_ratio``: semi-axes of the ellipse
    with the polygon's area-normalised second moments (radius for a disc).
    ``form_factor``: ``4 pi A / P**2``; ``circularity``: ``P**2 / A``;
    ``roundness``: ``4 A / (pi D**2)`` with ``D`` the largest vertex-to-vertex distance.
    ``centroid_dist_mean``, ``centroid_dist_std``: distance from the area centroid to the
    vertices.
    ``hu1`` ... ``hu7``: Hu's seven moment invariants of the polygon.
    ``fourier_<k>``: ``|Z_k| / |Z_1|`` of the DFT of the vertices as complex numbers
    (``k = -K..K`` without 0 and 1): invariant to translation, rotation (by whole
    beams), scale and starting beam.
"""

from __future__ import annotations

from math import comb

import numpy as np
from scipy.spatial import ConvexHull, QhullError

DEFAULT_CLIP_RANGES: tuple[float, ...] = (1.0, 2.0, 3.0, 5.0, 7.5)
DEFAULT_GAP_THRESHOLDS: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 3.0)
DEFAULT_REL_GAP_THRESHOLDS: tuple[float, ...] = (0.5, 0.75, 0.9)
DEFAULT_FOURIER_K: int = 8

__all__ = [
    "feature_names",
    "geometric_features",
    "polygon_from_scan",
    "polygon_moments",
    "scan_features",
]


def _fmt(t: float) -> str:
    return f"{t:g}".replace(".", "p")


def _fourier_orders(k_max: int) -> list[int]:
    return [k for k in range(-k_max, k_max + 1) if k not in (0, 1)]


def feature_names(
    clip_ranges: tuple[float, ...] = DEFAULT_CLIP_RANGES,
    gap_thresholds: tuple[float, ...] = DEFAULT_GAP_THRESHOLDS,
    rel_gap_thresholds: tuple[float, ...] = DEFAULT_REL_GAP_THRESHOLDS,
    fourier_k: int = DEFAULT_FOURIER_K,
) -> list[str]:
    """Names of the columns :func:`geometric_features` returns, in order."""
    names = ["beam_mean", "beam_std", "diff_mean", "diff_std"]
    for t in clip_ranges:
        names += [f"diff_mean_clip{_fmt(t)}", f"diff_std_clip{_fmt(t)}"]
    names += [f"gaps_{_fmt(t)}" for t in gap_thresholds]
    names += [f"rel_gaps_{_fmt(t)}" for t in rel_gap_thresholds]
    names += ["kurtosis", "min2_distance", "min2_angle", "norm_mean", "norm_std"]
    names += ["max_range_fraction"]
    names += [
        "area",
        "perimeter",
        "area_per_perimeter",
        "compactness",
        "eccentricity",
        "ellipse_major",
        "ellipse_minor",
        "ellipse_ratio",
        "form_factor",
        "circularity",
        "roundness",
        "centroid_dist_mean",
        "centroid_dist_std",
    ]
    names += [f"hu{i}" for i in range(1, 8)]
    names += [f"fourier_{k}" for k in _fourier_orders(fourier_k)]
    return names


def polygon_from_scan(scan: np.ndarray) -> np.ndarray:
    """Beam end points ``(..., n_beams, 2)`` (x east, y north) of scans, counter-clockwise."""
    scan = np.asarray(scan, dtype=np.float64)
    n = scan.shape[-1]
    angles = np.deg2rad(-180.0 + np.arange(n) * (360.0 / n))
    return np.stack([scan * np.cos(angles), scan * np.sin(angles)], axis=-1)


def polygon_moments(vertices: np.ndarray, max_order: int = 3) -> dict[tuple[int, int], np.ndarray]:
    """Raw area moments ``m_pq`` (``p + q <= max_order``) of simple polygons.

    ``vertices`` is ``(n, 2)`` or a batch ``(..., n, 2)``; exact closed form (Green's
    theorem, Steger 1996) for the polygon with the vertices in order. Counter-clockwise
    vertices give a positive area ``m_00``. Values are floats for one polygon, else arrays.
    """
    v = np.asarray(vertices, dtype=np.float64)
    x0, y0 = v[..., 0], v[..., 1]
    x1, y1 = np.roll(x0, -1, axis=-1), np.roll(y0, -1, axis=-1)
    cross = x0 * y1 - x1 * y0
    moments: dict[tuple[int, int], np.ndarray] = {}
    for order in range(max_order + 1):
        for p in range(order + 1):
            q = order - p
            total = np.zeros_like(cross)
            for k in range(p + 1):
                for j in range(q + 1):
                    coeff = comb(k + j, j) * comb(p + q - k - j, q - j)
                    total = total + coeff * x0**k * x1 ** (p - k) * y0**j * y1 ** (q - j)
            norm = (p + q + 2) * (p + q + 1) * comb(p + q, p)
            m = np.sum(cross * total, axis=-1) / norm
            moments[(p, q)] = float(m) if m.ndim == 0 else m
    return moments


def _hu_moments(eta: dict[tuple[int, int], np.ndarray]) -> list[np.ndarray]:
    n20, n02, n11 = eta[(2, 0)], eta[(0, 2)], eta[(1, 1)]
    n30, n03, n21, n12 = eta[(3, 0)], eta[(0, 3)], eta[(2, 1)], eta[(1, 2)]
    a, b = n30 + n12, n21 + n03
    h1 = n20 + n02
    h2 = (n20 - n02) ** 2 + 4 * n11**2
    h3 = (n30 - 3 * n12) ** 2 + (3 * n21 - n03) ** 2
    h4 = a**2 + b**2
    h5 = (n30 - 3 * n12) * a * (a**2 - 3 * b**2) + (3 * n21 - n03) * b * (3 * a**2 - b**2)
    h6 = (n20 - n02) * (a**2 - b**2) + 4 * n11 * a * b
    h7 = (3 * n21 - n03) * a * (a**2 - 3 * b**2) - (n30 - 3 * n12) * b * (3 * a**2 - b**2)
    return [h1, h2, h3, h4, h5, h6, h7]


def _fourier_descriptors(pts: np.ndarray, k_max: int) -> np.ndarray:
    """``(N, n, 2)`` boundaries -> ``(N, n_orders)`` descriptors (0 for degenerate shapes)."""
    orders = _fourier_orders(k_max)
    spectrum = np.abs(np.fft.fft(pts[..., 0] + 1j * pts[..., 1], axis=1))
    base = spectrum[:, 1:2]
    ok = base[:, 0] > 1e-12 * np.maximum(1.0, spectrum[:, 0])
    return np.where(ok[:, None], spectrum[:, orders] / np.where(base > 0, base, 1.0), 0.0)


def _diff_stats(lengths: np.ndarray) -> list[np.ndarray]:
    d = np.abs(np.roll(lengths, -1, axis=-1) - lengths)
    return [d.mean(axis=-1), d.std(axis=-1)]


def _max_vertex_distance(pts: np.ndarray) -> np.ndarray:
    """Largest distance between two vertices of each polygon (found on the convex hull)."""
    out = np.zeros(pts.shape[0])
    for row in range(pts.shape[0]):
        p = pts[row]
        try:
            p = p[ConvexHull(p).vertices]
        except QhullError:  # collinear or repeated points: use them all
            pass
        d2 = np.sum((p[:, None, :] - p[None, :, :]) ** 2, axis=-1)
        out[row] = np.sqrt(d2.max())
    return out


def _features_batch(
    lengths: np.ndarray,
    max_range: float,
    clip_ranges: tuple[float, ...],
    gap_thresholds: tuple[float, ...],
    rel_gap_thresholds: tuple[float, ...],
    fourier_k: int,
) -> np.ndarray:
    n = lengths.shape[1]
    cols: list[np.ndarray] = [lengths.mean(axis=1), lengths.std(axis=1)]
    cols += _diff_stats(lengths)
    for t in clip_ranges:
        cols += _diff_stats(np.minimum(lengths, t))
    nxt = np.roll(lengths, -1, axis=1)
    step = np.abs(nxt - lengths)
    cols += [np.sum(step > t, axis=1).astype(np.float64) for t in gap_thresholds]
    hi = np.maximum(lengths, nxt)
    ratio = np.where(hi > 0, np.minimum(lengths, nxt) / np.where(hi > 0, hi, 1.0), 1.0)
    cols += [np.sum(ratio < t, axis=1).astype(np.float64) for t in rel_gap_thresholds]
    mean = lengths.mean(axis=1, keepdims=True)
    std = lengths.std(axis=1)
    tol = 1e-9 * np.maximum(1.0, lengths.max(axis=1))
    safe_std = np.where(std > tol, std, 1.0)
    kurt = np.mean((lengths - mean) ** 4, axis=1) / safe_std**4 - 3.0
    cols.append(np.where(std > tol, kurt, 0.0))
    pts = polygon_from_scan(lengths)
    order = np.argsort(lengths, axis=1, kind="stable")[:, :2]
    rows = np.arange(lengths.shape[0])
    p_i, p_j = pts[rows, order[:, 0]], pts[rows, order[:, 1]]
    cols.append(np.hypot(*(p_i - p_j).T))
    ang = np.abs(order[:, 0] - order[:, 1]) * 360.0 / n
    cols.append(np.minimum(ang, 360.0 - ang))
    top = lengths.max(axis=1, keepdims=True)
    normed = np.where(top > 0, lengths / np.where(top > 0, top, 1.0), 0.0)
    cols += [normed.mean(axis=1), normed.std(axis=1)]
    cols.append(np.mean(lengths >= max_range - 1e-6, axis=1))

    # Set B: the polygon. Degenerate polygons (no area) get zeros.
    raw = polygon_moments(pts, max_order=1)
    area = raw[(0, 0)]
    seg = np.diff(np.concatenate([pts, pts[:, :1]], axis=1), axis=1)
    perimeter = np.hypot(seg[..., 0], seg[..., 1]).sum(axis=1)
    ok = (area > 1e-12) & (perimeter > 0)
    a = np.where(ok, area, 1.0)
    per = np.where(ok, perimeter, 1.0)
    centroid = np.stack([raw[(1, 0)] / a, raw[(0, 1)] / a], axis=1)
    centred = pts - centroid[:, None, :]
    mu = polygon_moments(centred, max_order=3)
    mu20, mu02, mu11 = mu[(2, 0)], mu[(0, 2)], mu[(1, 1)]
    spread = np.where(ok, mu20 + mu02, 1.0)
    delta = np.sqrt((mu20 - mu02) ** 2 + 4 * mu11**2)
    major = 2.0 * np.sqrt(np.maximum((spread + delta) / (2 * a), 0.0))
    minor = 2.0 * np.sqrt(np.maximum((spread - delta) / (2 * a), 0.0))
    diameter = _max_vertex_distance(pts)
    dist = np.hypot(centred[..., 0], centred[..., 1])
    eta = {pq: v / a ** (1 + sum(pq) / 2) for pq, v in mu.items() if sum(pq) >= 2}
    set_b = [
        area,
        perimeter,
        area / per,
        a**2 / (2 * np.pi * spread),
        delta / spread,
        major,
        minor,
        np.where(minor > 0, major / np.where(minor > 0, minor, 1.0), 0.0),
        4 * np.pi * area / per**2,
        perimeter**2 / a,
        4 * area / (np.pi * np.where(diameter > 0, diameter, 1.0) ** 2),
        dist.mean(axis=1),
        dist.std(axis=1),
    ]
    set_b += _hu_moments(eta)
    block_b = np.column_stack(set_b + [_fourier_descriptors(pts, fourier_k)])
    block_b[~ok] = 0.0
    return np.column_stack(cols + [block_b])


def scan_features(
    scan: np.ndarray,
    max_range: float = 10.0,
    clip_ranges: tuple[float, ...] = DEFAULT_CLIP_RANGES,
    gap_thresholds: tuple[float, ...] = DEFAULT_GAP_THRESHOLDS,
    rel_gap_thresholds: tuple[float, ...] = DEFAULT_REL_GAP_THRESHOLDS,
    fourier_k: int = DEFAULT_FOURIER_K,
) -> np.ndarray:
    """Feature vector of one scan ``(n_beams,)``; columns as :func:`feature_names`."""
    return geometric_features(
        np.asarray(scan)[None, :],
        max_range,
        clip_ranges,
        gap_thresholds,
        rel_gap_thresholds,
        fourier_k,
    )[0]


def geometric_features(
    scans: np.ndarray,
    max_range: float = 10.0,
    clip_ranges: tuple[float, ...] = DEFAULT_CLIP_RANGES,
    gap_thresholds: tuple[float, ...] = DEFAULT_GAP_THRESHOLDS,
    rel_gap_thresholds: tuple[float, ...] = DEFAULT_REL_GAP_THRESHOLDS,
    fourier_k: int = DEFAULT_FOURIER_K,
) -> np.ndarray:
    """Features of a batch of scans ``(N, n_beams)`` -> ``(N, len(feature_names()))``.

    Raises ``ValueError`` for a wrong shape, non-finite or negative ranges.
    """
    arr = np.asarray(scans, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] < 8:
        raise ValueError(f"scans must have shape (N, n_beams>=8); got {np.shape(scans)}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError("scans must be finite and non-negative (cap missing returns at max_range)")
    if max_range <= 0:
        raise ValueError(f"max_range must be positive; got {max_range}")
    lengths = np.minimum(arr, max_range)
    return _features_batch(
        lengths,
        float(max_range),
        tuple(clip_ranges),
        tuple(gap_thresholds),
        tuple(rel_gap_thresholds),
        int(fourier_k),
    )
