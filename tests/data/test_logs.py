"""CARMEN logs and ROS bags written from a known map give grids consistent with that map."""

import math

import numpy as np
import pytest

from spnkit_dgsm.data import GridMap, polar_from_map
from spnkit_dgsm.data.logs import LaserScan, from_log, read_carmen, write_bag, write_carmen
from spnkit_dgsm.data.mapping import cast_rays


@pytest.fixture(scope="module")
def room_map():
    """A 10 x 6 m room (walls 0.1 m) with a pillar, 0.05 m pixels, origin (-1, -2)."""
    res = 0.05
    st = np.ones((120, 200), np.int8)
    st[:2, :] = st[-2:, :] = 2
    st[:, :2] = st[:, -2:] = 2
    st[50:60, 90:100] = 2  # pillar
    return GridMap(st, res, (-1.0, -2.0, 0.0))


@pytest.fixture(scope="module")
def scans(room_map):
    angles = np.deg2rad(np.arange(-90, 91, 1.0))
    out = []
    xs = np.linspace(0.5, 7.5, 36)
    for i, x in enumerate(xs):
        for th in (0.0, math.pi):
            pose = (float(x), 0.2, th)
            r = cast_rays(room_map, pose, angles, 8.0)
            r[~np.isfinite(r)] = 8.0
            out.append(LaserScan(r, angles, pose, time=i + th / 10, max_range=8.0))
    return out


def _check_against_map(ds, room_map):
    truth = polar_from_map(room_map, x=ds.x, y=ds.y)
    both = (ds.polar > 0) & (truth > 0)
    assert both.mean() > 0.4
    assert (ds.polar[both] == truth[both]).mean() > 0.95


def test_carmen_roundtrip_grids_match_map(tmp_path, room_map, scans):
    log = write_carmen(tmp_path / "run.log", scans)
    back = read_carmen(log)
    assert len(back) == len(scans)
    np.testing.assert_allclose(back[3].pose, scans[3].pose, atol=1e-4)
    ds = from_log(log, place_step=1.0)
    assert len(ds) >= 7
    assert set(ds.label.tolist()) == {""}
    _check_against_map(ds, room_map)


def test_carmen_flaser_line_parsed(tmp_path):
    ranges = " ".join(["2.0"] * 181)
    (tmp_path / "f.log").write_text(f"FLASER 181 {ranges} 1.0 2.0 0.5 1.0 2.0 0.5 12.5 host 12.5\n")
    s = read_carmen(tmp_path / "f.log")[0]
    assert s.pose == (1.0, 2.0, 0.5)
    assert s.angles[0] == pytest.approx(-math.pi / 2)
    assert s.angles[-1] == pytest.approx(math.pi / 2)


def test_log_without_scans_is_an_error(tmp_path):
    (tmp_path / "odom.log").write_text("ODOM 0 0 0 0 0 0 1.0 host 1.0\n")
    with pytest.raises(ValueError, match="no laser scans"):
        read_carmen(tmp_path / "odom.log")


@pytest.mark.parametrize("version,poses", [(1, "odom"), (2, "odom"), (2, "tf")])
def test_rosbag_grids_match_map(tmp_path, room_map, scans, version, poses):
    bag = tmp_path / ("run.bag" if version == 1 else "run_bag")
    write_bag(bag, scans, ros_version=version, poses=poses)
    ds = from_log(bag, place_step=1.0)
    assert len(ds) >= 7
    np.testing.assert_allclose(ds.x[0], scans[0].pose[0], atol=1e-6)
    _check_against_map(ds, room_map)


def test_rooms_json_labels_log_places(tmp_path, scans):
    import json

    rooms = {"rooms": [{"id": 1, "category": "corridor",
                        "polygon": [[-1, -2], [4, -2], [4, 4], [-1, 4]]},
                       {"id": 2, "category": "small_office",
                        "polygon": [[4, -2], [9, -2], [9, 4], [4, 4]]}]}
    (tmp_path / "rooms.json").write_text(json.dumps(rooms))
    log = write_carmen(tmp_path / "run.log", scans)
    ds = from_log(log, rooms_json=tmp_path / "rooms.json", place_step=1.0)
    assert np.all(ds.label[ds.x < 4] == "corridor")
    assert np.all(ds.label[ds.x > 4] == "small_office")
