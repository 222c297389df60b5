"""SVM / one-class SVM / MLP pipelines end to end on the toy data set."""

from __future__ import annotations

import json

import numpy as np
import pytest

from spnkit_dgsm.baselines import (
    classification_rate,
    polar_spectrum,
    run_classification_baselines,
    run_novelty_baselines,
)


def split(ds, floor=3):
    return ds.subset(ds.floor != floor), ds.subset(ds.floor == floor)


def test_classification_rate_is_mean_per_class_recall():
    y = np.array(["a", "a", "a", "a", "b"])
    p = np.array(["a", "a", "a", "b", "a"])
    rate, recalls, cm = classification_rate(y, p, ["a", "b"])
    assert recalls == {"a": 0.75, "b": 0.0}
    assert rate == pytest.approx(0.375)
    assert cm.tolist() == [[3, 1], [1, 0]]


def test_classification_baselines_run_and_beat_chance(toy):
    train, test = split(toy)
    rows = run_classification_baselines(train, test, seed=0, quick=True)
    json.dumps(rows)  # the report stores rows as JSON
    got = {(r["method"], r["selection"]) for r in rows}
    assert ("SVM (geometric features)", "test_floor") in got
    assert ("SVM (geometric features)", "cv_train_floors") in got
    assert ("MLP (one-hot polar cells)", "fixed") in got
    assert ("MLP (rotation-invariant polar spectrum)", "fixed") in got
    assert ("mixture of naive Bayes (spnkit, soft EM)", "cv_train_floors") in got
    by = {(r["method"], r["selection"]): r for r in rows}
    test_sel = by[("SVM (geometric features)", "test_floor")]
    cv_sel = by[("SVM (geometric features)", "cv_train_floors")]
    # choosing on the test floor can only be at least as good on that floor
    assert test_sel["classification_rate"] >= cv_sel["classification_rate"] - 1e-12
    for r in rows:
        assert r["classification_rate"] > 0.5  # chance is 0.25 with four classes
        cm = np.asarray(r["confusion"])
        assert cm.shape == (4, 4) and cm.sum() == len(test)
        assert r["classes"] == ["corridor", "doorway", "small_office", "large_office"]
        assert r["note"]


def test_classification_ignores_samples_of_other_classes(toy, toy_novel):
    train, test = split(toy)
    mixed = type(test)(
        np.concatenate([test.polar, toy_novel.polar]),
        np.concatenate([test.cartesian, toy_novel.cartesian]),
        np.concatenate([test.scan, toy_novel.scan]),
        np.concatenate([test.label, toy_novel.label]),
        np.concatenate([test.floor, toy_novel.floor]),
    )
    rows = run_classification_baselines(train, mixed, seed=0, quick=True, methods=["svm_geometric"])
    assert all(np.asarray(r["confusion"]).sum() == len(test) for r in rows)


def test_novelty_baselines_separate_novel_rooms(toy, toy_novel):
    train, test = split(toy)
    rows = run_novelty_baselines(train, test, toy_novel, seed=0, quick=True)
    json.dumps(rows)
    ocsvm = [r for r in rows if r["method"].startswith("one-class SVM")]
    assert {r["selection"] for r in ocsvm} == {"test_floor", "cv_train_floors"}
    assert {r["method"] for r in rows} - {ocsvm[0]["method"]} == {
        "mixture of naive Bayes (spnkit, soft EM)"}
    aucs = {r["selection"]: r["auc"] for r in ocsvm}
    assert aucs["test_floor"] >= aucs["cv_train_floors"] - 1e-12
    for r in ocsvm:  # (log P(x) of the shallow mixture does not separate the toy discs)
        assert r["auc"] > 0.7
    for r in rows:
        assert len(r["known_scores"]) == len(test) and len(r["novel_scores"]) == len(toy_novel)
        assert r["fpr"][0] == 0 and r["tpr"][-1] == 1


def test_bad_inputs_are_rejected(toy):
    train, test = split(toy)
    with pytest.raises(ValueError, match="unknown classification baselines"):
        run_classification_baselines(train, test, methods=["nope"])
    with pytest.raises(TypeError, match="scan"):
        run_classification_baselines(object(), test)
    with pytest.raises(ValueError, match="novel_ds is empty"):
        run_novelty_baselines(train, test, test.subset(np.zeros(len(test), bool)))


def test_polar_spectrum_is_invariant_to_turning_the_robot():
    rng = np.random.default_rng(0)
    grids = rng.integers(0, 3, (4, 21, 56))
    turned = np.roll(grids, 9, axis=2)  # the robot turned by 9 angle bins
    assert np.allclose(polar_spectrum(grids), polar_spectrum(turned), atol=1e-4)
    assert not np.allclose(polar_spectrum(grids[:1]), polar_spectrum(grids[1:2]))
    # the zero-frequency term counts each state's cells in a ring
    spec = polar_spectrum(grids).reshape(4, 21, 29, 3)
    assert np.allclose(spec[:, :, 0, 2], (grids == 2).sum(axis=2))
