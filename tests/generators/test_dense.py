"""Dense generator: LibSPN semantics checked on counts computed by hand and by enumeration."""

import numpy as np
import pytest

import spnkit
from spnkit import Indicator
from spnkit.dsl import structure_counts
from spnkit.generators import InputGroup, distinct_partitions, generate_dense
from spnkit.testing import naive_joint


def indicator_inputs(n, k=2):
    return [InputGroup([Indicator(v, s, k) for s in range(k)], var=v) for v in range(n)]


def test_two_variables_raw_hand_counts():
    # {x0, x1}: one decomposition {x0},{x1}; raw inputs -> 2*2 products; 3 top sums.
    out = generate_dense(indicator_inputs(2), {"input_dist": "raw", "top_sums": 3},
                         np.random.default_rng(0))
    assert len(out) == 3
    c = structure_counts(spnkit.Sum(list(out)))
    assert c["products"] == 4 and c["indicators"] == 4 and c["sums"] == 4


def test_four_variables_mixture_hand_counts():
    # 4 vars, 2 subsets, 1 decomposition, 3 mixtures, input mixtures 2:
    # input mixtures 4*2 = 8 sums; two halves of 2 vars: each 2*2 = 4 products and
    # 3 mixtures; top: 3*3 = 9 products and 1 sum.
    out = generate_dense(indicator_inputs(4), {"mixtures": 3, "input_mixtures": 2},
                         np.random.default_rng(0))
    c = structure_counts(out[0])
    assert c["sums"] == 8 + 6 + 1
    assert c["products"] == 4 + 4 + 9
    assert c["weights"] == 8 * 2 + 6 * 4 + 9


def test_decompositions_are_distinct_and_capped():
    rng = np.random.default_rng(0)
    ds = distinct_partitions(tuple(range(4)), 2, 10, rng)
    # 4 items into 2 balanced parts: exactly 3 distinct partitions.
    assert len(ds) == 3 and len(set(ds)) == 3
    assert distinct_partitions((0, 1), 2, 4, rng) == [((0,), (1,))]


def test_multiple_decompositions_connect_all_products_to_each_mixture():
    out = generate_dense(indicator_inputs(4), {"decompositions": 3, "mixtures": 2,
                                               "input_dist": "raw"}, np.random.default_rng(1))
    top = out[0]
    # three distinct top decompositions of 4 vars into 2 pairs, 2*2 products each
    assert len(top.children) == 12
    parts = {frozenset(frozenset(c.scope) for c in p.children) for p in top.children}
    assert len(parts) == 3


@pytest.mark.parametrize("opts", [
    {}, {"input_dist": "raw", "subsets": 3}, {"decompositions": 2, "balanced": False},
    {"weights": "uniform", "top_sums": 2},
])
def test_dense_networks_are_valid_and_normalised(opts):
    out = generate_dense(indicator_inputs(5, 2), {"mixtures": 2, **opts},
                         np.random.default_rng(3))
    for root in out:
        spnkit.validate(root)
        _, probs = naive_joint(root)
        assert probs.sum() == pytest.approx(1.0)


def test_balanced_splits_differ_by_at_most_one():
    out = generate_dense(indicator_inputs(7), {"subsets": 3, "input_dist": "raw"},
                         np.random.default_rng(0))
    sizes = sorted(len(c.scope) for c in out[0].children[0].children)
    assert sizes == [2, 2, 3]


def test_dense_over_block_outputs_uses_each_group_as_one_input():
    rng = np.random.default_rng(0)
    ins = indicator_inputs(4)
    blocks = [InputGroup(generate_dense(ins[i:i + 2], {"top_sums": 3, "mixtures": 2}, rng))
              for i in (0, 2)]
    out = generate_dense(blocks, {"input_dist": "raw", "mixtures": 2}, rng)
    # two inputs of 3 nodes each, raw: 3 * 3 = 9 products under the top sum
    assert len(out[0].children) == 9
    _, probs = naive_joint(out[0])
    assert probs.sum() == pytest.approx(1.0)


def test_input_mixtures_are_shared_per_variable():
    out = generate_dense(indicator_inputs(3), {"decompositions": 3, "mixtures": 2,
                                               "input_mixtures": 2}, np.random.default_rng(0))
    nodes = spnkit.topological_order(out[0])
    over_one_var = [n for n in nodes if n.kind == "sum" and len(n.scope) == 1]
    assert len(over_one_var) == 3 * 2
