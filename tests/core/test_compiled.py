"""CompiledSPN: layout counts, bad-input errors, weight access, copy and to_ir."""

import numpy as np
import pytest

import spnkit as sk
from spnkit.testing import naive_log_likelihood, random_evidence, random_spn


def small():
    a = sk.Sum([sk.Indicator(0, s, 3) for s in range(3)], [0.2, 0.3, 0.5], name="a")
    g = sk.Gaussian(1, 0.0, 1.0, name="g")
    return sk.Product([a, g], name="root")


def test_counts_and_variable_kinds():
    net = sk.compile(small())
    assert (net.num_nodes, net.num_edges, net.num_sums, net.num_products) == (6, 5, 1, 1)
    assert net.num_params == 3 + 2
    assert net.depth == 2
    assert net.num_vars == 2
    assert list(net.var_kinds) == [1, 2]
    assert list(net.num_states) == [3, -1]
    assert net.root_index == net.num_nodes - 1
    assert net.node_names[net.root_index] == "root"


def test_compile_refuses_invalid_network():
    bad = sk.Sum([sk.Indicator(0, 0), sk.Indicator(1, 0)])
    with pytest.raises(sk.InvalidStructureError, match="not complete"):
        sk.compile(bad)


@pytest.mark.parametrize(
    "X, msg",
    [
        (np.zeros(2), r"2-D array of shape \(n, 2\)"),
        (np.zeros((3, 3)), "expected 2 columns"),
        (np.array([[np.nan, 0.0]]), "NaN in categorical column 0 .row 0."),
        (np.array([[0.0, 0.0], [1.5, 0.0]]), r"column 0 \(row 1\) holds 1.5.*integer states"),
        (np.array([[3, 0.0]]), r"state 3, expected a state in \[0, 3\) or -1"),
        (np.array([[-2, 0.0]]), r"state -2"),
        (np.array([["a", "b"]]), "numeric array"),
    ],
)
def test_bad_data_gives_clear_error(X, msg):
    net = sk.compile(small())
    with pytest.raises(ValueError, match=msg):
        net.log_likelihood(X)


def test_bad_query_arguments():
    net = sk.compile(small())
    X = np.array([[0, 0.5]])
    with pytest.raises(ValueError, match="method"):
        net.log_likelihood(X, method="fast")
    with pytest.raises(ValueError, match="upward"):
        net.mpe(X, upward="min")
    with pytest.raises(ValueError, match="categorical variable"):
        net.posterior(X, 1)
    with pytest.raises(ValueError, match="non-negative int"):
        net.sample(-1)


def test_set_weights_validates_and_renormalises():
    net = sk.compile(small())
    net.set_weights([1.0, 1.0, 2.0])
    np.testing.assert_allclose(net.weights, [0.25, 0.25, 0.5])
    assert net.log_likelihood(np.array([[2, 0.0]]))[0] == pytest.approx(
        np.log(0.5) - 0.5 * np.log(2 * np.pi), abs=1e-6
    )
    with pytest.raises(ValueError, match="expected 3 weights"):
        net.set_weights([1.0, 1.0])
    with pytest.raises(ValueError, match="non-negative"):
        net.set_weights([1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="summing to 0"):
        net.set_weights([0.0, 0.0, 0.0])


def test_copy_is_independent_and_to_ir_round_trips():
    rng = np.random.default_rng(3)
    root = random_spn(rng, 4)
    net = sk.compile(root)
    other = net.copy()
    other.set_weights(rng.uniform(0.1, 1.0, net.weights.size))
    X = random_evidence(root, rng, 10)
    np.testing.assert_allclose(net.log_likelihood(X), naive_log_likelihood(root, X), atol=1e-4)
    ir = other.to_ir()
    np.testing.assert_allclose(other.log_likelihood(X), naive_log_likelihood(ir, X), atol=1e-4)
    assert sorted(n for n in other.node_names if n) == sorted(
        n.name for n in sk.topological_order(ir) if n.name
    )


def test_set_leaf_params():
    net = sk.compile(small())
    net.set_leaf_params("gaussian", {"mean": np.array([2.0]), "std": np.array([0.5])})
    x = np.array([[-1, 2.0]])
    assert net.log_likelihood(x)[0] == pytest.approx(-np.log(0.5) - 0.5 * np.log(2 * np.pi))
    with pytest.raises(sk.InvalidStructureError, match="std"):
        net.set_leaf_params("gaussian", {"mean": np.array([2.0]), "std": np.array([-1.0])})
    with pytest.raises(ValueError, match="no leaves of type"):
        net.set_leaf_params("poisson", {})


def test_normalize_on_compile():
    s = sk.Sum([sk.Indicator(0, 0), sk.Indicator(0, 1)], [2.0, 6.0])
    net = sk.compile(s, normalize=True)
    np.testing.assert_allclose(net.weights, [0.25, 0.75])
