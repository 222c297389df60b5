"""The LLVM intrinsics of spnkit.kernels.intrinsics, and the chunk claiming built on them."""

import threading

import numba
import numpy as np
import pytest

import spnkit as sk
import spnkit.queries as Q
from spnkit.kernels.intrinsics import atomic_add, fma32, prefetch
from spnkit.testing import random_evidence, random_spn

from .conftest import rng_of


@numba.njit(nogil=True)
def _fma_all(a, b, c, out):
    for i in range(a.shape[0]):
        out[i] = fma32(a[i], b[i], c[i])


def test_fma32_rounds_once():
    # in [1, 2) the float64 value of a * b + c is exact (48-bit product, 2 bits of
    # alignment), so rounding it to float32 is the one rounding of a fused multiply-add
    rng = np.random.default_rng(0)
    a, b, c = (rng.uniform(1, 2, 20000).astype(np.float32) for _ in range(3))
    out = np.empty_like(a)
    _fma_all(a, b, c, out)
    exact = (a.astype(np.float64) * b + c).astype(np.float32)
    np.testing.assert_array_equal(out, exact)
    twice = (a * b) + c  # float32 product rounded, then the add
    assert np.count_nonzero(twice != exact) > 100  # the test can tell the two apart


@numba.njit(nogil=True)
def _count_up(counter, n, seen):
    for _ in range(n):
        seen[atomic_add(counter, 0, 1)] += 1


def test_atomic_add_from_threads_loses_no_increment():
    n, T = 200000, 4
    counter = np.zeros(1, dtype=np.int64)
    seen = np.zeros(n * T, dtype=np.int64)
    threads = [threading.Thread(target=_count_up, args=(counter, n, seen)) for _ in range(T)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert counter[0] == n * T
    np.testing.assert_array_equal(seen, 1)  # every value handed out exactly once


@numba.njit(nogil=True)
def _sum_with_prefetch(a):
    s = 0.0
    for i in range(a.shape[0]):
        prefetch(a, min(i + 8, a.shape[0] - 1), 0)
        s += a[i, 0]
    return s


def test_prefetch_changes_no_value():
    a = np.arange(30.0).reshape(10, 3)
    assert _sum_with_prefetch(a) == a[:, 0].sum()


@pytest.mark.parametrize("seed", range(3))
def test_claimed_chunks_give_the_serial_answers(seed, monkeypatch):
    # narrow chunks: ~40 chunks per call claimed by 2 threads in whatever order the
    # cores take them; every answer equals the one-thread call's, bit for bit
    rng = rng_of(seed)
    root = random_spn(rng, num_vars=4)
    net = sk.compile(root)
    X = random_evidence(root, rng, 600, p_missing=0.3)
    monkeypatch.setattr(Q, "UPWARD_CHUNK", 16)
    monkeypatch.setattr(Q, "SCALED_CHUNK", 16)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        want = (net.log_likelihood(X), net.mpe(X), net.mpe_counts(X))
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        for _ in range(3):
            got = (net.log_likelihood(X), net.mpe(X), net.mpe_counts(X))
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1][0], want[1][0])
            np.testing.assert_array_equal(got[1][1], want[1][1])
            np.testing.assert_array_equal(got[2][0], want[2][0])
            assert got[2][1] == want[2][1]
    finally:
        numba.set_num_threads(old)
