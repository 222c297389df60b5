"""Completion baselines: masks, never touching known cells, beating chance, registry."""

from __future__ import annotations

import json
from typing import ClassVar

import numpy as np
import pytest
from sklearn.impute import KNNImputer

from spnkit_dgsm.baselines import (
    KNNCompletion,
    ModeCompletion,
    apply_mask,
    check_completion,
    completion_baselines,
    make_edge_square_masks,
    make_view_masks,
    run_completion_baselines,
)


def test_view_masks_are_14_consecutive_bins_over_all_rings():
    m = make_view_masks(500, seed=3)
    assert m.shape == (500, 21, 56)
    assert np.all(m.sum(axis=(1, 2)) == 14 * 21)
    cols = m.any(axis=1)
    assert np.all(cols == m.all(axis=1))  # whole columns (all rings)
    starts = cols.argmax(axis=1)
    assert starts.min() == 0 and starts.max() == 41  # uniform in [0, 42), no wrap
    for row, s in zip(cols, starts):
        assert row[s : s + 14].all()
    assert np.array_equal(m, make_view_masks(500, seed=3))


def test_edge_square_masks_cover_a_quarter_and_touch_an_edge():
    m = make_edge_square_masks(200, seed=1)
    assert np.all(m.sum(axis=(1, 2)) == 18 * 18)  # 25% of 36 x 36
    for g in m:
        rows, cols = np.flatnonzero(g.any(axis=1)), np.flatnonzero(g.any(axis=0))
        assert len(rows) == 18 and len(cols) == 18  # one solid square
        assert rows[0] == 0 or cols[0] == 0 or rows[-1] == 35 or cols[-1] == 35


def test_mode_fills_with_the_per_cell_mode():
    train = np.array([[[0, 1]], [[2, 1]], [[2, 0]]])
    model = ModeCompletion().fit(train)
    out = model.complete(np.array([[[-1, -1]], [[1, -1]]]))
    assert out.tolist() == [[[2, 1]], [[1, 1]]]


def test_knn_matches_sklearn_knnimputer():
    rng = np.random.default_rng(0)
    train = rng.integers(0, 3, (120, 21, 56))
    test = rng.integers(0, 3, (15, 21, 56))
    masked = apply_mask(test, make_view_masks(15, seed=2))
    flat = masked.reshape(15, -1)
    one_hot = np.eye(3)[np.clip(flat, 0, 2)]
    one_hot[flat == -1] = np.nan
    for weights in ("uniform", "distance"):
        imputer = KNNImputer(n_neighbors=5, weights=weights)
        imputer.fit(np.eye(3)[train.reshape(120, -1)].reshape(120, -1))
        ref = imputer.transform(one_hot.reshape(15, -1)).reshape(15, -1, 3).argmax(axis=2)
        ref = np.where(flat == -1, ref, flat).reshape(test.shape)
        got = KNNCompletion(n_neighbors=5, weights=weights).fit(train).complete(masked)
        assert np.array_equal(got, ref)


@pytest.mark.parametrize("model", [ModeCompletion(), KNNCompletion(n_neighbors=3)])
def test_completion_never_touches_known_cells_and_beats_chance(toy, model):
    train, test = toy.subset(toy.floor != 3), toy.subset(toy.floor == 3)
    masks = make_view_masks(len(test), seed=0)
    masked = apply_mask(test.polar, masks)
    filled = model.fit(train.polar).complete(masked)
    check_completion(masked, filled)
    assert np.array_equal(filled[~masks], test.polar[~masks])
    accuracy = np.mean(filled[masks] == test.polar[masks])
    # chance: the best constant guess from the training data
    counts = np.bincount(train.polar.ravel(), minlength=3)
    assert accuracy > counts.max() / counts.sum() + 0.05


def test_check_completion_catches_a_changed_known_cell():
    masked = np.array([[0, -1, 2]], dtype=np.int8)
    with pytest.raises(ValueError, match="known"):
        check_completion(masked, np.array([[1, 1, 2]], dtype=np.int8))
    with pytest.raises(ValueError, match="masked cells"):
        check_completion(masked, np.array([[0, -1, 2]], dtype=np.int8))


def test_builtin_baselines_are_registered_through_the_hook():
    table = completion_baselines()
    assert {"mode", "knn"} <= set(table)
    assert table["mode"].plugin == "dgsm_baselines"
    assert set(table["knn"].representations) == {"polar", "cartesian"}


def test_run_completion_baselines_rows(toy):
    train, test = toy.subset(toy.floor != 3), toy.subset(toy.floor == 3)
    masks = make_view_masks(len(test), seed=0)
    rows = run_completion_baselines(train, test, masks, seed=0, methods=["mode", "knn"])
    json.dumps(rows)
    assert {r["method"] for r in rows} == {
        "mode (polar)",
        "mode (cartesian)",
        "knn (polar)",
        "knn (cartesian)",
    }
    for r in rows:
        assert r["n_test"] == len(test)
    # the polar mode row against the per-cell mode written out
    counts = np.stack([(train.polar == v).sum(axis=0) for v in range(3)])
    mode = np.broadcast_to(counts.argmax(axis=0), test.polar.shape)
    expect = np.mean(mode[masks] == test.polar[masks])
    assert next(r for r in rows if r["method"] == "mode (polar)")["accuracy"] == pytest.approx(expect)
    with pytest.raises(ValueError, match="masks"):
        run_completion_baselines(train, test, masks[:3])
    with pytest.raises(ValueError, match="unknown completion baselines"):
        run_completion_baselines(train, test, masks, methods=["nope"])


class _ConstantCompleter:
    """Fills every masked cell with one value; records the options it was built with."""

    built: ClassVar[list[dict]] = []

    def __init__(self, value: int = 1, seed: int = 0) -> None:
        self.value = value
        _ConstantCompleter.built.append({"value": value, "seed": seed})

    def fit(self, grids):
        return self

    def complete(self, grids):
        return np.where(grids == -1, self.value, grids).astype(np.int8)


class _ThirdPartyPlugin:
    from spnkit.hookspecs import hookimpl

    @staticmethod
    @hookimpl
    def spnkit_dgsm_register_completion_baselines(register):
        from spnkit_dgsm.baselines import CompletionBaseline

        register("constant", CompletionBaseline(_ConstantCompleter, ("polar",), "test", slow=True))


def test_third_party_baseline_through_the_hook_slow_skipped_by_default(toy):
    from spnkit.plugins import make_registry
    from spnkit_dgsm.baselines import plugin as builtin

    registry = make_registry(
        [("dgsm_baselines", builtin), ("third", _ThirdPartyPlugin())], load_entry_points=False
    )
    assert completion_baselines(registry)["constant"].plugin == "third"
    train, test = toy.subset(toy.floor != 3), toy.subset(toy.floor == 3)
    masks = make_view_masks(len(test), seed=0)
    rows = run_completion_baselines(train, test, masks, registry=registry)
    assert "constant (polar)" not in {r["method"] for r in rows}
    _ConstantCompleter.built.clear()
    rows = run_completion_baselines(
        train,
        test,
        masks,
        seed=7,
        registry=registry,
        include_slow=True,
        method_options={"constant": {"value": 2}},
    )
    row = {r["method"]: r for r in rows}["constant (polar)"]
    assert _ConstantCompleter.built == [{"value": 2, "seed": 7}]
    assert row["accuracy"] == pytest.approx(np.mean(test.polar[masks] == 2))
