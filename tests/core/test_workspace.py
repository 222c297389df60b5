"""Work buffers: reused across query shapes, and bounded per thread (``WORK_BYTES``)."""

import numpy as np

import spnkit as sk
import spnkit.queries as Q
from spnkit.testing import random_evidence
from spnkit.workspace import WorkSizes, Workspace

from .test_row_path import cross_net


def test_column_cap_by_hand(monkeypatch):
    monkeypatch.setattr(Q, "WORK_BYTES", 1 << 20)
    assert Q.column_cap(256, 1) == 256  # small network: the query's own cap
    assert Q.column_cap(256, (1 << 20) // 40) == 32  # 40 columns fit: whole vectors, 32
    assert Q.column_cap(256, 1 << 20) == 16  # never below 16 columns
    assert Q.column_cap(8, 1) == 8


def test_a_buffer_is_reused_for_smaller_shapes_and_grown_for_larger():
    ws = Workspace(WorkSizes(1, 1, 1, 1))
    big = ws.buffer("M", (2, 10, 64), np.float32)
    small = ws.buffer("M", (2, 10, 16), np.float32)
    assert small.flags.c_contiguous and small.shape == (2, 10, 16)
    assert np.shares_memory(big, small)  # no new allocation for a narrower chunk
    again = ws.buffer("M", (2, 10, 64), np.float32)
    assert np.shares_memory(big, again)
    larger = ws.buffer("M", (2, 10, 128), np.float32)
    assert not np.shares_memory(big, larger) and not larger.any()
    other = ws.buffer("M", (2, 10, 16), np.int32)  # another dtype: another buffer
    assert not np.shares_memory(other, larger)


def test_chunks_narrowed_by_the_memory_bound_give_the_same_answers(monkeypatch):
    rng = np.random.default_rng(11)
    root = cross_net(rng, num_vars=6)
    net = sk.compile(root)
    X = random_evidence(root, rng, 150, p_missing=0.3)
    wide = (net.log_likelihood(X), net.mpe(X), net.mpe_counts(X)[0], net.expected_counts(X)[0])
    per_col = Q._scaled_bytes(net.layout, net.layout.live)  # (the smaller of the two)
    monkeypatch.setattr(Q, "WORK_BYTES", 20 * per_col)  # 20 columns fit: chunks of 16
    assert Q.column_cap(Q.UPWARD_CHUNK, per_col) == 16
    seen, widths = [], []
    real = Q.threads_and_chunk
    monkeypatch.setattr(Q, "threads_and_chunk", lambda n, cap: seen.append(cap) or real(n, cap))
    real_split = Q._threads.split
    monkeypatch.setattr(Q._threads, "split", lambda n, T, cap, widest: widths.append(
        (cap, widest)) or real_split(n, T, cap, widest))
    narrow = (net.log_likelihood(X), net.mpe(X), net.mpe_counts(X)[0], net.expected_counts(X)[0])
    assert seen and max(seen) == 16  # flows
    assert len(widths) == 3 and max(max(w) for w in widths) == 16  # likelihood, MPE, counts
    assert np.array_equal(wide[0], narrow[0])
    assert np.array_equal(wide[1][0], narrow[1][0]) and np.array_equal(wide[1][1], narrow[1][1])
    assert np.array_equal(wide[2], narrow[2])  # integer counts: exact in any order
    np.testing.assert_allclose(wide[3], narrow[3], rtol=1e-9, atol=1e-9)
