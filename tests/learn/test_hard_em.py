"""Hard EM against a brute-force reference on tiny networks."""

import numpy as np
import pytest

from spnkit.learn import fit
from spnkit.testing import joint_states

from . import naive
from .conftest import compile_net, shared_dag, tiny_mixture


def _data(rng, n=40):
    X = np.column_stack([rng.integers(0, 2, n), rng.integers(0, 2, n), rng.integers(0, 3, n)])
    X = X.astype(float)
    X[rng.random(n) < 0.2, 1] = -1  # some missing values
    return X


def _assert_same_distribution(net, root):
    S = joint_states(root)
    np.testing.assert_allclose(net.log_likelihood(S, method="log"), naive.log_likelihood(root, S),
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("upward", ["sum", "max"])
@pytest.mark.parametrize("weighted", [True, False])
def test_one_hard_em_step_matches_brute_force(rng, upward, weighted):
    root = shared_dag(rng)
    X = _data(rng)
    net = compile_net(root)
    fit(net, X, "hard_em", max_iter=1, tol=0.0, smoothing=0.5, initial_count=2.0,
        upward=upward, weighted=weighted)
    expected, _ = naive.hard_em_step(root, X, 2.0, 0.5, upward, weighted)
    _assert_same_distribution(net, expected)


def test_max_upward_counts_equal_best_induced_tree(rng):
    root = shared_dag(rng)
    X = _data(rng, 25)
    net = compile_net(root)
    fit(net, X, "hard_em", max_iter=1, tol=0.0, smoothing=0.0, initial_count=1.0,
        upward="max")
    counts = naive.best_tree_counts(root, X)
    expected = naive.with_params(root, {k: c + 1.0 for k, c in counts.items()})
    _assert_same_distribution(net, expected)


def test_accumulated_counts_over_two_iterations(rng):
    root = shared_dag(rng)
    X = _data(rng)
    net = compile_net(root)
    fit(net, X, "hard_em", max_iter=2, tol=0.0, smoothing=0.3, initial_count=20.0,
        accumulate=True)
    step1, c1 = naive.hard_em_step(root, X, 20.0, 0.3)
    prior = {k: 20.0 + v for k, v in c1.items()}
    # iteration 2 counts on the updated network, added to the kept counts
    c2 = naive.hard_counts(step1, X)
    ids1 = [id(s) for s in naive.sum_nodes(step1)]
    ids0 = [id(s) for s in naive.sum_nodes(root)]
    new = {i0: prior[i0] + c2[i1] + 0.3 for i0, i1 in zip(ids0, ids1)}
    _assert_same_distribution(net, naive.with_params(root, new))


def test_hard_em_improves_training_likelihood(rng):
    root = tiny_mixture(rng, n_comp=4, n_vars=5, k=3)
    truth = tiny_mixture(np.random.default_rng(7), n_comp=3, n_vars=5, k=3)
    from spnkit.testing import naive_joint

    S, p = naive_joint(truth)
    X = S[rng.choice(len(S), 400, p=p / p.sum())]
    net = compile_net(root)
    h = fit(net, X, "hard_em", max_iter=15, tol=0.0, smoothing=0.1)
    assert h[0] == pytest.approx(float(np.mean(naive.log_likelihood(root, X))), rel=1e-6, abs=1e-6)
    assert h[-1] > h[0] + 0.05
    assert h[-1] == pytest.approx(float(np.mean(net.log_likelihood(X))), rel=1e-6, abs=1e-6)
