"""The authors' configuration (DGSM.paper) and the metrics module."""

from __future__ import annotations

import numpy as np
import pytest

from spnkit_dgsm import DGSM
from spnkit_dgsm.metrics import accuracy, auc, classification_rate, mean_per_class_recall, roc
from spnkit_dgsm.paper import PAPER_PARAMS

from .conftest import SMALL


def test_paper_model_trains_with_hard_em_only_and_stops_at_the_authors_tolerance(toy_data):
    (x, y), _ = toy_data
    model = DGSM.paper(seed=3, **SMALL).set_params(max_iter=8)
    params = model.get_params()
    assert {k: params[k] for k in PAPER_PARAMS} == {**PAPER_PARAMS, "max_iter": 8}
    model.fit(x, y)
    h = np.asarray(model.history_)
    assert len(h) - 1 == model.n_hard_iter_  # no soft-EM refinement
    assert model.n_hard_iter_ == model.max_iter or abs(h[-1] - h[-2]) < 0.05
    # classification is argmax_y log P(x | y) + log P(y)
    joint = model.class_log_likelihood(x)
    assert np.array_equal(model.predict(x), np.asarray(model.classes_)[joint.argmax(1)])


def test_rates_and_auc_against_hand_computed_values():
    y = np.array(["a", "a", "a", "a", "b"])
    p = np.array(["a", "a", "a", "b", "a"])
    assert accuracy(y, p) == pytest.approx(3 / 5)
    assert mean_per_class_recall(y, p) == pytest.approx((3 / 4 + 0) / 2)
    rate, recalls, cm = classification_rate(y, p, ["a", "b", "c"])
    assert rate == pytest.approx(0.375) and set(recalls) == {"a", "b"}
    assert cm.tolist() == [[3, 1, 0], [1, 0, 0], [0, 0, 0]]
    # known 3, 1; novel 2, 1: pairs (3>2), (3>1), (1<2), (1=1 -> 1/2) -> 2.5 / 4
    assert auc([3, 1], [2, 1]) == pytest.approx(0.625)
    assert roc([3, 1], [2, 1])["auc"] == pytest.approx(0.625)
    with pytest.raises(ValueError, match="known and novel"):
        auc([1.0], [])
