"""DGSM training options: hybrid objective, augmentation, completion methods, sklearn API."""

from __future__ import annotations

import numpy as np
import pytest

from spnkit_dgsm import DGSM
from spnkit_dgsm.model import _augment, _validation_rows

from .conftest import SMALL


def _hard_toy(seed: int, n: int = 16):
    """Two classes that differ only in 3 cells of an otherwise shared noisy pattern."""
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 3, (21, 56))
    grids, labels = [], []
    for i in range(2 * n):
        g = np.where(rng.random((21, 56)) < 0.35, rng.integers(0, 3, (21, 56)), base)
        c = i % 2
        g[0, :3] = 2 * c  # the class signature, noisy
        g[0, :3] = np.where(rng.random(3) < 0.2, 2 - g[0, :3], g[0, :3])
        grids.append(g)
        labels.append(["corridor", "doorway"][c])
    return np.stack(grids), np.array(labels)


def test_hybrid_stage_starts_from_em_and_keeps_the_best_held_out_weights():
    from spnkit.learn.gradient import hybrid_objective

    X, y = _hard_toy(0)
    pairs = np.arange(len(y)) // 2  # one place of each class: held-out groups stay balanced
    kw = dict(SMALL, max_iter=4, refine_iter=1, seed=0, shared_views=True)
    gen = DGSM(**kw).fit(X, y)
    same = DGSM(objective="generative", **kw).fit(X, y)  # EM is deterministic given the seed
    np.testing.assert_array_equal(same.network_.weights, gen.network_.weights)
    hyb = DGSM(objective="hybrid", discriminative_weight=5.0, hybrid_epochs=4, learning_rate=0.02,
               batch_size=16, patience=4, **kw).fit(X, y, groups=pairs)
    val = _validation_rows(len(y), 0.25, pairs, 0)
    yi = np.array([gen.classes_.index(c) for c in y], dtype=float)
    rows = gen._rows(X[val], yi[val])
    # the first validation score is the held-out class-balanced log P(y | x) of the EM
    # solution fitted without the held-out rows (they stay out of EM too; balanced classes:
    # the root's EM weights are the training shares, as fit sets them)
    gen = DGSM(**kw).fit(X[~val], y[~val])
    assert hyb.train_info_["n_epochs"] >= 1
    assert len(hyb.hybrid_history_) == hyb.train_info_["n_epochs"] + 1
    start = hybrid_objective(gen.network_, rows, gen.class_var_, 1.0, generative=False)
    assert hyb.hybrid_history_[0] == pytest.approx(start, rel=1e-6)


def test_validation_rows_are_whole_groups_or_runs_of_consecutive_places():
    groups = np.repeat([0, 1, 2, 3], 50)
    val = _validation_rows(200, 0.25, groups, seed=0)
    held = np.unique(groups[val])
    assert len(held) == 1 and np.all(val == (groups == held[0]))
    val = _validation_rows(4000, 0.25, None, seed=0)
    assert val.mean() == 0.25  # every 4th run of 40
    starts = np.flatnonzero(np.diff(val.astype(int)) == 1) + 1
    assert all(val[s:s + 40].all() for s in starts)  # runs of 40 consecutive rows
    with pytest.raises(ValueError, match="validation_fraction"):
        _validation_rows(10, 1.5, None, 0)


def test_rotation_augmentation_adds_cyclic_shifts_of_the_angle_axis():
    g = np.arange(2 * 21 * 56).reshape(2, 21, 56) % 3
    y = np.array([0.0, 1.0])
    a, ya = _augment(g, y, (28, -1))
    assert a.shape == (6, 21, 56) and list(ya) == [0, 1, 0, 1, 0, 1]
    assert np.array_equal(a[2, :, 28], g[0, :, 0]) and np.array_equal(a[5, :, 0], g[1, :, 1])


def test_mirror_augmentation_reflects_the_angle_axis():
    g = np.zeros((1, 21, 56), dtype=np.int64)
    g[0, 3, 5] = 2  # one occupied cell at ring 3, angle bin 5 (-180 + 5 * 6.43 degrees)
    a, ya = _augment(g, np.array([1.0]), (28,), mirror=True)
    assert a.shape == (4, 21, 56) and list(ya) == [1, 1, 1, 1]
    # rows: original, 180-degree turn, and the mirror image (angle -> -angle) of each
    expect = [(3, 5), (3, 33), (3, 50), (3, 22)]
    assert [tuple(np.argwhere(x == 2)[0]) for x in a] == expect


def test_completion_methods_agree_with_their_definitions(small_model, toy_data):
    _, (Xt, _) = toy_data
    masked = Xt[:3].copy()
    masked[:, :, 20:34] = -1
    marg = small_model.cell_marginals(masked)
    by_marg = small_model.complete(masked, method="marginals")
    hole = masked < 0
    np.testing.assert_array_equal(by_marg[hole], marg.argmax(-1)[hole])
    np.testing.assert_array_equal(by_marg[~hole], Xt[:3][~hole])
    mpe = small_model.complete(masked, method="mpe")
    np.testing.assert_array_equal(mpe, small_model.complete(masked, method="max"))
    mm = small_model.complete(masked, method="marginal_map")
    np.testing.assert_array_equal(mm, small_model.complete(masked, method="sum"))
    with pytest.raises(ValueError, match="marginals"):
        small_model.complete(masked, method="median")


def test_dgsm_is_a_scikit_learn_classifier(small_model, toy_data):
    from sklearn.base import clone, is_classifier

    assert is_classifier(small_model)
    c = clone(small_model)
    assert c.get_params() == small_model.get_params() and not hasattr(c, "network_")
    _, (Xt, yt) = toy_data
    assert small_model.score(Xt, yt) == np.mean(small_model.predict(Xt) == yt)
