"""Batches longer than ROWS_PER_CALL: results are merged across calls, draws unchanged."""

import numpy as np
import pytest

import spnkit as sk
from spnkit import queries
from spnkit.learn import e_step
from spnkit.testing import random_evidence, random_spn

from .conftest import QUERIES as BASE_QUERIES

QUERIES = {
    **BASE_QUERIES,
    "soft e_step": lambda net, X: e_step(net, X, learn_leaves=True).edge_counts,
    "hard e_step": lambda net, X: e_step(net, X, hard=True).edge_counts,
}


@pytest.fixture(scope="module")
def net_and_data():
    rng = np.random.default_rng(5)
    root = random_spn(rng, num_vars=6, depth=3)
    return sk.compile(root), random_evidence(root, rng, 50, p_missing=0.3)


@pytest.mark.parametrize("name", sorted(QUERIES))
def test_split_calls_equal_one_call(net_and_data, monkeypatch, name):
    net, X = net_and_data
    whole = QUERIES[name](net, X)
    monkeypatch.setattr(queries, "ROWS_PER_CALL", 7)
    split = QUERIES[name](net, X)
    if name.endswith(("counts", "e_step")):
        # sums over rows: the order of additions differs
        np.testing.assert_allclose(split, whole, rtol=1e-12, atol=1e-12)
    else:
        np.testing.assert_array_equal(split, whole)
