"""CheckedData: rows checked once (``net.prepare``), then queried without checks."""

import numpy as np
import pytest

import spnkit as sk
from spnkit.testing import random_evidence, random_spn


@pytest.fixture(scope="module")
def net_root():
    rng = np.random.default_rng(3)
    root = random_spn(rng, num_vars=5, depth=3, leaf_kinds=("indicator", "categorical"))
    return sk.compile(root), root


def test_queries_on_checked_rows_equal_raw(net_root):
    net, root = net_root
    X = random_evidence(root, np.random.default_rng(0), 30, p_missing=0.3).astype(np.int64)
    C = net.prepare(X)
    assert isinstance(C, sk.CheckedData) and len(C) == 30 and C.shape == X.shape
    np.testing.assert_array_equal(net.log_likelihood(C), net.log_likelihood(X))
    np.testing.assert_array_equal(net.mpe_counts(C)[0], net.mpe_counts(X)[0])
    np.testing.assert_array_equal(net.expected_counts(C)[0], net.expected_counts(X)[0])
    got, want = net.mpe(C), net.mpe(X)
    assert got[0].dtype == want[0].dtype == np.int64
    np.testing.assert_array_equal(got[0], want[0])
    assert net.prepare(C) is C
    np.testing.assert_array_equal(np.asarray(C), X)


def test_prepare_checks_and_other_networks_check_again(net_root):
    net, _ = net_root
    bad = np.zeros((2, net.num_vars))
    bad[1, 0] = 7
    with pytest.raises(ValueError, match="state 7"):
        net.prepare(bad)
    # rows checked for a 2-state variable are re-checked by a network where it has 1 state
    two = sk.compile(sk.Sum([sk.Indicator(0, 0, 2), sk.Indicator(0, 1, 2)], [0.5, 0.5]))
    one = sk.compile(sk.Sum([sk.Indicator(0, 0, 1), sk.Indicator(0, 0, 1)], [0.5, 0.5]))
    C = two.prepare(np.array([[1]]))
    assert two.log_likelihood(C)[0] == pytest.approx(np.log(0.5))
    with pytest.raises(ValueError, match="state 1"):
        one.log_likelihood(C)


@pytest.mark.parametrize("method", ["hard_em", "soft_em"])
def test_fit_checks_the_data_once(net_root, method, monkeypatch):
    net, root = net_root
    net = net.copy()
    X = random_evidence(root, np.random.default_rng(1), 50, p_missing=0.2)
    raw = []
    check = sk.CompiledSPN.check_data

    def counting(self, A, what="X"):
        if not isinstance(A, sk.CheckedData):
            raw.append(len(A))
        return check(self, A, what)

    monkeypatch.setattr(sk.CompiledSPN, "check_data", counting)
    hist = net.fit(X, method=method, max_iter=4, tol=0.0)
    assert hist.n_iter == 4
    assert raw == [50]
