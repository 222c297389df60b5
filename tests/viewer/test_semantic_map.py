"""Semantic maps: inference, smoothing, completions, files and the floor layouts."""

import csv
import json

import numpy as np
import pytest

from spnkit_dgsm.data import write_ros_map
from spnkit_dgsm.semantic_map import (
    OUTPUT_FILES,
    MapInput,
    MapOptions,
    SemanticMap,
    from_map_places,
    from_map_trajectory,
    smooth_posterior,
    view_columns,
    write_semantic_map,
)
from spnkit_dgsm.semantic_map.core import complete_views
from spnkit_dgsm.semantic_map.inputs import spaced

from .conftest import rng_proba


def test_smoothing_is_the_mean_of_the_last_k_rows():
    p = rng_proba(9, 4)
    s = smooth_posterior(p, 3)
    for i in range(9):
        np.testing.assert_allclose(s[i], p[max(0, i - 2):i + 1].mean(axis=0))
    np.testing.assert_array_equal(smooth_posterior(p, 1), p)


def test_posteriors_and_scores_are_the_models(small_model, small_map, floor_input):
    proba, _ = small_model.classify_and_score(floor_input.polar[:7])
    np.testing.assert_allclose(small_map.proba[:7], proba)
    np.testing.assert_allclose(small_map.log_px[:7], small_model.score_samples(floor_input.polar[:7]))
    thr = np.quantile(small_model.train_log_likelihood_, 0.05)
    assert small_map.threshold == pytest.approx(thr)
    np.testing.assert_array_equal(small_map.novel, small_map.log_px < thr)
    # the map shows the smoothed posterior
    np.testing.assert_array_equal(
        small_map.predicted,
        np.asarray(small_map.classes)[np.argmax(smooth_posterior(small_map.proba, 3), axis=1)])


def test_completions_are_the_models_mpe_with_one_view_masked(small_model, small_map, floor_input):
    idx = small_map.completion_index
    assert len(idx) == 6 and idx[0] == 0 and idx[-1] == len(floor_input.x) - 1
    i, v = int(idx[2]), 5
    grid = floor_input.polar[i].astype(np.int64)
    grid[:, view_columns(v)] = -1
    expected = small_model.complete(grid)[0][:, view_columns(v)]
    np.testing.assert_array_equal(small_map.completion[2, v], expected)
    assert view_columns(5) == slice(35, 42)
    # the batch layout does not change the result
    again = complete_views(small_model, floor_input.polar[[i]], 8, batch=3)
    np.testing.assert_array_equal(again[0], small_map.completion[2])


def _hand_map(labels, proba, log_px, smooth=1):
    n = len(labels)
    grid = type("G", (), {})()
    inp = MapInput("hand", grid, np.arange(n, dtype=float), np.zeros(n), np.zeros(n),
                   np.zeros((n, 21, 56)), labels)
    opts = MapOptions(smooth=smooth)
    return SemanticMap(inp, ["a", "b"], np.asarray(proba, float), np.asarray(log_px, float),
                       threshold=-10.0, train_log_likelihood=np.zeros(3), options=opts,
                       smoothed=smooth_posterior(np.asarray(proba, float), smooth)
                       if smooth > 1 else None)


def test_rates_by_hand():
    # truth a a a b b ? kitchen; per pose predicted a b a b a
    proba = [[.9, .1], [.4, .6], [.8, .2], [.3, .7], [.6, .4], [.5, .5], [.2, .8]]
    smap = _hand_map(["a", "a", "a", "b", "b", "", "kitchen"], proba,
                     [-1, -20, -1, -1, -1, -1, -30], smooth=2)
    ev = smap.evaluation()
    # recall a = 2/3, b = 1/2 -> mean 7/12
    assert ev["rate"] == pytest.approx(7 / 12)
    assert ev["accuracy"] == pytest.approx(3 / 5)
    # smoothed over 2: [.9,.1] [.65,.35] [.6,.4] [.55,.45] [.45,.55] -> a a a a b
    assert ev["smoothed_rate"] == pytest.approx((1 + 0.5) / 2)
    assert ev["confusion"] == [[3, 0], [1, 1]]
    assert ev["n_known"] == 5 and ev["n_novel_labelled"] == 1
    assert ev["known_flagged_novel"] == pytest.approx(1 / 5)
    assert ev["novel_flagged_novel"] == 1.0


def test_files_agree_with_the_map(small_map, floor_input, tmp_path):
    written = write_semantic_map(small_map, tmp_path)
    assert sorted(p.name for p in written.values()) == sorted(OUTPUT_FILES)
    with (tmp_path / "places.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(floor_input.x)
    k = 4
    r = rows[k]
    assert float(r["x"]) == pytest.approx(floor_input.x[k], abs=1e-4)
    p = [float(r[f"p_{c}"]) for c in small_map.classes]
    assert r["predicted"] == small_map.classes[int(np.argmax(p))]
    assert r["novel"] == str(float(r["log_px"]) < small_map.threshold)
    assert r["true_label"] == floor_input.label[k]
    assert r["smoothed_predicted"] == small_map.predicted[k]
    # the rate in summary.json, recomputed from the CSV alone
    known = [x for x in rows if x["true_label"] in small_map.classes]
    recalls = [np.mean([x["predicted"] == c for x in known if x["true_label"] == c])
               for c in small_map.classes if any(x["true_label"] == c for x in known)]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["evaluation"]["rate"] == pytest.approx(np.mean(recalls))
    gj = json.loads((tmp_path / "places.geojson").read_text())
    assert gj["type"] == "FeatureCollection" and len(gj["features"]) == len(rows)
    f = gj["features"][k]
    assert f["geometry"]["coordinates"] == [float(r["x"]), float(r["y"])]
    assert f["properties"]["predicted"] == r["predicted"]
    page = (tmp_path / "index.html").read_text()
    assert "http://" not in page.replace("http://www.w3.org", "") and "https://" not in page


def _write_floor(tmp_path, floor_input, sub):
    d = tmp_path / sub
    d.mkdir(parents=True)
    write_ros_map(floor_input.grid, d / "map.yaml")
    return d


def test_map_with_places_and_trajectory(floor_input, tmp_path):
    d = _write_floor(tmp_path, floor_input, "lab4")
    sel = np.arange(0, len(floor_input.x), 5)
    with (d / "places.csv").open("w") as fh:
        fh.write("x,y,label\n")
        for i in sel:
            fh.write(f"{floor_input.x[i]},{floor_input.y[i]},{floor_input.label[i]}\n")
        fh.write("-500,-500,corridor\n")  # outside the map: skipped with a warning
    with pytest.warns(UserWarning, match="outside the map"):
        inp = from_map_places(d / "map.yaml", d / "places.csv")
    assert inp.name == "lab4" and len(inp.x) == len(sel)
    np.testing.assert_array_equal(inp.label, floor_input.label[sel])
    # poses 0.1 m apart along x: one kept every 0.3 m of travel
    x = floor_input.x[0] + 0.1 * np.arange(10)
    keep = spaced(x, np.zeros(10), 0.3)
    np.testing.assert_array_equal(keep, [0, 3, 6, 9])
    with (d / "poses.csv").open("w") as fh:
        fh.write("stamp,x,y,theta\n")
        for k, xv in enumerate(x):
            fh.write(f"{k},{xv},{floor_input.y[0]},0\n")
    traj = from_map_trajectory(d / "map.yaml", d / "poses.csv", spacing=0.3, name="run 1")
    assert traj.kind == "trajectory" and len(traj.x) == 4 and not traj.has_labels
    assert traj.name == "run 1" and traj.path.shape == (10, 2)


def test_bad_inputs_have_clear_errors(tmp_path, floor_input):
    from spnkit_dgsm.semantic_map import read_poses_csv

    bad = tmp_path / "p.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="header must contain x, y"):
        read_poses_csv(bad)
    bad.write_text("x,y\n1,oops\n")
    with pytest.raises(ValueError, match="p.csv:2"):
        read_poses_csv(bad)
    with pytest.raises(ValueError, match="smooth"):
        MapOptions(smooth=0).check()
    with pytest.raises(ValueError, match="views"):
        MapOptions(views=5).check()


def test_mosaic_map_puts_cells_where_they_are():
    from spnkit_dgsm.semantic_map.report_maps import mosaic_map

    cart = np.ones((1, 36, 36), np.int8)
    cart[0, 0, 0] = 2  # north-west corner cell of the local grid
    m = mosaic_map([3.0], [-2.0], cart)
    res = 10 / 36
    assert m.value_at(3.0 - 5 + res / 2, -2.0 + 5 - res / 2) == 2
    assert m.value_at(3.0, -2.0) == 1
    assert m.value_at(3.0 + 6, -2.0) == 0


def _tiny_places(d, floor_input, step=7):
    with (d / "places.csv").open("w") as fh:
        fh.write("x,y,theta,label\n")
        for i in range(0, len(floor_input.x), step):
            fh.write(f"{floor_input.x[i]},{floor_input.y[i]},0,{floor_input.label[i]}\n")


def test_find_floors_in_both_layouts(tmp_path, floor_input):
    from spnkit_dgsm.data.sources import find_floors, load_floors

    for name in ("floor7", "floor4"):
        _tiny_places(_write_floor(tmp_path / "nested", floor_input, name), floor_input)
    found = find_floors(tmp_path / "nested")
    assert [(n, y.name, c.name) for n, y, c in found] == [
        ("floor4", "map.yaml", "places.csv"), ("floor7", "map.yaml", "places.csv")]
    ds = load_floors(tmp_path / "nested")
    assert ds.metadata["floor_names"] == {"0": "floor4", "1": "floor7"}
    assert sorted(set(ds.floor.tolist())) == [0, 1]
    # flat, as 'spnkit-dgsm data simulate' writes it: floor0_map.yaml + floor0_places.csv;
    # the truth map has no places file and is skipped with a warning
    flat = tmp_path / "flat"
    flat.mkdir()
    write_ros_map(floor_input.grid, flat / "floor0_map.yaml")
    write_ros_map(floor_input.grid, flat / "floor0_truth.yaml")
    _tiny_places(flat, floor_input)
    (flat / "places.csv").rename(flat / "floor0_places.csv")
    with pytest.warns(UserWarning, match="floor0_truth.yaml"):
        found = find_floors(flat)
    assert [(n, c.name) for n, _, c in found] == [("floor0", "floor0_places.csv")]
    empty = tmp_path / "empty"
    (empty / "floorX").mkdir(parents=True)
    with pytest.raises(FileNotFoundError, match="one folder per floor holding map.yaml"):
        find_floors(empty)


def test_map_command_end_to_end(model_file, tmp_path, capsys):
    from spnkit_dgsm.cli import main

    out = tmp_path / "m"
    rc = main(["map", "--model", str(model_file), "--simulate", "--out", str(out),
               "--completions", "3", "--smooth", "3"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "smoothed (k = 3)" in text
    assert all((out / f).exists() for f in OUTPUT_FILES)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completions"]["places"] == 3 and summary["smooth"] == 3
    assert summary["kind"] == "trajectory" and summary["source"]["seed"] == 2


@pytest.mark.parametrize("argv, message", [
    (["--simulate", "--places", "p.csv"], "exactly one input"),
    (["--places", "p.csv"], "--places needs --map"),
    ([], "exactly one input"),
])
def test_map_command_bad_arguments(model_file, tmp_path, capsys, argv, message):
    from spnkit_dgsm.cli import main

    rc = main(["map", "--model", str(model_file), "--out", str(tmp_path / "o"), *argv])
    assert rc == 2 and message in capsys.readouterr().err


def test_map_command_checks_out_and_model_first(model_file, tmp_path, capsys):
    from spnkit_dgsm.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["map", "--model", str(model_file), "--simulate", "--out", str(blocker)]) == 2
    assert "not a directory" in capsys.readouterr().err
    assert main(["map", "--model", str(tmp_path / "none.spn"), "--simulate",
                 "--out", str(tmp_path / "o")]) == 2
    assert "model file not found" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["log", "bag"])
def test_map_from_a_log_or_bag(model_file, tmp_path, kind):
    import math

    from spnkit_dgsm.cli import main
    from spnkit_dgsm.data import GridMap
    from spnkit_dgsm.data.logs import LaserScan, from_log, write_bag, write_carmen
    from spnkit_dgsm.data.mapping import cast_rays

    st = np.ones((120, 200), np.int8)
    st[:2, :] = st[-2:, :] = st[:, :2] = st[:, -2:] = 2
    room = GridMap(st, 0.05, (-1.0, -2.0, 0.0))
    angles = np.deg2rad(np.arange(-90, 91, 2.0))
    scans = []
    for i, x in enumerate(np.linspace(0.5, 7.5, 15)):
        for th in (0.0, math.pi):
            r = cast_rays(room, (float(x), 0.2, th), angles, 8.0)
            r[~np.isfinite(r)] = 8.0
            scans.append(LaserScan(r, angles, (float(x), 0.2, th), time=i + th / 10,
                                   max_range=8.0))
    rooms = tmp_path / "rooms.json"
    rooms.write_text(json.dumps({"rooms": [
        {"category": "corridor", "polygon": [[-1, -2], [4, -2], [4, 4], [-1, 4]]},
        {"category": "small_office", "polygon": [[4, -2], [9, -2], [9, 4], [4, 4]]}]}))
    if kind == "log":
        path = write_carmen(tmp_path / "run.log", scans)
    else:
        path = tmp_path / "run.bag"
        write_bag(path, scans, ros_version=1)
    out = tmp_path / "m"
    assert main(["map", "--model", str(model_file), f"--{kind}", str(path), "--rooms",
                 str(rooms), "--spacing", "1.0", "--completions", "2", "--out", str(out)]) == 0
    with (out / "places.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    ds = from_log(path, rooms_json=rooms, place_step=1.0)
    assert len(rows) == len(ds) >= 5
    np.testing.assert_allclose([float(r["x"]) for r in rows], ds.x, atol=1e-4)
    assert [r["true_label"] for r in rows] == [
        "corridor" if float(r["x"]) < 4 else "small_office" for r in rows]


def test_map_command_on_a_directory_of_floors(model_file, floor_input, tmp_path):
    from spnkit_dgsm.cli import main

    for name in ("east wing", "west"):
        _tiny_places(_write_floor(tmp_path / "data", floor_input, name), floor_input, step=9)
    out = tmp_path / "m"
    assert main(["map", "--model", str(model_file), "--data", str(tmp_path / "data"),
                 "--completions", "0", "--out", str(out)]) == 0
    for sub in ("east_wing", "west"):
        assert all((out / sub / f).exists() for f in OUTPUT_FILES)
        s = json.loads((out / sub / "summary.json").read_text())
        assert s["n_places"] == len(range(0, len(floor_input.x), 9))
    index = (out / "index.html").read_text()
    assert "east_wing/index.html" in index and ">east wing<" in index


def test_an_unfitted_model_is_refused(floor_input):
    from spnkit_dgsm import DGSM
    from spnkit_dgsm.semantic_map import build_semantic_map

    with pytest.raises(ValueError, match="expected a fitted DGSM"):
        build_semantic_map(DGSM(), floor_input)
