"""The simulated building: determinism, class coverage, doorways, file formats."""

import numpy as np
import pytest

from spnkit_dgsm.data import KNOWN_CLASSES, Dataset, from_ros_map, simulate, write_building
from spnkit_dgsm.data.sources import default_dataset


def test_same_seed_same_data(small_options):
    opts = {**small_options, "novel_rooms": [["kitchen"]]}
    a = simulate(floors=1, seed=11, **opts)
    b = simulate(floors=1, seed=11, **opts)
    for key in ("polar", "cartesian", "scan", "label", "x", "y", "theta", "floor"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert a.metadata == b.metadata
    c = simulate(floors=1, seed=12, **opts)
    assert len(c) != len(a) or not np.array_equal(c.x, a.x)


def test_each_class_on_every_floor_where_it_should_be(small_building):
    ds = small_building.dataset
    plan = ds.metadata["parameters"]["novel_rooms"]
    for f in range(2):
        on_floor = set(ds.label[ds.floor == f].tolist())
        assert set(KNOWN_CLASSES) <= on_floor
        assert set(plan[f]) <= on_floor
        assert on_floor <= set(KNOWN_CLASSES) | set(plan[f])


def _in_opening(truth, x, y) -> bool:
    """Within 0.3 m across a wall there is a free point with occupied door jambs within
    0.75 m on both sides along the wall: the place is in a wall opening."""
    offsets = np.arange(-0.3, 0.301, 0.025)
    dist = np.arange(0.0, 0.75, truth.resolution / 2)
    for (ax, ay), (bx, by) in (((1, 0), (0, 1)), ((0, 1), (1, 0))):
        px, py = x + offsets * bx, y + offsets * by  # candidate points across the wall
        free = truth.value_at(px, py) == 1
        jamb = []
        for s in (1, -1):
            qx = px[:, None] + s * ax * dist[None, :]
            qy = py[:, None] + s * ay * dist[None, :]
            jamb.append((truth.value_at(qx, qy) == 2).any(axis=1))
        if np.any(free & jamb[0] & jamb[1]):
            return True
    return False


def test_doorway_labels_only_at_door_openings(small_building):
    ds = small_building.dataset
    for f in small_building.floors:
        sel = (ds.floor == f.index) & (ds.label == "doorway")
        assert sel.sum() >= 2
        for x, y in zip(ds.x[sel], ds.y[sel]):
            assert _in_opening(f.truth, x, y), \
                f"doorway place ({x:.2f}, {y:.2f}) on floor {f.index} is not in an opening"
        # and the non-doorway places are not inside the labelled door regions
        other = (ds.floor == f.index) & (ds.label != "doorway")
        for _, (x0, y0, x1, y1) in f.doorways:
            inside = (ds.x[other] > x0 + 1e-6) & (ds.x[other] < x1 - 1e-6) & \
                (ds.y[other] > y0 + 1e-6) & (ds.y[other] < y1 - 1e-6)
            assert not inside.any()


def test_observations_are_realistic_enough(small_building):
    ds = small_building.dataset
    frac = [float((ds.polar == k).mean()) for k in range(3)]
    assert 0.2 < frac[0] < 0.5 and 0.45 < frac[1] < 0.7 and 0.05 < frac[2] < 0.16
    # offices are enclosed: most office places see a wall (occupied) within 2.5 m in most bins
    office = ds.label == "small_office"
    near = (ds.polar[office][:, :17] == 2).any(axis=1).mean(axis=1)
    assert np.median(near) > 0.5
    # corridors reach the edge of the disc along their axis
    corr = ds.polar[ds.label == "corridor"]
    assert np.mean((corr[:, -1] == 1).any(axis=1)) > 0.8


def test_simulator_files_round_trip_through_from_ros_map(tmp_path, small_building):
    written = write_building(small_building, tmp_path)
    assert (tmp_path / "floor0_map.yaml").exists() and (tmp_path / "floor1_rooms.json").exists()
    ds = small_building.dataset
    for f in range(2):
        back = from_ros_map(written["maps"][f], written["places"][f], floor=f)
        sim = ds.subset(ds.floor == f)
        assert len(back) == len(sim)
        np.testing.assert_array_equal(back.label, sim.label)
        both = (back.polar > 0) & (sim.polar > 0)
        assert (back.polar[both] == sim.polar[both]).mean() > 0.97
        assert ((sim.polar > 0) & (back.polar == 0)).mean() < 0.02
    loaded = Dataset.load(written["dataset"][0])
    np.testing.assert_array_equal(loaded.polar, ds.polar)
    assert loaded.metadata["seed"] == 11


def test_dataset_save_load_subset_masks(tmp_path, small_building):
    ds = small_building.dataset
    path = ds.save(tmp_path / "d")
    assert path.suffix == ".npz" and not list(tmp_path.glob(".tmp_*"))
    back = Dataset.load(path)
    for key in ("polar", "cartesian", "scan", "label", "floor", "x", "y", "theta", "room_id"):
        np.testing.assert_array_equal(getattr(back, key), getattr(ds, key))
    assert back.metadata["generator_version"] == ds.metadata["generator_version"]
    known = ds.subset(ds.known_mask())
    assert set(known.label.tolist()) == set(KNOWN_CLASSES)
    assert (ds.known_mask() ^ ds.novel_mask()).all()
    assert len(ds.subset(np.arange(3))) == 3
    with pytest.raises(ValueError, match="not a spnkit_dgsm dataset|cannot read"):
        np.savez(tmp_path / "other.npz", a=np.zeros(2))
        Dataset.load(tmp_path / "other.npz")


def test_default_dataset_is_cached(tmp_path, small_options):
    opts = {**small_options, "novel_rooms": [["kitchen"]]}
    a = default_dataset(cache_dir=tmp_path, floors=1, seed=5, **opts)
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1
    b = default_dataset(cache_dir=tmp_path, floors=1, seed=5, **opts)
    np.testing.assert_array_equal(a.polar, b.polar)
    default_dataset(cache_dir=tmp_path, floors=1, seed=6, **opts)
    assert len(list(tmp_path.glob("*.npz"))) == 2


def test_bad_options_are_rejected():
    with pytest.raises(TypeError, match="unknown simulate option"):
        simulate(floors=1, wall_colour="red")
    with pytest.raises(ValueError, match="novel room kind"):
        simulate(floors=1, novel_rooms=[["garage"]])


def test_quarter_turned_floor_is_consistent_with_its_map(tmp_path, small_options):
    from spnkit_dgsm.data import simulate_building

    opts = {**small_options, "novel_rooms": [["kitchen"]]}
    b = simulate_building(floors=1, seed=2, floor_turns=[1], **opts)
    ds = b.dataset
    # the corridor of an unturned floor runs east-west; turned by 90 degrees it runs north-south
    corr = ds.label == "corridor"
    assert np.ptp(ds.y[corr]) > 3 * np.ptp(ds.x[corr])
    written = write_building(b, tmp_path)
    back = from_ros_map(written["maps"][0], written["places"][0])
    both = (back.polar > 0) & (ds.polar > 0)
    assert (back.polar[both] == ds.polar[both]).mean() > 0.97
    # the final map knows more than the map at the time of each place, but mostly agrees
    assert np.median(np.abs(back.scan - ds.scan)) < 0.05


def test_floors_are_aligned_by_default_and_turned_on_request(small_options):
    from spnkit_dgsm.data import simulate_building

    aligned = simulate_building(floors=2, seed=4, **small_options).dataset
    turned = simulate_building(floors=2, seed=4, floor_turns="turned", **small_options).dataset
    assert aligned.metadata["parameters"]["floor_turns_deg"] == [0, 0]
    assert turned.metadata["parameters"]["floor_turns_deg"] == [0, 180]  # seed 4 turns floor 1
    a, t = (d.polar[d.floor == 0] for d in (aligned, turned))
    assert np.array_equal(a, t)  # the unturned floor is the aligned floor, bit for bit
    # floor 1 turned by 180 degrees: its map-frame grids are the aligned ones rolled by half
    # of the 56 angle bins
    a, t = (d.polar[d.floor == 1] for d in (aligned, turned))
    assert (np.roll(a, 28, axis=2) == t).mean() > 0.9 > (a == t).mean()
    with pytest.raises(ValueError, match="'aligned', 'turned'"):
        simulate_building(floors=2, seed=4, floor_turns="sideways", **small_options)
