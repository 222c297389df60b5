"""Chunked data gives the in-memory result; interrupted runs resume exactly."""

import numpy as np
import pytest

from spnkit.learn import ArrayChunks, EMStats, NpyChunks, e_step, fit

from .conftest import compile_net, tiny_mixture


@pytest.fixture
def problem(rng):
    root = tiny_mixture(rng, n_comp=3, n_vars=3, k=3)
    X = rng.integers(0, 3, (90, 3)).astype(float)
    X[rng.random(90) < 0.1, 2] = -1
    return root, X


@pytest.mark.parametrize("method", ["hard_em", "soft_em"])
def test_chunked_fit_equals_in_memory_fit(problem, tmp_path, method):
    root, X = problem
    ref = compile_net(root)
    h_ref = fit(ref, X, method, max_iter=4, tol=0.0, smoothing=0.2)
    np.save(tmp_path / "x.npy", X)
    sources = [
        [X[:25], X[25:60], X[60:]],
        ArrayChunks(X, 16),
        NpyChunks(tmp_path / "x.npy", 32),
        lambda: (X[i : i + 40] for i in range(0, len(X), 40)),
    ]
    for src in sources:
        net = compile_net(root)
        h = fit(net, src, method, max_iter=4, tol=0.0, smoothing=0.2)
        np.testing.assert_allclose(list(h), list(h_ref), rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(net.weights, ref.weights, rtol=1e-10, atol=1e-12)


def test_e_step_statistics_are_additive(problem):
    root, X = problem
    net = compile_net(root)
    whole = e_step(net, X)
    parts = sum([e_step(net, X[:30]), e_step(net, X[30:])])
    assert parts.n == whole.n
    assert parts.loglik == pytest.approx(whole.loglik)
    np.testing.assert_allclose(parts.edge_counts, whole.edge_counts, rtol=1e-10, atol=1e-10)
    again = EMStats.from_dict(parts.to_dict())
    np.testing.assert_array_equal(again.edge_counts, parts.edge_counts)


def test_one_shot_iterator_is_rejected_clearly(problem):
    root, X = problem
    with pytest.raises(TypeError, match="one-shot iterator"):
        fit(compile_net(root), iter([X]), "soft_em", max_iter=2)


@pytest.mark.parametrize("method,opts", [
    ("hard_em", {"init": "random", "initial_count": 20.0, "accumulate": True}),
    ("soft_em", {"init": "random"}),
    ("gradient", {"init": "random", "batch_size": 16, "learning_rate": 0.05}),
])
def test_resume_from_checkpoint_equals_uninterrupted_run(problem, tmp_path, method, opts):
    root, X = problem
    kw = dict(max_iter=6, tol=0.0, seed=11, **opts)
    if method != "gradient":
        kw["smoothing"] = 0.3
    full = compile_net(root)
    h_full = fit(full, X, method, **kw)

    part = compile_net(root)
    h_part = fit(part, X, method, checkpoint=str(tmp_path / "ck"),
                 callbacks=[lambda info: info.iteration == 3], **kw)
    assert h_part.stopped_by == "callback" and h_part.n_iter == 3

    fresh = compile_net(root)  # e.g. a new process: same structure, state from disk
    h_res = fit(fresh, X, method, resume=str(tmp_path / "ck"), **kw)
    assert h_res.n_iter == 6
    np.testing.assert_allclose(list(h_res), list(h_full), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(fresh.weights, full.weights, rtol=1e-10, atol=1e-12)


def test_fit_on_loaded_checkpoint_model_continues(problem, tmp_path):
    import spnkit

    if not hasattr(spnkit, "load"):
        pytest.skip("spnkit.load not available yet")
    root, X = problem
    net = compile_net(root)
    fit(net, X, "soft_em", max_iter=3, tol=0.0, smoothing=0.0, checkpoint=str(tmp_path / "ck"))
    loaded = spnkit.load(str(tmp_path / "ck" / "model"))
    np.testing.assert_allclose(loaded.weights, net.weights)
    h = fit(loaded, X, "soft_em", max_iter=3, tol=0.0, smoothing=0.0)
    assert h[0] == pytest.approx(float(np.mean(net.log_likelihood(X))))
    assert h[-1] >= h[0] - 1e-12


def test_resume_errors_and_fresh_start(problem, tmp_path):
    root, X = problem
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        fit(compile_net(root), X, "soft_em", resume=str(tmp_path / "none"))
    with pytest.raises(ValueError, match="checkpoint"):
        fit(compile_net(root), X, "soft_em", resume=True)
    # resume=True with an empty checkpoint directory starts fresh and writes one
    h = fit(compile_net(root), X, "soft_em", max_iter=2, tol=0.0,
            checkpoint=str(tmp_path / "ck"), resume=True)
    assert h.n_iter == 2 and (tmp_path / "ck" / "state.json").exists()
