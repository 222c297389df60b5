"""Additive smoothing: schedules, normalisation, and positive weights for unseen states."""

import math

import numpy as np
import pytest

from spnkit.learn import fit, normalize_segments, smoothing_at

from .conftest import compile_net, tiny_mixture


def test_schedules_by_hand():
    assert smoothing_at(0, 2.0, 0.5, "inverse") == 2.0
    assert smoothing_at(2, 2.0, 0.5, "inverse") == pytest.approx(1.0)
    assert smoothing_at(3, 2.0, 0.1, "exponential") == pytest.approx(2.0 * math.exp(-0.3))
    assert smoothing_at(50, 2.0, 1.0, "exponential", minimum=0.25) == 0.25
    assert smoothing_at(9, 2.0, 1.0, "none") == 2.0


def test_normalize_segments_by_hand():
    ptr = np.array([0, 2, 5, 6])
    c = np.array([1.0, 3.0, 0.0, 0.0, 0.0, 4.0])
    out = normalize_segments(c, ptr, 1.0)
    np.testing.assert_allclose(out, [2 / 6, 4 / 6, 1 / 3, 1 / 3, 1 / 3, 1.0])
    old = np.array([0.5, 0.5, 0.2, 0.3, 0.5, 1.0])
    out0 = normalize_segments(c, ptr, 0.0, old)
    np.testing.assert_allclose(out0, [0.25, 0.75, 0.2, 0.3, 0.5, 1.0])  # unreached keeps old


@pytest.mark.parametrize("method", ["hard_em", "soft_em"])
def test_smoothing_keeps_weights_positive_and_unseen_states_finite(rng, method):
    root = tiny_mixture(rng, n_comp=3, n_vars=3, k=3)
    X = rng.integers(0, 2, (60, 3)).astype(float)  # state 2 never seen
    unseen = np.array([[2.0, 2.0, 2.0]])
    smooth = compile_net(root)
    fit(smooth, X, method, max_iter=10, smoothing=0.5)
    assert smooth.weights.min() > 0
    assert np.isfinite(smooth.log_likelihood(unseen)).all()
    plain = compile_net(root)
    fit(plain, X, method, max_iter=10, smoothing=0.0)
    assert plain.weights.min() < 1e-6
    assert plain.log_likelihood(unseen)[0] < smooth.log_likelihood(unseen)[0] - 5


def test_history_records_decayed_smoothing(rng):
    net = compile_net(tiny_mixture(rng))
    X = rng.integers(0, 2, (20, 2)).astype(float)
    h = fit(net, X, "hard_em", max_iter=3, tol=0.0, smoothing=4.0, smoothing_decay=1.0)
    assert h.smoothing == pytest.approx([4.0, 2.0, 4.0 / 3])
