"""Shared helpers for the core tests: random valid networks from a hypothesis seed."""

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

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
