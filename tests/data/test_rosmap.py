"""ROS map_server files, places CSV and rooms JSON."""

import numpy as np
import pytest
from PIL import Image

from spnkit_dgsm.data import GridMap, from_ros_map, read_ros_map, write_ros_map
from spnkit_dgsm.data.rosmap import label_points, read_places_csv, write_places_csv


def asymmetric_map():
    st = np.ones((40, 60), np.int8)
    st[:8, :] = 0  # unknown band at the top (north)
    st[30:, 50:] = 2  # occupied block at the bottom right (south-east)
    return GridMap(st, 0.1, (-2.5, 3.0, 0.0))


@pytest.mark.parametrize("negate", [0, 1])
@pytest.mark.parametrize("fmt", ["pgm", "png"])
def test_ros_map_round_trip(tmp_path, negate, fmt):
    m = asymmetric_map()
    write_ros_map(m, tmp_path / "m.yaml", image_format=fmt, negate=negate)
    back = read_ros_map(tmp_path / "m.yaml")
    np.testing.assert_array_equal(back.state, m.state)
    assert back.resolution == pytest.approx(0.1)
    assert back.origin == pytest.approx((-2.5, 3.0, 0.0))


def test_world_to_pixel_convention_on_asymmetric_map(tmp_path):
    # hand-made image: black pixel at the top-left, mid-grey elsewhere, white bottom row
    pix = np.full((20, 30), 205, np.uint8)
    pix[0, 0] = 0
    pix[-1, :] = 254
    Image.fromarray(pix).save(tmp_path / "a.pgm")
    (tmp_path / "a.yaml").write_text("image: a.pgm\nresolution: 0.5\norigin: [10.0, -4.0, 0.0]\n"
                                     "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    m = read_ros_map(tmp_path / "a.yaml")
    # top-left pixel spans x in [10, 10.5], y in [-4 + 19*0.5, -4 + 20*0.5] = [5.5, 6.0]
    assert m.value_at(10.25, 5.75) == 2
    assert m.value_at(10.25, -3.75) == 1  # bottom row is free
    assert m.value_at(12.0, 0.0) == 0  # grey is unknown
    r, c = m.world_to_pixel(10.25, 5.75)
    assert (int(r), int(c)) == (0, 0)
    assert m.value_at(9.9, 0.0) == 0  # outside the image


def test_negate_inverts_pixel_meaning(tmp_path):
    pix = np.array([[0, 255]], np.uint8)
    Image.fromarray(pix).save(tmp_path / "n.png")
    for negate, expect in ((0, [2, 1]), (1, [1, 2])):
        (tmp_path / "n.yaml").write_text(f"image: n.png\nresolution: 1\norigin: [0, 0, 0]\n"
                                         f"negate: {negate}\noccupied_thresh: 0.65\n"
                                         f"free_thresh: 0.196\n")
        assert read_ros_map(tmp_path / "n.yaml").state.tolist() == [expect]


def test_yaml_errors_are_clear(tmp_path):
    write_ros_map(asymmetric_map(), tmp_path / "m.yaml")
    (tmp_path / "missing.yaml").write_text("image: m.pgm\nresolution: 0.1\n")
    with pytest.raises(ValueError, match="missing map_server key.*origin"):
        read_ros_map(tmp_path / "missing.yaml")
    (tmp_path / "bad.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"
                                       "negate: 0\noccupied_thresh: 0.1\nfree_thresh: 0.5\n")
    with pytest.raises(ValueError, match="free_thresh < occupied_thresh"):
        read_ros_map(tmp_path / "bad.yaml")
    (tmp_path / "noimg.yaml").write_text("image: nothere.pgm\nresolution: 0.1\norigin: [0,0,0]\n"
                                         "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n")
    with pytest.raises(FileNotFoundError, match="nothere.pgm"):
        read_ros_map(tmp_path / "noimg.yaml")
    (tmp_path / "junk.pgm").write_bytes(b"not an image")
    (tmp_path / "junk.yaml").write_text("image: junk.pgm\nresolution: 0.1\norigin: [0,0,0]\n"
                                        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n")
    with pytest.raises(ValueError, match="cannot read map image"):
        read_ros_map(tmp_path / "junk.yaml")


def test_from_ros_map_skips_bad_places_and_checks_labels(tmp_path):
    m = asymmetric_map()
    write_ros_map(m, tmp_path / "m.yaml")
    write_places_csv(tmp_path / "p.csv", [0.0, 100.0, 3.0, 1.0], [5.0, 5.0, 3.5, 5.5],
                     ["corridor", "corridor", "kitchen", "office"])
    with pytest.raises(ValueError, match="unknown labels \\['office'\\]"):
        from_ros_map(tmp_path / "m.yaml", tmp_path / "p.csv")
    label_map = {"corridor": "corridor", "kitchen": "kitchen", "office": "small_office"}
    with pytest.warns(UserWarning, match="skipped 1 place.*outside the map and 1 inside"):
        ds = from_ros_map(tmp_path / "m.yaml", tmp_path / "p.csv", label_map=label_map)
    assert ds.label.tolist() == ["corridor", "small_office"]
    assert ds.polar.shape == (2, 21, 56) and ds.scan.shape == (2, 360)
    with pytest.raises(ValueError, match="not in the label map"):
        from_ros_map(tmp_path / "m.yaml", tmp_path / "p.csv", label_map={"corridor": "corridor"})


def test_places_csv_needs_header(tmp_path):
    (tmp_path / "p.csv").write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ValueError, match="header must contain x, y, label"):
        read_places_csv(tmp_path / "p.csv")
    (tmp_path / "q.csv").write_text("x,y,label\n1,zz,corridor\n")
    with pytest.raises(ValueError, match="q.csv:2"):
        read_places_csv(tmp_path / "q.csv")


def test_label_points_prefers_doorways():
    rooms = [{"id": 1, "category": "small_office", "polygon": np.array([[0, 0], [4, 0], [4, 4], [0, 4]])},
             {"id": 9, "category": "doorway", "polygon": np.array([[1, -0.3], [2, -0.3], [2, 0.3], [1, 0.3]])}]
    lab, rid = label_points(rooms, [1.5, 3.0, 9.0], [0.1, 2.0, 9.0])
    assert lab.tolist() == ["doorway", "small_office", ""]
    assert rid.tolist() == [9, 1, -1]
