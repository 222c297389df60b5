import pytest

from spnkit_dgsm.data import simulate_building

#: a small, quick building that still has every room kind the tests look at
SMALL_OPTIONS = {"small_offices": (1, 1), "large_offices": (1, 1), "place_step": 0.6,
                 "door_place_step": 0.3, "scan_step": 0.2, "laser_beams": 91,
                 "novel_rooms": [["kitchen", "elevator"], ["meeting_room"]]}


@pytest.fixture(scope="session")
def small_options():
    return dict(SMALL_OPTIONS)


@pytest.fixture(scope="session")
def small_building():
    return simulate_building(floors=2, seed=11, **SMALL_OPTIONS)
