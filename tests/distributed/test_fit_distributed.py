"""Distributed EM equals single-machine EM; sample counts are checked per iteration."""

import threading

import numpy as np
import pytest
from _dask_helpers import da, mixture_data, mixture_net

from spnkit.distributed import fit as dfit
from spnkit.distributed import fit_distributed
from spnkit.learn import _netops

HARD = {"method": "hard_em", "max_iter": 6, "tol": 0.0, "init": "random", "seed": 3,
        "initial_count": 20.0, "accumulate": True, "smoothing": 1.0, "smoothing_decay": 0.5}
SOFT = {"method": "soft_em", "max_iter": 6, "tol": 0.0, "init": "random", "seed": 3,
        "smoothing": 0.1}


@pytest.mark.parametrize("opts", [HARD, SOFT], ids=["hard_em", "soft_em"])
def test_dask_array_training_equals_single_machine(client, opts):
    X = mixture_data()
    ref, got = mixture_net(), mixture_net()
    h_ref = ref.fit(X, **opts)
    h_got = got.fit(da.from_array(X, chunks=(70, -1)), client=client, **opts)
    np.testing.assert_allclose(got.weights, ref.weights, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(list(h_got), list(h_ref), rtol=1e-10)
    assert h_got.n_iter == h_ref.n_iter == 6
    # training moved the weights (the test could fail if nothing happened)
    assert not np.allclose(ref.weights, mixture_net().weights)


def test_soft_em_with_leaf_learning_equals_single_machine(client):
    X = mixture_data(missing=0.0)
    opts = dict(SOFT, learn_leaves=True)
    ref, got = mixture_net(categorical=True), mixture_net(categorical=True)
    ref.fit(X, **opts)
    fit_distributed(got, da.from_array(X, chunks=(100, -1)), client, **opts)
    np.testing.assert_allclose(got.weights, ref.weights, rtol=1e-10, atol=1e-12)
    pr, pg = _netops.get_params(ref), _netops.get_params(got)
    assert any(k.startswith("leaf.categorical") for k in pr)
    assert not np.allclose(pr["leaf.categorical.probs"],
                           _netops.get_params(mixture_net(categorical=True))[
                               "leaf.categorical.probs"])
    for key in pr:
        np.testing.assert_allclose(pg[key], pr[key], rtol=1e-10, atol=1e-12)


def test_npy_files_and_dask_bag_equal_single_machine(client, tmp_path):
    import dask.bag as db

    X = mixture_data()
    paths = []
    for i, part in enumerate(np.array_split(X, 3)):
        paths.append(tmp_path / f"chunk{i}.npy")
        np.save(paths[-1], part)
    ref = mixture_net()
    ref.fit(X, **HARD)
    from_files = mixture_net()
    fit_distributed(from_files, paths, client, **HARD)
    np.testing.assert_allclose(from_files.weights, ref.weights, rtol=1e-10, atol=1e-12)
    bag = db.from_sequence(np.array_split(X, 5), npartitions=2)
    from_bag = mixture_net()
    fit_distributed(from_bag, bag, client, **HARD)
    np.testing.assert_allclose(from_bag.weights, ref.weights, rtol=1e-10, atol=1e-12)


_REAL_CHUNK_STATS = dfit._chunk_stats
_DROPS = {"left": 0}
_DROPS_LOCK = threading.Lock()


def _dropping_chunk_stats(*args):
    """A chunk E step that loses its result while ``_DROPS["left"] > 0`` (a lost chunk).

    Module-level state: the in-process workers resolve this function by reference,
    so they share the counter with the test.
    """
    with _DROPS_LOCK:
        drop = _DROPS["left"] > 0
        _DROPS["left"] -= drop
    return (None, [0.0]) if drop else _REAL_CHUNK_STATS(*args)


def _dropping(drops):
    _DROPS["left"] = drops
    return _dropping_chunk_stats


def test_lost_chunk_makes_the_iteration_retry(client, monkeypatch):
    X = mixture_data()
    monkeypatch.setattr(dfit, "_chunk_stats", _dropping(1))
    ref, got = mixture_net(), mixture_net()
    opts = dict(HARD, max_iter=2)
    ref.fit(X, **opts)
    engine = dfit.ClusterStats(client, got, da.from_array(X, chunks=(100, -1)), retries=1)
    got.fit(X, client=engine, **opts)
    np.testing.assert_allclose(got.weights, ref.weights, rtol=1e-10, atol=1e-12)
    assert [t["attempts"] for t in engine.timings][:1] == [2]
    assert engine.n == len(X) and engine.rows == [100, 100, 100]


def test_persistently_lost_chunk_fails_loudly(client, monkeypatch):
    X = mixture_data()
    monkeypatch.setattr(dfit, "_chunk_stats", _dropping(10))
    with pytest.raises(dfit.IncompleteStatistics, match=r"cover 0 rows, expected 300"):
        fit_distributed(mixture_net(), da.from_array(X, chunks=(100, -1)), client,
                        retries=1, **HARD)


def test_bad_inputs_name_what_was_expected(client):
    net = mixture_net()
    with pytest.raises(ValueError, match="expected 5 columns"):
        fit_distributed(net, da.zeros((10, 4), chunks=(5, -1)), client)
    with pytest.raises(TypeError, match="Dask array chunked by rows"):
        fit_distributed(net, np.zeros((10, 5)), client)
    with pytest.raises(ValueError, match="method='gradient'"):
        net.fit(da.zeros((10, 5), chunks=(5, -1)), method="gradient", client=client)
    with pytest.raises(TypeError, match="distributed.Client"):
        fit_distributed(net, da.zeros((10, 5), chunks=(5, -1)), object())
