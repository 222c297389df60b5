"""The spnkit-built mixture of naive Bayes recovers a known mixture; its report rows."""

from __future__ import annotations

import numpy as np
import pytest

from spnkit_dgsm.baselines.nb_mixture import NBMixture, select_components

D, S, C, K = 20, 3, 2, 2


def _truth(seed: int = 0):
    rng = np.random.default_rng(seed)
    theta = rng.dirichlet(np.full(S, 0.4), size=(C, K, D))  # (class, component, cell, state)
    mix = np.array([[0.3, 0.7], [0.5, 0.5]])
    return theta, mix


def _sample(theta, mix, n, rng):
    y = rng.integers(0, C, n)
    z = (rng.random(n) > mix[y, 0]).astype(int)
    cdf = np.cumsum(theta[y, z], axis=-1)
    x = (rng.random((n, D, 1)) > cdf).sum(-1)
    return x, y


def _true_log_px_given_y(theta, mix, x, y):
    """Exact log P(x | y) of the generating mixture (independent of spnkit)."""
    lp = np.log(theta[y])  # (n, K, D, S)
    per = np.take_along_axis(lp, x[:, None, :, None].repeat(K, 1), -1)[..., 0].sum(-1)
    return np.logaddexp.reduce(per + np.log(mix[y]), axis=1)


@pytest.fixture(scope="module")
def mixture_data():
    theta, mix = _truth()
    rng = np.random.default_rng(1)
    return theta, mix, _sample(theta, mix, 2000, rng), _sample(theta, mix, 500, rng)


def test_recovers_a_known_mixture(mixture_data):
    theta, mix, (x, y), (xt, yt) = mixture_data
    names = np.array(["a", "b"])
    model = NBMixture(K, smoothing=0.01, max_iter=200, tol=1e-6, seed=0).fit(x, names[y])
    joint = model.class_log_likelihood(xt)
    learned = joint[np.arange(len(yt)), yt] - np.log(np.bincount(y) / len(y))[yt]
    truth = _true_log_px_given_y(theta, mix, xt, yt)
    # held-out log P(x | y) per sample matches the generating model's
    assert abs(learned.mean() - truth.mean()) < 0.15
    assert np.median(np.abs(learned - truth)) < 0.3
    # one component per class cannot: the truth is a real mixture
    one = NBMixture(1, smoothing=0.01, seed=0).fit(x, names[y]).class_log_likelihood(xt)
    assert (one[np.arange(len(yt)), yt] - np.log(np.bincount(y) / len(y))[yt]).mean() < \
        truth.mean() - 1.0
    # the class decision agrees with the Bayes decision of the true model
    bayes = np.argmax(np.stack([_true_log_px_given_y(theta, mix, xt, np.full(len(yt), c))
                                for c in range(C)], 1), 1)
    assert np.mean(model.predict(xt) == names[bayes]) > 0.97
    # log P(x) is the log-sum of the joint
    assert np.allclose(model.score_samples(xt), np.logaddexp.reduce(joint, axis=1))


def test_selection_picks_the_true_number_of_components_on_held_out_floor(mixture_data):
    theta, mix, (x, y), _ = mixture_data
    floors = np.arange(len(y)) % 2
    k, scores = select_components(x, np.array(["a", "b"])[y], floors, grid=(1, 2), seed=0,
                                  smoothing=0.01)
    assert set(scores) == {1, 2}
    assert k == 2 and scores[2] > scores[1]


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="n_components"):
        NBMixture(0)
    with pytest.raises(ValueError, match="at least 2 classes"):
        NBMixture(2).fit(np.zeros((4, 3), int), ["a"] * 4)
    with pytest.raises(ValueError, match="states"):
        NBMixture(2).fit(np.full((4, 3), 5), ["a", "b"] * 2)
