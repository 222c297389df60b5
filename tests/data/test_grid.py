"""Polar/Cartesian local grids and virtual scans against hand-computed geometry."""

import math

import numpy as np
import pytest

from spnkit_dgsm.data import (
    ANGLE_EDGES,
    RING_EDGES,
    GridMap,
    cartesian_from_map,
    local_grids,
    polar_from_map,
    virtual_scan,
)

RES = 0.02


def test_ring_edges_match_design():
    design = [0.3, 0.34, 0.386, 0.4389, 0.4997]
    np.testing.assert_allclose(RING_EDGES[:5], design, atol=5e-5)
    assert len(RING_EDGES) == 22
    assert RING_EDGES[-1] == pytest.approx(5.0524, abs=5e-5)
    assert RING_EDGES[-2] == pytest.approx(4.3977, abs=5e-5)
    widths = np.diff(RING_EDGES)
    np.testing.assert_allclose(widths[1:] / widths[:-1], 1.15)
    assert RING_EDGES[-2] < 5.0 < RING_EDGES[-1]


def test_angle_edges_match_design():
    np.testing.assert_allclose(ANGLE_EDGES, np.linspace(-180, 180, 57))
    assert ANGLE_EDGES[1] - ANGLE_EDGES[0] == pytest.approx(360 / 56)


def free_map(size_m=14.0, res=RES):
    n = round(size_m / res)
    return GridMap(np.ones((n, n), np.int8), res, (-size_m / 2, -size_m / 2, 0.0))


def ring_of(r):
    return int(np.searchsorted(RING_EDGES, r, side="right") - 1)


def bin_of(deg):
    return int(np.floor((deg + 180) / (360 / 56)))


def test_wall_at_known_distance_fills_expected_ring_and_behind_is_unknown():
    m = free_map()
    # a wall 2 pixels thick whose near face is 2.0 m east of the robot at the origin
    col = m.world_to_pixel(2.0 + 1e-6, 0.0)[1]
    m.state[:, col:col + 2] = 2
    polar = polar_from_map(m, x=0.0, y=0.0)
    east = [bin_of(-1.0), bin_of(1.0)]  # the two bins around 0 degrees
    ring = ring_of(2.02)
    for j in east:
        assert polar[ring, j] == 2
        assert np.all(polar[:ring, j] == 1)  # free in front of the wall
        assert np.all(polar[ring + 1:, j] == 0)  # unknown behind it
    west = bin_of(180 - 1.0)
    assert np.all(polar[:, west] == 1)  # nothing to the west within 5 m


def test_angle_bins_follow_map_frame_directions():
    m = free_map()
    # an occupied blob 3 m north (y up, row 0 at top): direction +90 degrees
    r, c = m.world_to_pixel(0.0, 3.0)
    m.state[r - 2:r + 2, c - 2:c + 2] = 2
    polar = polar_from_map(m, x=0.0, y=0.0)
    occ = np.argwhere(polar == 2)
    assert set(occ[:, 1].tolist()) <= {bin_of(89.9), bin_of(90.1)}
    assert set(occ[:, 0].tolist()) == {ring_of(2.99)}


def test_one_percent_rule_for_occupied_and_free():
    # an outer cell (ring 20, area ~0.37 m^2) with a small occupied patch
    cell_area = (RING_EDGES[-1] ** 2 - RING_EDGES[-2] ** 2) * math.pi / 56
    j = bin_of(0.5)
    a0, a1 = np.deg2rad(ANGLE_EDGES[j]), np.deg2rad(ANGLE_EDGES[j + 1])
    mid = (a0 + a1) / 2
    for side_m, expect in ((0.04, 1), (0.10, 2)):  # 0.4% of the cell vs 2.7%
        assert (side_m ** 2 / cell_area < 0.01) == (expect == 1)
        m = free_map(res=0.02)
        cx, cy = 4.7 * math.cos(mid), 4.7 * math.sin(mid)
        r0, c0 = m.world_to_pixel(cx - side_m / 2 + 1e-6, cy + side_m / 2 - 1e-6)
        k = round(side_m / 0.02)
        m.state[r0:r0 + k, c0:c0 + k] = 2
        assert polar_from_map(m, x=0.0, y=0.0)[20, j] == expect
    # free: a cell that is almost all unknown but has > 1% free pixels reads empty
    m = GridMap(np.zeros((700, 700), np.int8), 0.02, (-7, -7, 0))
    assert np.all(polar_from_map(m, x=0.0, y=0.0) == 0)
    r0, c0 = m.world_to_pixel(4.7 * math.cos(mid), 4.7 * math.sin(mid))
    m.state[r0 - 3:r0 + 3, c0 - 3:c0 + 3] = 1  # 0.12 m square = 3.9% of the cell
    polar = polar_from_map(m, x=0.0, y=0.0)
    assert polar[20, j] == 1
    assert (polar == 1).sum() == 1


def test_cartesian_grid_orientation_and_disc():
    m = free_map()
    cell = 10 / 36
    # a blob at the centre of Cartesian cell (row 7, col 9): north-west of the robot, 3.8 m away
    x, y = -5 + 9.5 * cell, 5 - 7.5 * cell
    r, c = m.world_to_pixel(x, y)
    m.state[r - 3:r + 3, c - 3:c + 3] = 2
    cart = cartesian_from_map(m, x=0.0, y=0.0)
    assert cart.shape == (36, 36)
    assert np.argwhere(cart == 2).tolist() == [[7, 9]]  # row 0 is north, column 0 west
    assert cart[0, 0] == 0 and cart[-1, -1] == 0  # corners are beyond 5 m
    assert cart[18, 18] == 1


def test_virtual_scan_distances_and_cap():
    m = free_map()
    col = m.world_to_pixel(1.5 + 1e-6, 0.0)[1]
    m.state[:, col:col + 2] = 2
    scan = virtual_scan(m, x=0.0, y=0.0, max_range=10.0)
    assert scan.shape == (360,)
    assert scan[180] == pytest.approx(1.5, abs=0.01)  # beam 180 points east (0 degrees)
    assert scan[180 + 60] == pytest.approx(1.5 / math.cos(math.radians(60)), abs=0.03)
    assert scan[0] == pytest.approx(10.0)  # west: leaves the map, reports the cap


def test_batch_equals_single_and_many_points():
    m = free_map()
    m.state[100:110, 300:420] = 2
    xs, ys = np.linspace(-1, 1, 20), np.linspace(-0.5, 0.5, 20)
    p_batch, c_batch = local_grids(m, x=xs, y=ys)
    for i in (0, 7, 19):
        p, c = local_grids(m, x=xs[i], y=ys[i])
        np.testing.assert_array_equal(p, p_batch[i])
        np.testing.assert_array_equal(c, c_batch[i])


def test_bad_inputs_give_clear_errors():
    with pytest.raises(ValueError, match="resolution"):
        polar_from_map(np.ones((10, 10), np.int8), x=0, y=0)
    with pytest.raises(ValueError, match="0 \\(unknown\\)"):
        polar_from_map(np.full((10, 10), 7, np.int8), 0.05, (0, 0, 0), 0, 0)
    with pytest.raises(ValueError, match="2-D"):
        GridMap(np.ones(5), 0.05)
