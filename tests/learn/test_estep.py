"""fit learns every parameter by default; E-step sources; learn does not import distributed."""

import subprocess
import sys

import numpy as np
import pytest

import spnkit as sk
from spnkit.learn import _netops, fit
from spnkit.learn.estep import LocalEStep
from spnkit.testing import random_evidence, random_spn


def _net_and_data():
    rng = np.random.default_rng(3)
    root = random_spn(rng, num_vars=5, leaf_kinds=("categorical", "bernoulli", "gaussian"),
                      depth=3)
    return root, random_evidence(root, rng, 300, p_missing=0.1)


@pytest.mark.parametrize("method", ["soft_em", "hard_em"])
def test_fit_learns_leaves_by_default(method):
    root, X = _net_and_data()
    nets = {k: sk.compile(root) for k in ("default", "true", "false")}
    fit(nets["default"], X, method, max_iter=3, tol=0.0)
    fit(nets["true"], X, method, max_iter=3, tol=0.0, learn_leaves=True)
    fit(nets["false"], X, method, max_iter=3, tol=0.0, learn_leaves=False)
    p = {k: _netops.get_params(n) for k, n in nets.items()}
    start = _netops.get_params(sk.compile(root))
    leaf_keys = [k for k in start if k.startswith("leaf.") and start[k].dtype.kind == "f"]
    assert leaf_keys
    for k in start:
        np.testing.assert_array_equal(p["default"][k], p["true"][k], err_msg=k)
    # frozen leaves stay as they were; learnt ones moved
    for k in leaf_keys:
        np.testing.assert_array_equal(p["false"][k], start[k], err_msg=k)
    assert any(not np.allclose(p["default"][k], start[k]) for k in leaf_keys)


def test_estep_source_is_used():
    root, X = _net_and_data()
    a, b = sk.compile(root), sk.compile(root)
    calls = []

    class Counting(LocalEStep):
        def e_step(self, net, **kw):
            calls.append(kw["hard"])
            return super().e_step(net, **kw)

    h1 = fit(a, X, "soft_em", max_iter=2, tol=0.0)
    h2 = fit(b, [X[:100], X[100:]], "soft_em", max_iter=2, tol=0.0,
             estep=Counting(X, chunk_size=64))
    assert calls == [False, False]
    np.testing.assert_allclose(list(h2), list(h1), rtol=1e-12)
    np.testing.assert_allclose(b.weights, a.weights, rtol=1e-10, atol=1e-13)


def test_bad_estep_and_client_are_named():
    root, X = _net_and_data()
    net = sk.compile(root)
    with pytest.raises(TypeError, match="estep: expected an E-step source"):
        fit(net, X, "soft_em", estep=object())
    with pytest.raises(TypeError, match="net.fit\\(X, client=client\\)"):
        fit(net, X, "soft_em", client=object())


def test_learn_does_not_import_distributed():
    code = ("import sys, numpy as np, spnkit as sk, spnkit.learn; "
            "net = sk.compile(sk.Sum([sk.Indicator(0, 0, 2), sk.Indicator(0, 1, 2)], [.5, .5])); "
            "net.fit(np.array([[0], [1], [1]]), max_iter=2); "
            "print(sorted(m for m in sys.modules if m.startswith('spnkit.distributed')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
