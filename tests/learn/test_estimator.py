"""SPNEstimator: scikit-learn conventions, density and class queries."""

import numpy as np
import pytest
from sklearn.base import clone

from spnkit import Indicator, Product, Sum
from spnkit.estimator import SPNEstimator

from . import naive
from .conftest import tiny_mixture, var_sum


def _class_root(rng):
    comps = [Product([Indicator(0, y, 2), var_sum(1, rng.dirichlet([1, 1])),
                      var_sum(2, rng.dirichlet([1, 1]))]) for y in (0, 1)]
    return Sum(comps, [0.5, 0.5])


def test_density_estimator_fit_score_sample(rng):
    root = tiny_mixture(rng, n_comp=2, n_vars=3)
    X = rng.integers(0, 2, (80, 3)).astype(float)
    est = SPNEstimator(root, method="soft_em", max_iter=5, smoothing=0.0)
    assert "SPNEstimator" in repr(est) and "soft_em" in repr(est)
    est.fit(X)
    ref = naive.log_likelihood(est.net_.to_ir(), X)
    np.testing.assert_allclose(est.score_samples(X), ref, rtol=1e-6)
    assert est.score(X) == pytest.approx(float(np.mean(ref)), rel=1e-6)
    assert est.history_.n_iter == 5
    S = est.sample(50, seed=0)
    assert S.shape == (50, 3) and set(np.unique(S)) <= {0, 1}


def test_params_roundtrip_and_clone_do_not_touch_the_structure(rng):
    root = tiny_mixture(rng)
    est = SPNEstimator(root, method="hard_em", max_iter=3)
    assert est.get_params()["method"] == "hard_em"
    est.set_params(method="soft_em", max_iter=2)
    assert est.method == "soft_em" and est.max_iter == 2
    est.fit(rng.integers(0, 2, (30, 2)).astype(float))
    c = clone(est)
    assert not hasattr(c, "net_") and c.get_params()["max_iter"] == 2
    np.testing.assert_allclose(root.weights, tiny_mixture(np.random.default_rng(12345)).weights)


def test_classifier_predict_proba_equals_brute_force_posterior(rng):
    root = _class_root(rng)
    F = rng.integers(0, 2, (100, 2)).astype(float)
    y = np.where(F[:, 0] == 1, "b", "a")
    est = SPNEstimator(root, method="soft_em", class_var=0, max_iter=20, smoothing=0.1)
    est.fit(F, y)
    assert list(est.classes_) == ["a", "b"]
    P = est.predict_proba(F[:10])
    ir = est.net_.to_ir()
    for i in range(10):
        joint = [np.exp(naive.log_likelihood(ir, [[k, *F[i]]])[0]) for k in (0, 1)]
        np.testing.assert_allclose(P[i], np.array(joint) / sum(joint), rtol=1e-5)
    assert np.mean(est.predict(F) == y) > 0.9
    Xs, ys = est.sample(20, seed=1)
    assert Xs.shape == (20, 2) and set(ys) <= {"a", "b"}


def test_estimator_errors(rng):
    est = SPNEstimator(tiny_mixture(rng))
    with pytest.raises(ValueError, match="not fitted"):
        est.score_samples(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="structure"):
        SPNEstimator().fit(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="class_var"):
        est.fit(np.zeros((2, 2)), [0, 1])
    with pytest.raises(ValueError, match="predict_proba"):
        est.fit(np.zeros((2, 2))).predict_proba(np.zeros((2, 2)))


def test_config_with_class_sum_root_gives_a_classifier(rng):
    config = {
        "variables": {"pixels": {"count": 4, "states": 2}},
        "blocks": [{"name": "img", "over": "pixels", "per_class": True,
                    "generator": {"kind": "dense", "mixtures": 2}}],
        "root": {"kind": "class_sum", "var": "y", "classes": ["a", "b"]},
    }
    y = rng.integers(0, 2, 200)
    F = (rng.random((200, 4)) < np.where(y[:, None] == 1, 0.85, 0.15)).astype(float)
    est = SPNEstimator(config, method="soft_em", seed=0, max_iter=15, smoothing=0.1)
    est.fit(F, y)
    assert est.class_var_ == 4 and list(est.classes_) == [0, 1]
    assert np.mean(est.predict(F) == y) > 0.9
    P = est.predict_proba(F[:5])
    np.testing.assert_allclose(P.sum(axis=1), 1.0)
