"""CompiledSPN.node_log_values against brute force (spnkit.testing.naive_value)."""

import numpy as np
import pytest
from hypothesis import given

import spnkit as sk
from spnkit.structure.nodes import Node
from spnkit.testing import naive_value, random_evidence, random_spn

from .conftest import rng_of, seeds


def _subtree_ref(net, X, idx):
    """log value of each compiled node (its IR sub-network evaluated by brute force)."""
    nodes = _compiled_nodes(net, net.to_ir())
    with np.errstate(divide="ignore"):
        return np.log(np.array([[naive_value(nodes[i], row) for i in idx] for row in X]))


def _compiled_nodes(net, ir: Node) -> list[Node]:
    """IR node of every compiled index (children lists follow child_idx order)."""
    out: list = [None] * net.num_nodes
    out[net.root_index] = ir
    for n in range(net.num_nodes - 1, -1, -1):
        nd = out[n]
        if nd is None or net.kind[n] in (0, 1):
            continue
        kids = net.child_idx[net.child_ptr[n]:net.child_ptr[n + 1]]
        for c, ch in zip(kids, nd.children):
            out[c] = ch
    return out


@given(seeds)
def test_node_log_values_match_brute_force(seed):
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=int(rng.integers(1, 6)))
    net = sk.compile(root)
    X = random_evidence(root, rng, 9, p_missing=0.3)
    idx = rng.choice(net.num_nodes, size=min(6, net.num_nodes), replace=False)
    idx = np.append(idx, net.root_index)
    ref = _subtree_ref(net, X, idx)
    for method in ("scaled", "log"):
        got = net.node_log_values(X, idx, method=method)
        assert got.shape == (X.shape[0], idx.size)
        tol = 1e-4 if method == "scaled" else 1e-9
        np.testing.assert_allclose(got, ref, rtol=tol, atol=tol)


def test_node_log_values_large_batch_parallel_chunks():
    rng = np.random.default_rng(11)
    root = random_spn(rng, num_vars=5)
    net = sk.compile(root)
    X = random_evidence(root, rng, 300, p_missing=0.25)
    idx = np.arange(net.num_nodes)
    ref = _subtree_ref(net, X, idx)
    np.testing.assert_allclose(net.node_log_values(X, idx), ref, rtol=1e-4, atol=1e-4)


def test_root_children_give_class_joint_values():
    # root over 2 "classes": class c is Indicator(0, c) x mixture over var 1
    rng = np.random.default_rng(3)
    classes = []
    for c in range(2):
        w = rng.uniform(0.1, 1.0, 3)
        mix = sk.Sum([sk.Indicator(1, s, 3) for s in range(3)], w / w.sum())
        classes.append(sk.Product([sk.Indicator(0, c, 2), mix]))
    root = sk.Sum(classes, [0.3, 0.7])
    net = sk.compile(root)
    kids = net.child_idx[net.child_ptr[net.root_index]:net.child_ptr[net.root_index + 1]]
    X = np.array([[-1, 0], [-1, 2], [1, 1], [0, -1]])
    got = net.node_log_values(X, kids)
    ir_kids = _compiled_nodes(net, net.to_ir())
    for j, k in enumerate(kids):
        with np.errstate(divide="ignore"):
            ref = np.log([naive_value(ir_kids[k], row) for row in X])
        np.testing.assert_allclose(got[:, j], ref, rtol=1e-5, atol=1e-6)
    # log-sum-exp with the root weights recovers the log-likelihood
    w = net.weights[net.sum_edge_ptr[-2]:net.sum_edge_ptr[-1]]
    ll = np.logaddexp(got[:, 0] + np.log(w[0]), got[:, 1] + np.log(w[1]))
    np.testing.assert_allclose(ll, net.log_likelihood(X, method="log"), rtol=1e-5)


def test_node_log_values_bad_input():
    net = sk.compile(sk.Sum([sk.Indicator(0, 0, 2), sk.Indicator(0, 1, 2)], [0.5, 0.5]))
    with pytest.raises(ValueError, match="out of range"):
        net.node_log_values(np.zeros((1, 1)), [5])
    with pytest.raises(ValueError, match="1-D sequence"):
        net.node_log_values(np.zeros((1, 1)), [[0]])
    assert net.node_log_values(np.zeros((2, 1)), []).shape == (2, 0)
