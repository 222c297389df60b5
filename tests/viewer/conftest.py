"""Fixtures of the semantic-map tests: a tiny simulated floor and a small DGSM."""

import numpy as np
import pytest

from spnkit_dgsm import DGSM
from spnkit_dgsm.data import simulate

#: a small building: one office of each kind per floor, sparse places
SMALL = {"small_offices": (1, 1), "large_offices": (1, 1), "place_step": 0.6, "scan_step": 0.2,
         "laser_beams": 91}


@pytest.fixture(scope="session")
def small_model():
    ds = simulate(floors=2, seed=1, novel_rooms=[["kitchen"], ["elevator"]], **SMALL)
    known = ds.subset(ds.known_mask())
    return DGSM(max_iter=4, shared_views=True, refine_iter=1, seed=0).fit(known.polar, known.label)


@pytest.fixture(scope="session")
def model_file(small_model, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "small.spn"
    small_model.save(path)
    return path


@pytest.fixture(scope="session")
def floor_input():
    from spnkit_dgsm.semantic_map import from_simulation

    return from_simulation(seed=2, novel_rooms=[["kitchen"]], **SMALL)


@pytest.fixture(scope="session")
def small_map(small_model, floor_input):
    from spnkit_dgsm.semantic_map import MapOptions, build_semantic_map

    return build_semantic_map(small_model, floor_input,
                              MapOptions(smooth=3, completions=6, progress=False))


def rng_proba(n, c, seed=0):
    p = np.random.default_rng(seed).random((n, c))
    return p / p.sum(axis=1, keepdims=True)
