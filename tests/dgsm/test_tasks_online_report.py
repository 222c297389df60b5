"""DGSM task plugins, the online tracker and the report writer on small inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spnkit.plugins import get_registry
from spnkit_dgsm.data import Dataset, GridMap, polar_from_map
from spnkit_dgsm.data.mapping import cast_rays
from spnkit_dgsm.online import PlaceTracker

from .conftest import CLASSES, SMALL, toy_grid


@pytest.fixture(scope="module")
def tasks():
    return get_registry().tasks


def test_dgsm_tasks_are_registered_through_the_plugin_hook(tasks):
    for name in ("classify", "novelty", "generate", "complete", "baselines"):
        assert f"dgsm.{name}" in tasks


def test_classify_task_posteriors_and_entropy(tasks, small_model, toy_data):
    _, (Xt, _yt) = toy_data
    out = tasks["dgsm.classify"](small_model, Xt)
    np.testing.assert_allclose(out["proba"].sum(axis=1), 1.0, atol=1e-9)
    assert np.all(out["entropy"] >= -1e-12) and np.all(out["entropy"] <= math.log(4) + 1e-9)
    assert np.array_equal(out["label"], small_model.predict(Xt))


def test_novelty_task_threshold_from_training_and_auc(tasks, small_model, toy_data):
    _, (Xt, _) = toy_data
    rng = np.random.default_rng(4)
    novel = np.stack([toy_grid("novel", rng) for _ in range(8)])
    from spnkit_dgsm.tasks import novelty

    out = novelty(small_model, Xt, novel, quantile=0.1)
    assert out["threshold"] == pytest.approx(np.quantile(small_model.train_log_likelihood_, 0.1))
    assert out["auc"] > 0.8
    with pytest.raises(Exception, match="quantile"):
        tasks["dgsm.novelty"](small_model, Xt, quantile=2.0)


def test_generate_task_gives_prototypes_and_conditional_samples(tasks, small_model):
    out = tasks["dgsm.generate"](small_model, None, samples=3, seed=1)
    assert set(out["mpe"]) == set(CLASSES)
    for c in CLASSES:
        assert out["samples"][c].shape == (3, 21, 56)
        assert set(np.unique(out["samples"][c])) <= {0, 1, 2}


def test_complete_task_accuracy_and_uncertainty(tasks, small_model, toy_data):
    _, (Xt, _) = toy_data
    out = tasks["dgsm.complete"](small_model, Xt[:6], seed=2)
    masks = out["masks"]
    assert masks.sum(axis=(1, 2)).tolist() == [14 * 21] * 6
    assert np.array_equal(out["filled"][~masks], Xt[:6][~masks])
    expect = np.mean(out["filled"][masks] == Xt[:6][masks])
    assert out["accuracy"] == pytest.approx(expect)
    assert np.all(out["uncertainty"][~masks] == 0)
    # independent truth: 1 - P(x_v = filled | observed) from two likelihood queries
    masked = Xt[:1].astype(np.int64).copy()
    masked[masks[:1]] = -1
    base = small_model.score_samples(masked)[0]
    for r, a in list(zip(*np.nonzero(masks[0])))[::97]:
        probe = masked.copy()
        probe[0, r, a] = out["filled"][0, r, a]
        p_chosen = np.exp(small_model.score_samples(probe)[0] - base)
        assert out["uncertainty"][0, r, a] == pytest.approx(1 - p_chosen, abs=1e-5)


def _square_room(size_m: float = 6.0, res: float = 0.05) -> GridMap:
    n = int(size_m / res)
    state = np.ones((n, n), dtype=np.int8)
    state[:3, :] = state[-3:, :] = 2
    state[:, :3] = state[:, -3:] = 2
    return GridMap(state, res, (0.0, 0.0, 0.0))


def test_place_tracker_builds_the_map_and_classifies_online(small_model):
    truth = _square_room()
    tracker = PlaceTracker(small_model, resolution=0.05, size=(6.0, 6.0), origin=(0.0, 0.0))
    angles = np.deg2rad(np.linspace(-90, 90, 181))
    for theta in np.deg2rad([0, 90, 180, 270]):  # turn on the spot: a full 360 view
        pose = (3.0, 3.0, theta)
        est = tracker.step(cast_rays(truth, pose, angles, 10.0), angles, pose)
    np.testing.assert_allclose(est.proba.sum(), 1.0, atol=1e-9)
    assert est.label in CLASSES and np.isfinite(est.log_likelihood)
    expected = polar_from_map(truth, x=3.0, y=3.0)
    assert np.mean(est.polar == expected) > 0.9
    filled = tracker.complete()
    assert np.array_equal(filled[est.polar != 0], est.polar[est.polar != 0])


def test_protocol_and_report_on_a_tiny_two_floor_set(tmp_path):
    from spnkit_dgsm.experiment import ProtocolOptions, run_protocol, run_turned_frames
    from spnkit_dgsm.report import DCGAN_MISSING, DCGAN_NOT_ASKED, dcgan_installed, write_report

    rng = np.random.default_rng(0)
    grids, labels, floors = [], [], []
    for floor in (0, 1):
        for c in (*CLASSES, "kitchen"):
            for _ in range(6):
                grids.append(toy_grid("novel" if c == "kitchen" else c, rng))
                labels.append(c)
                floors.append(floor)
    ds = Dataset(np.stack(grids), label=labels, floor=floors)
    small = {**SMALL, "shared_views": True, "max_iter": 3, "refine_iter": 1}
    opts = ProtocolOptions(baselines=False, progress=False, model_params=small,
                           paper_params={**SMALL, "max_iter": 1}, turned_folds=1)
    summary = run_protocol(ds, opts)
    assert len(summary["folds"]) == 2
    # the plain rate is the fraction correct of each fold's confusion matrix
    for key, fold_key in (("DGSM", None), ("DGSM (paper settings)", "paper")):
        cms = [np.asarray((f[fold_key] if fold_key else f)["confusion"]) for f in summary["folds"]]
        assert summary["classification_accuracy"][key][2] == pytest.approx(
            [np.trace(c) / c.sum() for c in cms])
    # turned frames: floor 1 seen turned by 180 degrees (a roll of half the angle bins)
    turned = Dataset(np.where(np.asarray(floors)[:, None, None] == 1,
                              np.roll(np.stack(grids), 28, axis=2), np.stack(grids)),
                     label=labels, floor=floors)
    summary["turned"] = run_turned_frames(turned, opts)
    assert summary["turned"]["floors"] == [0]
    path = write_report(summary, tmp_path / "report", {"data": "toy"})
    text = path.read_text()
    sections = {part.split("\n", 1)[0]: {
        line.split(" | ")[0][2:]: line.split(" | ") for line in part.splitlines()
        if line.startswith("| ")} for part in text.split("\n## ")}
    cls, nov = sections["Semantic place classification"], sections["Novelty detection"]
    cmp_ = sections["Completion of a masked 90-degree view"]
    assert "Turned frames (robustness)" in sections
    # next to each turned rate: the same method on the aligned fold with the same test floor
    aligned_fold0 = 100 * summary["classification"]["DGSM"][2][0]
    assert sections["Turned frames (robustness)"]["DGSM"][2] == f"{aligned_fold0:.1f} ± 0.0"
    assert cls["DGSM (paper settings)"][3] == "92.7 ± 6.2"
    assert cls["DGSM (paper settings)"][4].startswith("paper")
    assert cls["DGSM"][3] == "" and cls["DGSM"][4] == "dev buildings (simulator seeds 1-5)"
    assert nov["DGSM (paper settings)"][3] == "0.81" and cmp_["DGSM (MPE, as in the paper)"][3] == "77.14 ± 1"
    # paper rows this run did not make still show the paper's numbers
    assert cls["SVM (geometric features) (not run)"][3] == "85.9 ± 5.4"
    assert nov["one-class SVM (not run)"][3] == "0.76"
    dcgan = DCGAN_NOT_ASKED if dcgan_installed() else DCGAN_MISSING
    assert cmp_[dcgan][3] == "75.84 ± 1.5 (edge-square mask)"
    for fig in ("confusion.png", "roc.png", "generated.png", "completions.png", "training.png"):
        assert (tmp_path / "report" / fig).stat().st_size > 1000
    assert (tmp_path / "report" / "report.html").exists()
