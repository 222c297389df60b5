"""Shared helpers for the core tests: random valid networks from a hypothesis seed, and
the ``no_redo`` fixture (a query that sends a row to the log-space path fails)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from spnkit import queries

settings.register_profile(
    "core", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("core")

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def rng_of(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


#: every network query as ``f(net, X) -> array``, for tests that compare one query
#: under two conditions (split calls, copies, threads, a loaded file, ...)
QUERIES = {
    "log_likelihood": lambda net, X: net.log_likelihood(X),
    "log_likelihood log": lambda net, X: net.log_likelihood(X, method="log"),
    "log_max_product": lambda net, X: net.log_max_product(X),
    "mpe": lambda net, X: np.column_stack(net.mpe(X)),
    "mpe sum": lambda net, X: np.column_stack(net.mpe(X, upward="sum")),
    "sample": lambda net, X: net.sample(len(X), evidence=X, seed=11),
    "expected_counts": lambda net, X: net.expected_counts(X)[0],
    "mpe_counts": lambda net, X: net.mpe_counts(X)[0],
    "node_log_values": lambda net, X: net.node_log_values(X, np.arange(net.num_nodes)),
    "log_derivatives": lambda net, X: net.log_derivatives(X),
}


@pytest.fixture
def no_redo(monkeypatch):
    """``no_redo(net)``: fail if any row of a query on ``net`` is redone on the float64
    log-space path (other networks, e.g. references, are not watched)."""
    watched: set[int] = set()

    # the query code (spnkit.queries) takes the network's layout first
    def refuse(name, orig):
        def f(L, p, ws, Xc, *a, **k):
            assert id(L) not in watched, \
                f"{name}: {Xc.shape[0]} rows redone on the log-space path"
            return orig(L, p, ws, Xc, *a, **k)
        return f

    for name in ("log_root", "log_nodes", "_log_backward_call"):
        monkeypatch.setattr(queries, name, refuse(name, getattr(queries, name)))
    mpe_call = queries._mpe_call

    def mpe(L, p, ws, Xc, *a):
        # (the last argument is the path: 0 scaled, 1 the log-space redo)
        assert a[-1] == 0 or id(L) not in watched, \
            f"_mpe_call: {Xc.shape[0]} rows redone on the log-space path"
        return mpe_call(L, p, ws, Xc, *a)

    monkeypatch.setattr(queries, "_mpe_call", mpe)

    def watch(net):
        watched.add(id(net.layout))
        return net

    return watch
