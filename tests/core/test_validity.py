"""spnkit.validate: each kind of invalid structure raises with a message naming it."""

import math

import pytest

import spnkit as sk
from spnkit import InvalidStructureError


def ind(v, s, k=None):
    return sk.Indicator(v, s, k)


def test_valid_network_returns_report_with_counts():
    a = sk.Sum([ind(0, 0), ind(0, 1)], [0.3, 0.7], name="a")
    b = sk.Sum([ind(1, 0), ind(1, 1)], [0.5, 0.5], name="b")
    root = sk.Product([a, b], name="root")
    rep = sk.validate(root)
    assert (rep.num_nodes, rep.num_sums, rep.num_products, rep.num_leaves) == (7, 2, 1, 4)
    assert rep.num_edges == 6
    assert rep.num_vars == 2
    assert rep.num_states == {0: 2, 1: 2}
    assert rep.is_selective is True


def test_incomplete_sum_names_node_and_scopes():
    root = sk.Sum([ind(0, 0), ind(1, 0)], name="mix")
    with pytest.raises(InvalidStructureError, match=r"sum 'mix'.*not complete.*\{0\}.*\{1\}"):
        sk.validate(root)


def test_non_decomposable_product_names_shared_variables():
    a = sk.Product([ind(0, 0), ind(1, 0)])
    b = sk.Product([ind(1, 1), ind(2, 0)])
    root = sk.Product([a, b], name="p")
    with pytest.raises(InvalidStructureError, match=r"product 'p'.*share variables \{1\}"):
        sk.validate(root)


@pytest.mark.parametrize("w", [[0.5, math.nan], [1.5, -0.5]])
def test_bad_weights(w):
    with pytest.raises(InvalidStructureError, match="weight"):
        sk.validate(sk.Sum([ind(0, 0), ind(0, 1)], w, name="s"))


def test_unnormalised_weights_need_flag():
    s = sk.Sum([ind(0, 0), ind(0, 1)], [1.0, 3.0], name="s")
    with pytest.raises(InvalidStructureError, match="normalize=True"):
        sk.validate(s)
    assert sk.validate(s, normalize=True).num_sums == 1


def test_zero_total_weights_rejected_even_with_normalize():
    s = sk.Sum([ind(0, 0), ind(0, 1)], [0.0, 0.0], name="s")
    with pytest.raises(InvalidStructureError, match="sum to 0"):
        sk.validate(s, normalize=True)


@pytest.mark.parametrize(
    "leaf, msg",
    [
        (sk.Categorical(0, [0.5, 0.6]), "sum to 1"),
        (sk.Categorical(0, [1.5, -0.5]), r"\[0, 1\]"),
        (sk.Bernoulli(0, 1.2), r"p must be in \[0, 1\]"),
        (sk.Gaussian(0, 0.0, 0.0), "std must be finite and > 0"),
        (sk.Gaussian(0, math.inf, 1.0), "mean must be finite"),
        (sk.Indicator(0, 3, 3), r"state must be in \[0, 3\)"),
    ],
)
def test_leaf_parameters_out_of_range(leaf, msg):
    with pytest.raises(InvalidStructureError, match=msg):
        sk.validate(leaf)


def test_variable_both_categorical_and_real():
    root = sk.Sum([sk.Gaussian(0, 0, 1), sk.Categorical(0, [0.5, 0.5])])
    with pytest.raises(InvalidStructureError, match="variable 0 is used as both"):
        sk.validate(root)


def test_inconsistent_num_states():
    root = sk.Sum([ind(0, 0, 3), sk.Categorical(0, [0.5, 0.5])])
    with pytest.raises(InvalidStructureError, match="inconsistent numbers of states: 3"):
        sk.validate(root)
    root = sk.Sum([ind(0, 2), sk.Categorical(0, [0.5, 0.5])])
    with pytest.raises(InvalidStructureError, match="uses state 2"):
        sk.validate(root)


def test_cycle_is_detected():
    a = sk.Product([ind(0, 0)], name="a")
    s = sk.Sum([a], name="s")
    object.__setattr__(a, "_children", (s,))  # forge a cycle behind the IR's back
    with pytest.raises(InvalidStructureError, match="cycle"):
        sk.validate(s)


def test_selectivity_is_not_claimed_for_overlapping_supports():
    root = sk.Sum([sk.Categorical(0, [0.5, 0.5]), sk.Categorical(0, [0.2, 0.8])])
    assert sk.validate(root).is_selective is None


def test_error_is_a_value_error():
    assert issubclass(InvalidStructureError, ValueError)
