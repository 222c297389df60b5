"""Stopping, callbacks, progress, and clear errors for bad input."""

import numpy as np
import pytest

from spnkit.learn import EarlyStopping, fit

from .conftest import compile_net, tiny_mixture


@pytest.fixture
def setup(rng):
    root = tiny_mixture(rng, n_comp=2, n_vars=3, k=3)
    X = rng.integers(0, 3, (50, 3)).astype(float)
    return root, X


def test_history_starts_at_initial_likelihood_and_stops_on_tol(setup):
    root, X = setup
    net = compile_net(root)
    ll0 = float(np.mean(net.log_likelihood(X)))
    h = fit(net, X, "soft_em", max_iter=500, tol=1e-3, smoothing=0.0)
    assert h[0] == pytest.approx(ll0, rel=1e-6)
    assert h.converged and h.stopped_by == "tol"
    assert abs(h[-1] - h[-2]) < 1e-3
    assert len(h) == h.n_iter + 1 and len(h.times) == h.n_iter


def test_max_iter_zero_only_evaluates(setup):
    root, X = setup
    net = compile_net(root)
    w = net.weights.copy()
    h = fit(net, X, "hard_em", max_iter=0)
    assert len(h) == 1 and h.n_iter == 0
    np.testing.assert_array_equal(net.weights, w)


def test_callback_returning_true_stops(setup):
    root, X = setup
    seen = []

    def cb(info):
        seen.append(info.iteration)
        return info.iteration >= 2

    h = fit(compile_net(root), X, "soft_em", max_iter=50, tol=0.0, callbacks=[cb])
    assert seen == [1, 2] and h.stopped_by == "callback" and h.n_iter == 2


def test_early_stopping_restores_best_validation_weights(setup, rng):
    root, X = setup
    X_val = rng.integers(0, 3, (30, 3)).astype(float)
    es = EarlyStopping(X_val, patience=2)
    net = compile_net(root)
    fit(net, X, "soft_em", max_iter=200, tol=0.0, smoothing=0.0, callbacks=[es])
    assert np.mean(net.log_likelihood(X_val)) == pytest.approx(es.best)


def test_init_random_is_reproducible_with_seed(setup):
    root, X = setup
    a, b, c = compile_net(root), compile_net(root), compile_net(root)
    for net, seed in ((a, 5), (b, 5), (c, 6)):
        fit(net, X, "hard_em", max_iter=0, init="random", seed=seed)
    np.testing.assert_array_equal(a.weights, b.weights)
    assert not np.allclose(a.weights, c.weights)
    u = compile_net(root)
    fit(u, X, "hard_em", max_iter=0, init="uniform")
    assert len(np.unique(np.round(u.weights, 12))) <= 3  # 1/2 and 1/3 only


def test_verbose_progress_bar_runs(setup, capsys):
    root, X = setup
    fit(compile_net(root), X, "soft_em", max_iter=2, verbose=True)
    assert "fit soft_em" in capsys.readouterr().err


@pytest.mark.parametrize("method", ["hard_em", "soft_em", "gradient"])
def test_bad_data_gives_clear_errors(setup, method):
    root, X = setup
    net = compile_net(root)
    with pytest.raises(ValueError, match="0 rows|no rows"):
        fit(net, X[:0], method)
    with pytest.raises(ValueError, match="3 columns"):
        fit(net, X[:, :2], method)
    bad = X.copy()
    bad[4, 1] = 7  # state out of range for a 3-state variable
    with pytest.raises(ValueError, match="state|range"):
        fit(net, bad, method, max_iter=1)


def test_bad_options_give_clear_errors(setup):
    root, X = setup
    net = compile_net(root)
    with pytest.raises(ValueError, match="method"):
        fit(net, X, "newton")
    with pytest.raises(ValueError, match="smoothing"):
        fit(net, X, "soft_em", smoothing=-1.0)
    with pytest.raises(ValueError, match="upward"):
        fit(net, X, "hard_em", upward="mean")
    with pytest.raises(ValueError, match="init"):
        fit(net, X, "hard_em", init="zeros")
    with pytest.raises(ValueError, match="class_var"):
        fit(net, X, "gradient", objective="discriminative")
    with pytest.raises(ValueError, match="max_iter"):
        fit(net, X, "soft_em", max_iter=-1)
