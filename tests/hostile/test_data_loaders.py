"""Hostile data files: one error type (DatasetError) naming the file, bounded map extents."""

import io
import zipfile

import numpy as np
import pytest
from PIL import Image

from spnkit_dgsm.data import Dataset, DatasetError, read_carmen
from spnkit_dgsm.data.rosmap import read_places_csv, read_ros_map

from ._cap import run_capped

BEAMS = " ".join(["2.0"] * 181)


def _carmen(tmp_path, lines):
    p = tmp_path / "run.log"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_far_pose_refused_before_allocating(tmp_path):
    log = _carmen(tmp_path, [f"FLASER 181 {BEAMS} 0 0 0 0 0 0 1.0",
                             f"FLASER 181 {BEAMS} 2000 0 0 2000 0 0 2.0"])
    proc = run_capped(f"""
    from spnkit_dgsm.data import from_log, DatasetError
    try:
        from_log({str(log)!r})
    except DatasetError as e:
        print("REFUSED", e)
    """, cap_mb=1500)
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert proc.stdout.startswith(f"REFUSED {log} (poses span x -31.0..2031.0 m")
    assert "over the limit of 50,000,000 (max_cells)" in proc.stdout


@pytest.mark.parametrize(("line", "match"), [
    ("FLASER 1 2.0 0 0 0 0 0 0 1.0", r"run\.log:1: malformed FLASER line \(1 beams; a laser "
                                     r"line needs at least 2\)"),
    (f"FLASER 181 {BEAMS} nan 0 0 0 0 0 1.0", r"run\.log:1: .*pose \(nan, 0\.0, 0\.0\) is not "
                                              "finite"),
])
def test_bad_carmen_lines(tmp_path, line, match):
    with pytest.raises(DatasetError, match=match):
        read_carmen(_carmen(tmp_path, [line]))


def test_binary_log_and_csv_name_the_file(tmp_path):
    blob = bytes(range(256)) * 4
    (tmp_path / "bin.log").write_bytes(blob)
    (tmp_path / "bin.csv").write_bytes(blob)
    with pytest.raises(DatasetError, match=r"bin\.log:1: not a CARMEN log \(a text file\)"):
        read_carmen(tmp_path / "bin.log")
    with pytest.raises(DatasetError, match=r"bin\.csv: not a text CSV file"):
        read_places_csv(tmp_path / "bin.csv")


def test_garbage_bag_names_the_file(tmp_path):
    pytest.importorskip("rosbags")
    from spnkit_dgsm.data import read_bag

    bag = tmp_path / "junk.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 8)
    with pytest.raises(DatasetError, match=r"junk\.bag: not a readable ROS bag"):
        read_bag(bag)


def test_places_csv_with_bom_and_inf(tmp_path):
    p = tmp_path / "p.csv"
    p.write_bytes("\ufeffx,y,label\n1.5,2,corridor\n".encode())
    got = read_places_csv(p)
    assert got["x"].tolist() == [1.5] and got["label"].tolist() == ["corridor"]
    p.write_text("x,y,label\ninf,2,corridor\n")
    with pytest.raises(DatasetError, match=r"p\.csv:2: x, y, theta must be finite"):
        read_places_csv(p)


def _map(tmp_path, resolution=0.05, origin="[0.0, 0.0, 0.0]", size=(20, 10)):
    Image.new("L", size, 254).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_text(
        f"image: m.pgm\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return tmp_path / "m.yaml"


@pytest.mark.parametrize(("kw", "match"), [
    ({"resolution": "1e-300"}, r"m\.yaml: resolution must be in \[0\.001, 10\.0\] metres/pixel, "
                               "got '1e-300'"),
    ({"origin": "[.nan, 0, 0]"}, r"m\.yaml: origin must be three finite numbers"),
])
def test_ros_map_silently_wrong_values_refused(tmp_path, kw, match):
    with pytest.raises(DatasetError, match=match):
        read_ros_map(_map(tmp_path, **kw))


def test_png_bomb_and_huge_map_refused(tmp_path):
    y = _map(tmp_path, size=(100, 100))
    with pytest.raises(DatasetError, match=r"m\.pgm: the map would have 100 x 100 = 10,000 "
                                           r"cells, over the limit of 5,000"):
        read_ros_map(y, max_cells=5000)
    # a 20000 x 20000 PNG of one colour: ~1 MB on disk, 400 M pixels
    buf = io.BytesIO()
    Image.new("1", (20000, 20000), 1).save(buf, format="PNG")
    (tmp_path / "m.pgm").write_bytes(buf.getvalue())
    with pytest.raises(DatasetError, match=r"m\.pgm"):
        read_ros_map(y)


def test_truncated_and_foreign_dataset_files(tmp_path):
    ds = Dataset(np.zeros((3, 21, 56), np.int8), label=["corridor"] * 3)
    path = ds.save(tmp_path / "d.npz")
    data = path.read_bytes()
    for n in (10, len(data) // 2, len(data) - 5):
        path.write_bytes(data[:n])
        with pytest.raises(DatasetError, match=r"d\.npz"):
            Dataset.load(path)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("other.txt", "hi")
    path.write_bytes(buf.getvalue())
    with pytest.raises(DatasetError, match=r"d\.npz: not a spnkit_dgsm dataset \(missing "):
        Dataset.load(path)


def test_dataset_decompression_bomb_refused(tmp_path):
    ds = Dataset(np.zeros((3, 21, 56), np.int8))
    path = ds.save(tmp_path / "d.npz")
    with pytest.raises(DatasetError, match=r"d\.npz: the arrays would decompress to [\d,]+ "
                                           r"bytes, over the limit of 1,000; raise it with "):
        Dataset.load(path, max_bytes=1000)
    assert len(Dataset.load(path)) == 3
