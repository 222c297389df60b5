"""Pruning and collapsing: exactness at threshold 0, validity always, hand-checked removals."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import spnkit
from spnkit import Categorical, Indicator, Product, Sum
from spnkit.passes import collapse, prune
from spnkit.testing import naive_joint, random_spn

LEAVES = ("indicator", "categorical", "bernoulli")


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_threshold_zero_changes_no_probability(seed):
    root = random_spn(np.random.default_rng(seed), num_vars=3, leaf_kinds=LEAVES)
    new, report = prune(root, 0.0)
    assert report.edges_removed == 0
    s0, p0 = naive_joint(root)
    s1, p1 = naive_joint(new)
    np.testing.assert_array_equal(s0, s1)
    np.testing.assert_allclose(p1, p0, rtol=1e-12, atol=1e-15)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), threshold=st.floats(0.0, 1.0), relative=st.booleans())
def test_pruning_never_breaks_validity(seed, threshold, relative):
    root = random_spn(np.random.default_rng(seed), num_vars=3, leaf_kinds=LEAVES)
    new, _ = prune(root, threshold, relative=relative, check=False)
    spnkit.validate(new)
    assert new.scope_mask == root.scope_mask
    _, p = naive_joint(new)
    assert p.sum() == pytest.approx(1.0)


def mixture():
    a = Product([Indicator(0, 0, 2), Indicator(1, 0, 2)], name="a")
    b = Product([Indicator(0, 1, 2), Indicator(1, 1, 2)], name="b")
    c = Product([Indicator(0, 0, 2), Indicator(1, 1, 2)], name="c")
    return Sum([a, b, c], [0.6, 0.35, 0.05], name="root")


def test_absolute_threshold_removes_small_edges_and_renormalises():
    new, rep = prune(mixture(), 0.1)
    assert rep.edges_removed == 1 and rep.sums_changed == 1
    assert [c.name for c in new.children] == ["a", "b"]
    np.testing.assert_allclose(new.weights, [0.6 / 0.95, 0.35 / 0.95])
    assert rep.removed_by_kind()["product"] == 1
    assert "1 edges removed" in str(rep)


def test_relative_threshold_compares_with_the_largest_weight():
    # 0.35 / 0.6 = 0.58 survives a relative 0.5; 0.05 / 0.6 does not.
    new, rep = prune(mixture(), 0.5, relative=True)
    assert [c.name for c in new.children] == ["a", "b"]
    new, rep = prune(mixture(), 0.6, relative=True)
    # only "a" is left: the single-child sum collapses to the product itself
    assert new.name == "a" and rep.collapse.single_child_sums == 1


def test_largest_edge_is_always_kept():
    new, rep = prune(mixture(), 0.99)
    assert new.name == "a" and rep.edges_removed == 2


def test_unreachable_nodes_are_dropped():
    shared = Categorical(2, [0.5, 0.5], name="shared")
    a = Product([Indicator(0, 0, 2), shared])
    b = Product([Indicator(0, 1, 2), Categorical(2, [0.1, 0.9], name="only_b")])
    root = Sum([a, b], [0.99, 0.01])
    new, rep = prune(root, 0.05)
    names = {n.name for n in spnkit.topological_order(new)}
    assert "only_b" not in names and "shared" in names
    assert rep.nodes_removed == 4  # sum collapses too: b, its two leaves, the root sum


def test_collapse_merges_chains_exactly():
    x0 = [Indicator(0, s, 2) for s in range(2)]
    inner = Sum(x0, [0.3, 0.7])
    outer = Sum([inner, x0[0]], [0.5, 0.5])
    p_inner = Product([Indicator(1, 1, 2)])
    root = Product([outer, Product([p_inner, Categorical(2, [0.4, 0.6])])])
    new, rep = collapse(root)
    assert rep.merged_sums == 1 and rep.duplicate_edges_merged == 1
    assert rep.single_child_products == 1 and rep.merged_products >= 1
    # outer sum becomes 0.65 * [x0 = 0] + 0.35 * [x0 = 1]
    s = next(n for n in spnkit.topological_order(new) if n.kind == "sum")
    by_state = {c.state: w for c, w in zip(s.children, np.round(s.weights, 12))}
    assert by_state == {0: 0.65, 1: 0.35} and all(c.var == 0 for c in s.children)
    assert all(c.kind != "product" for c in new.children)
    np.testing.assert_allclose(naive_joint(new)[1], naive_joint(root)[1], rtol=1e-12)


def test_shared_children_are_not_merged_by_default():
    x = [Indicator(0, s, 2) for s in range(2)]
    shared = Sum(x, [0.2, 0.8])
    root = Product([Sum([shared, x[0]], [0.5, 0.5]), Sum([Indicator(1, 0, 2),
                                                           Indicator(1, 1, 2)])])
    top = Sum([root, Product([shared, Indicator(1, 1, 2)])], [0.5, 0.5])
    _, rep = collapse(top)
    assert rep.merged_sums == 0
    new2, rep2 = collapse(top, merge_shared=True)
    assert rep2.merged_sums == 1
    np.testing.assert_allclose(naive_joint(new2)[1], naive_joint(top)[1], rtol=1e-12)


def test_bad_threshold_is_rejected():
    with pytest.raises(ValueError, match="threshold: expected a finite number >= 0"):
        prune(mixture(), -0.1)
    with pytest.raises(ValueError, match="relative threshold must be in"):
        prune(mixture(), 2.0, relative=True)


def test_pruning_the_dgsm_sized_dense_network_stays_valid():
    from spnkit.dsl import build

    cfg = {"variables": {"c": {"count": 40, "states": 3}},
           "blocks": [{"name": "b", "over": "c", "generator": {
               "kind": "dense", "decompositions": 2, "mixtures": 3}}]}
    net = build(cfg, seed=0)
    _, rep = prune(net.root, 0.3, relative=True)
    assert rep.edges_removed > 0 and rep.after["nodes"] < rep.before["nodes"]
