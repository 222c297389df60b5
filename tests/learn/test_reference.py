"""The IR references agree with each other (so they can serve as truth)."""

import numpy as np

from . import naive
from .conftest import shared_dag, tiny_mixture


def test_best_tree_enumeration_equals_max_downward_pass(rng):
    root = shared_dag(rng)
    X = np.column_stack([rng.integers(0, 2, 30), rng.integers(0, 2, 30), rng.integers(0, 3, 30)])
    X = X.astype(float)
    X[::4, 1] = -1
    a = naive.best_tree_counts(root, X)
    b = naive.hard_counts(root, X, upward="max", weighted=True)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_finite_difference_counts_equal_edge_posteriors(rng):
    root = tiny_mixture(rng, 3, 2)
    X = rng.integers(0, 2, (6, 2)).astype(float)
    fd = naive.expected_counts_fd(root, X)
    for s in naive.sum_nodes(root):
        post = sum(naive.edge_posteriors(root, x)[id(s)] for x in X)
        np.testing.assert_allclose(fd[id(s)], post, rtol=1e-6, atol=1e-8)
