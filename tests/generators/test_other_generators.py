"""RAT-SPN and naive-Bayes generators: structure and normalisation by enumeration."""

import numpy as np
import pytest

import spnkit
from spnkit import Categorical, Indicator
from spnkit.generators import InputGroup, generate_naive_bayes, generate_ratspn
from spnkit.testing import naive_joint


def inputs(n, k=2):
    return [InputGroup([Indicator(v, s, k) for s in range(k)], var=v) for v in range(n)]


def test_naive_bayes_is_a_mixture_of_factorised_components():
    out = generate_naive_bayes(inputs(3), {"components": 4}, np.random.default_rng(0))
    root = out[0]
    assert len(root.children) == 4
    for comp in root.children:
        assert comp.kind == "product" and sorted(len(c.scope) for c in comp.children) == [1] * 3
    spnkit.validate(root)
    _, p = naive_joint(root)
    assert p.sum() == pytest.approx(1.0)


def test_naive_bayes_matches_hand_computed_mixture():
    # single-node inputs are used directly: P(x) = sum_k w_k prod_v Cat_v(x_v)
    groups = [InputGroup([Categorical(0, [0.2, 0.8])], var=0),
              InputGroup([Categorical(1, [0.6, 0.4])], var=1)]
    root = generate_naive_bayes(groups, {"components": 2, "weights": "uniform"},
                                np.random.default_rng(0))[0]
    states, probs = naive_joint(root)
    for s, p in zip(states, probs):
        a, b = int(s[0]), int(s[1])
        assert p == pytest.approx([0.2, 0.8][a] * [0.6, 0.4][b])


@pytest.mark.parametrize("depth,reps", [(1, 1), (2, 3), (4, 2)])
def test_ratspn_is_valid_and_normalised(depth, reps):
    out = generate_ratspn(inputs(6), {"depth": depth, "repetitions": reps, "sums": 2,
                                      "input_distributions": 2, "top_sums": 2},
                          np.random.default_rng(depth))
    assert len(out) == 2
    for root in out:
        spnkit.validate(root)
        _, p = naive_joint(root)
        assert p.sum() == pytest.approx(1.0)


def test_ratspn_root_counts():
    # depth 1: root region split into 2 leaf regions with 3 distributions each,
    # so 3 * 3 products per repetition under the root sums.
    out = generate_ratspn(inputs(4), {"depth": 1, "repetitions": 2, "input_distributions": 3},
                          np.random.default_rng(0))
    assert len(out[0].children) == 2 * 9
