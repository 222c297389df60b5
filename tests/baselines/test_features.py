"""Geometric scan features against values computed by hand for known shapes."""

from __future__ import annotations

import numpy as np
import pytest

from spnkit_dgsm.baselines.features import (
    feature_names,
    geometric_features,
    polygon_moments,
    scan_features,
)

N = 360
ANGLES = np.deg2rad(-180.0 + np.arange(N))


def rectangle_scan(width: float, height: float) -> np.ndarray:
    """Exact ranges from the centre of a width (x) x height (y) rectangle."""
    c, s = np.abs(np.cos(ANGLES)), np.abs(np.sin(ANGLES))
    with np.errstate(divide="ignore"):
        tx = np.where(c > 1e-12, width / 2 / c, np.inf)
        ty = np.where(s > 1e-12, height / 2 / s, np.inf)
    return np.minimum(tx, ty)


def features(scan: np.ndarray, **kw) -> dict[str, float]:
    return dict(zip(feature_names(), scan_features(scan, **kw)))


R = 2.0
CIRCLE = np.full(N, R)
A = 4.0
SQUARE = rectangle_scan(A, A)
W, H = 8.0, 2.0
RECT = rectangle_scan(W, H)
# a regular 360-gon inscribed in the circle: area and perimeter in closed form
POLY_AREA = 0.5 * N * R**2 * np.sin(2 * np.pi / N)
POLY_PERIM = 2 * N * R * np.sin(np.pi / N)


def test_names_match_columns():
    names = feature_names()
    assert len(names) == len(set(names))
    assert geometric_features(np.stack([CIRCLE, SQUARE])).shape == (2, len(names))


def test_circle_values():
    f = features(CIRCLE)
    assert f["beam_mean"] == pytest.approx(R)
    assert f["beam_std"] == pytest.approx(0, abs=1e-12)
    assert f["diff_mean"] == pytest.approx(0, abs=1e-12)
    assert f["gaps_0p25"] == 0 and f["rel_gaps_0p9"] == 0
    assert f["kurtosis"] == 0
    assert f["norm_mean"] == pytest.approx(1) and f["norm_std"] == pytest.approx(0, abs=1e-12)
    assert f["area"] == pytest.approx(POLY_AREA, rel=1e-12)
    assert f["perimeter"] == pytest.approx(POLY_PERIM, rel=1e-12)
    assert f["area"] == pytest.approx(np.pi * R**2, rel=1e-4)
    assert f["area_per_perimeter"] == pytest.approx(R / 2, rel=1e-4)
    assert f["compactness"] == pytest.approx(1, rel=1e-4)
    assert f["form_factor"] == pytest.approx(1, rel=1e-4)
    assert f["circularity"] == pytest.approx(4 * np.pi, rel=1e-4)
    assert f["roundness"] == pytest.approx(1, rel=1e-4)
    assert f["eccentricity"] == pytest.approx(0, abs=1e-9)
    assert f["ellipse_major"] == pytest.approx(R, rel=1e-4)
    assert f["ellipse_minor"] == pytest.approx(R, rel=1e-4)
    assert f["centroid_dist_mean"] == pytest.approx(R, rel=1e-9)
    assert f["centroid_dist_std"] == pytest.approx(0, abs=1e-9)
    assert f["hu1"] == pytest.approx(1 / (2 * np.pi), rel=1e-4)
    for k in range(2, 8):
        assert f[f"hu{k}"] == pytest.approx(0, abs=1e-9)
    fourier = [v for k, v in f.items() if k.startswith("fourier_")]
    assert np.allclose(fourier, 0, atol=1e-9)


def test_square_values():
    f = features(SQUARE)
    assert f["area"] == pytest.approx(A**2, rel=1e-9)
    assert f["perimeter"] == pytest.approx(4 * A, rel=1e-9)
    assert f["area_per_perimeter"] == pytest.approx(A / 4, rel=1e-9)
    assert f["compactness"] == pytest.approx(3 / np.pi, rel=1e-9)
    assert f["form_factor"] == pytest.approx(np.pi / 4, rel=1e-9)
    assert f["circularity"] == pytest.approx(16, rel=1e-9)
    assert f["roundness"] == pytest.approx(2 / np.pi, rel=1e-9)
    assert f["eccentricity"] == pytest.approx(0, abs=1e-9)
    # equivalent ellipse: mu20 / A = a^2 / 12 = semi-axis^2 / 4
    assert f["ellipse_major"] == pytest.approx(A / np.sqrt(3), rel=1e-9)
    assert f["hu1"] == pytest.approx(1 / 6, rel=1e-9)
    for k in range(2, 8):
        assert f[f"hu{k}"] == pytest.approx(0, abs=1e-9)
    # mean range from the centre: (a/2) * mean of sec over [-45, 45] deg = a/2 * 4/pi * asinh(1)
    assert f["beam_mean"] == pytest.approx(A / 2 * 4 / np.pi * np.arcsinh(1.0), rel=1e-4)
    assert f["centroid_dist_mean"] == pytest.approx(f["beam_mean"], rel=1e-9)
    # the two shortest beams hit the middles of two walls (ties resolved by beam order)
    assert f["min2_angle"] == pytest.approx(90)
    assert f["min2_distance"] == pytest.approx(A / np.sqrt(2), rel=1e-9)
    # 4-fold symmetry: only orders k = 1 (mod 4) survive, and the shape is not a circle
    for k in (-2, 2, 3, -4, 4, 6, -6, 7, 8):
        assert f[f"fourier_{k}"] == pytest.approx(0, abs=1e-9)
    assert f["fourier_-3"] > 0.05 and f["fourier_5"] > 0.01


def test_long_rectangle_values():
    f = features(RECT)
    # corners lie between beams, so area and perimeter are close, not exact
    assert f["area"] == pytest.approx(W * H, rel=1e-3)
    assert f["perimeter"] == pytest.approx(2 * (W + H), rel=1e-3)
    assert f["eccentricity"] == pytest.approx((W**2 - H**2) / (W**2 + H**2), rel=1e-3)
    assert f["ellipse_ratio"] == pytest.approx(W / H, rel=1e-3)
    assert f["hu1"] == pytest.approx((W**2 + H**2) / (12 * W * H), rel=1e-3)
    assert f["hu2"] == pytest.approx(((W**2 - H**2) / (12 * W * H)) ** 2, rel=2e-3)
    assert f["roundness"] == pytest.approx(4 * W * H / (np.pi * (W**2 + H**2)), rel=1e-3)
    # shortest beams: straight at the two long walls, opposite each other
    assert f["min2_angle"] == pytest.approx(180)
    assert f["min2_distance"] == pytest.approx(H, rel=1e-9)


def test_clipping_and_gaps_on_a_step_scan():
    scan = np.where(np.arange(N) < 180, 1.0, 4.0)  # two half-discs: two jumps of 3 m
    f = features(scan)
    assert f["gaps_2"] == 2 and f["gaps_3"] == 0  # |4 - 1| = 3 is not > 3
    assert f["rel_gaps_0p5"] == 2  # 1/4 < 0.5
    assert f["diff_mean"] == pytest.approx(2 * 3 / N)
    assert f["diff_mean_clip2"] == pytest.approx(2 * 1 / N)  # clipped at 2 m: jumps of 1 m
    assert f["beam_mean"] == pytest.approx(2.5)
    assert f["norm_mean"] == pytest.approx(2.5 / 4)
    assert f["kurtosis"] == pytest.approx(-2.0)  # two equal point masses
    f_cap = features(np.full(N, 12.0), max_range=10.0)
    assert f_cap["beam_mean"] == pytest.approx(10.0) and f_cap["max_range_fraction"] == 1.0


def test_invariance_to_rotation_and_scale():
    rng = np.random.default_rng(0)
    scan = 2 + rng.uniform(0, 1, N)
    base = features(scan)
    turned = features(np.roll(scan, 37))
    scaled = features(scan * 1.5, max_range=100)
    for name in ["area", "perimeter", "compactness", "eccentricity", "hu1", "hu2", "fourier_3"]:
        assert turned[name] == pytest.approx(base[name], rel=1e-6, abs=1e-12)
    for name in ["compactness", "eccentricity", "form_factor", "hu1", "hu3", "fourier_-2"]:
        assert scaled[name] == pytest.approx(base[name], rel=1e-6, abs=1e-12)
    assert scaled["area"] == pytest.approx(base["area"] * 1.5**2, rel=1e-9)


def test_polygon_moments_of_a_unit_square_match_integrals():
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    m = polygon_moments(sq)
    # integral of x^p y^q over [0,1]^2 = 1 / ((p+1)(q+1))
    for (p, q), v in m.items():
        assert v == pytest.approx(1 / ((p + 1) * (q + 1)))


def test_bad_input_is_rejected_with_a_clear_message():
    with pytest.raises(ValueError, match="shape"):
        geometric_features(np.zeros((2, 3, 4)))
    with pytest.raises(ValueError, match="finite"):
        geometric_features(np.full((1, N), np.nan))
