"""Parallel data pipeline: items -> one .npz per item -> a Dask array for training."""

import dask.bag as db
import numpy as np
import pytest
from _dask_helpers import mixture_net

from spnkit.distributed import fit_distributed, map_to_npz, npz_array


def rows_of(seed):
    """A stand-in for 'one map or log -> its grids': deterministic rows from a seed."""
    rng = np.random.default_rng(seed)
    n = 20 + seed
    return {"X": rng.integers(0, 3, (n, 5)).astype(np.int8), "y": np.full(n, seed)}


def test_items_and_bags_become_npz_files_in_order(client, tmp_path):
    paths = map_to_npz([3, 1, 2], rows_of, tmp_path / "a", client=client)
    assert [p.rsplit("/", 1)[1] for p in paths] == ["part-00000.npz", "part-00001.npz",
                                                     "part-00002.npz"]
    for p, seed in zip(paths, [3, 1, 2]):
        with np.load(p) as z:
            np.testing.assert_array_equal(z["X"], rows_of(seed)["X"])
            np.testing.assert_array_equal(z["y"], rows_of(seed)["y"])
    assert not list((tmp_path / "a").glob("*.tmp"))  # atomic writes leave no temp files
    bag_paths = map_to_npz(db.from_sequence([3, 1, 2], npartitions=2), rows_of, tmp_path / "b",
                           client=client)
    assert len(bag_paths) == 3
    X = npz_array(bag_paths, "X")
    assert X.shape == (66, 5) and X.numblocks == (3, 1)
    np.testing.assert_array_equal(X.compute(), np.concatenate([rows_of(s)["X"] for s in (3, 1, 2)]))


def test_npz_data_trains_like_the_concatenated_array(client, tmp_path):
    paths = map_to_npz([3, 1, 2], rows_of, tmp_path, client=client)
    X = np.concatenate([rows_of(s)["X"] for s in (3, 1, 2)])
    opts = {"method": "soft_em", "max_iter": 3, "init": "random", "seed": 0, "tol": 0.0}
    ref, got = mixture_net(), mixture_net()
    ref.fit(X, **opts)
    fit_distributed(got, npz_array(paths, "X"), client, **opts)
    np.testing.assert_allclose(got.weights, ref.weights, rtol=1e-10, atol=1e-12)


def test_pipeline_errors(tmp_path):
    with pytest.raises(TypeError, match="dict of arrays"):
        map_to_npz([1], lambda i: [i], tmp_path)
    paths = map_to_npz([1], rows_of, tmp_path)
    with pytest.raises(KeyError, match="no array 'Z'"):
        npz_array(paths, "Z")
    with pytest.raises(ValueError, match="at least one"):
        npz_array([], "X")
