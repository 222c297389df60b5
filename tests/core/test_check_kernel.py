"""check_data's one-pass conversion and state check against a plain numpy reference."""

import numpy as np
import pytest

import spnkit as sk
from spnkit import _threads
from spnkit.kernels.checks import to_float_checked


def net_of(states=(3, 2, 4), gaussian=True):
    """Categorical variables 0..k-1 with the given state counts, then one Gaussian."""
    parts = [sk.Sum([sk.Indicator(v, s, k) for s in range(k)], np.full(k, 1.0 / k))
             for v, k in enumerate(states)]
    if gaussian:
        parts.append(sk.Gaussian(len(states), 0.0, 1.0))
    return sk.compile(sk.Product(parts))


def reference_ok(A, states):
    """True iff every categorical column holds integer states in [-1, k)."""
    C = np.asarray(A, dtype=np.float64)[:, : len(states)]
    K = np.array(states)[None, :]
    return bool(np.all((C == np.floor(C)) & (C >= -1) & (C < K)))


@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.float64, np.float32, np.uint8,
                                   np.int16, np.float16, bool])
def test_check_data_matches_reference(dtype):
    states = (3, 2, 4)
    net = net_of(states)
    rng = np.random.default_rng(0)
    for trial in range(30):
        n = int(rng.integers(1, 40))
        A = np.column_stack([rng.integers(-1 if np.dtype(dtype).kind != "u" else 0, k, n)
                             for k in states] + [rng.normal(size=n)])
        kind = np.dtype(dtype).kind
        if trial % 2 and kind != "b":
            r, c = int(rng.integers(n)), int(rng.integers(len(states)))
            bad = [states[c]] + ([-2] if kind != "u" else []) + (
                [0.5, np.nan, np.inf] if kind == "f" else [])
            A[r, c] = rng.choice(bad)
        A = A.astype(dtype)
        if trial % 3 == 0:
            A = np.asfortranarray(A)
        ok = reference_ok(A, states)
        if ok:
            got = net.check_data(A)
            assert got.dtype == np.float64 and got.flags.c_contiguous
            np.testing.assert_array_equal(got, np.asarray(A, dtype=np.float64))
            assert not np.shares_memory(got, A)
        else:
            with pytest.raises(ValueError, match="categorical|state"):
                net.check_data(A)


@pytest.mark.parametrize("T", [1, 2, 3])
def test_kernel_flags_any_bad_entry(T):
    """On 1-3 threads (row blocks; large inputs run on the query threads): one bad entry
    anywhere in a large input is found; real columns (limit -2) are not checked."""
    rng = np.random.default_rng(1)
    n, m = 3000, 30
    limit = np.full(m, 3, dtype=np.int64)
    limit[-1] = -2
    A = rng.integers(-1, 3, (n, m)).astype(np.float64)
    A[:, -1] = np.nan

    def ok(B, out, write=True):
        bad = np.zeros(T, dtype=np.uint8)
        _threads.run(to_float_checked, T, B, limit, out, write, bad, T)
        return not bad.any()

    out = np.empty_like(A)
    assert ok(A, out)
    np.testing.assert_array_equal(out, A)
    untouched = np.full_like(A, 7.0)
    assert ok(A, untouched, write=False)  # checks only (rows queried in place)
    assert (untouched == 7.0).all()
    for r, c, v in [(0, 0, 3.0), (n - 1, m - 2, -1.5), (1234, 7, np.nan), (2999, 0, -2.0)]:
        B = A.copy()
        B[r, c] = v
        assert not ok(B, np.empty_like(B))
        assert not ok(B, B, write=False)
