"""One network queried from many threads gives exactly the serial results."""

from concurrent.futures import ThreadPoolExecutor
from itertools import pairwise

import numpy as np
import pytest

import spnkit as sk
from spnkit.testing import random_evidence, random_spn

THREADS = 4
TASKS = 24


@pytest.fixture(scope="module")
def net_and_data():
    rng = np.random.default_rng(7)
    root = random_spn(rng, num_vars=10, depth=4, max_children=3)
    net = sk.compile(root)
    # batch sizes cover the single-chunk (serial kernel) and multi-chunk (parallel) paths
    sizes = [1, 3, 70, 200] * (TASKS // 4)
    data = [random_evidence(root, rng, n, p_missing=0.3) for n in sizes]
    return net, data


QUERIES = {
    "log_likelihood": lambda net, X, i: net.log_likelihood(X),
    "log_likelihood log": lambda net, X, i: net.log_likelihood(X, method="log"),
    "log_max_product": lambda net, X, i: net.log_max_product(X),
    "mpe": lambda net, X, i: np.column_stack(net.mpe(X)),
    "sample": lambda net, X, i: net.sample(len(X), evidence=X, seed=i),
    "expected_counts": lambda net, X, i: net.expected_counts(X)[0],
    "mpe_counts": lambda net, X, i: net.mpe_counts(X)[0],
    "node_log_values": lambda net, X, i: net.node_log_values(X, np.arange(net.num_nodes)),
}


@pytest.mark.parametrize("name", sorted(QUERIES))
def test_threads_equal_serial(net_and_data, name):
    net, data = net_and_data
    q = QUERIES[name]
    serial = [q(net, X, i) for i, X in enumerate(data)]
    with ThreadPoolExecutor(THREADS) as ex:
        # every task twice, interleaved, so that calls of different shapes overlap
        futs = [ex.submit(q, net, data[i % TASKS], i % TASKS) for i in range(2 * TASKS)]
        got = [f.result() for f in futs]
    for i, g in enumerate(got):
        np.testing.assert_array_equal(g, serial[i % TASKS], err_msg=f"{name}, task {i}")


def test_pickle_has_no_work_buffers(net_and_data):
    import pickle

    net, data = net_and_data
    before = len(pickle.dumps(net))
    net.log_likelihood(data[3])  # allocates this thread's work buffers
    net.mpe(data[3])
    after = pickle.dumps(net)
    assert len(after) == before
    back = pickle.loads(after)
    np.testing.assert_array_equal(back.log_likelihood(data[2]), net.log_likelihood(data[2]))


def test_batch_threads_run_every_part_at_once():
    """``_threads.run`` calls the kernel once per thread index, all at the same time (a
    barrier of T parties only opens if they run concurrently), and waits for them."""
    import threading

    from spnkit import _threads

    T = 3
    barrier = threading.Barrier(T, timeout=10)
    seen = []

    def kernel(out, t0, t1):
        barrier.wait()
        out.append((t0, t1, threading.get_ident()))

    _threads.run(kernel, T, seen)
    assert sorted(s[:2] for s in seen) == [(0, 1), (1, 2), (2, 3)]
    assert len({s[2] for s in seen}) == T
    assert any(s[2] == threading.get_ident() for s in seen)  # the caller takes one part


def test_batch_thread_errors_reach_the_caller():
    from spnkit import _threads

    def kernel(t0, t1):
        if t0 == 1:
            raise RuntimeError("part 1 failed")

    with pytest.raises(RuntimeError, match="part 1 failed"):
        _threads.run(kernel, 2)


def test_workspace_is_per_thread_and_per_copy(net_and_data):
    import threading

    net, data = net_and_data
    net.log_likelihood(data[2])
    ws, live = net.workspace, net.layout.live
    mine = ws.scaled(1, 70, live)[0]
    assert ws.scaled(1, 70, live)[0] is mine  # reused between calls
    other = []
    t = threading.Thread(target=lambda: other.append(ws.scaled(1, 70, live)[0]))
    t.start()
    t.join()
    assert other[0] is not mine and other[0].shape == mine.shape
    copy = net.copy()
    assert copy.workspace.scaled(1, 70, live)[0] is not mine
    np.testing.assert_array_equal(copy.log_likelihood(data[2]), net.log_likelihood(data[2]))


# ---------------------------------------------------------------------- chunk runs
@pytest.mark.parametrize("T", [1, 2, 3])
@pytest.mark.parametrize("cap,widest", [(64, 96), (64, 64), (100, 112)])
def test_a_split_deals_every_row_once(T, cap, widest):
    # (widest = cap: the memory bound, which no chunk may pass, not even the last)
    from spnkit._threads import VECTOR, split

    for n in range(700):
        s = split(n, T, cap, widest)
        b, own = s.bounds.tolist(), s.own.tolist()
        assert b[0] == 0 and b[-1] == n and all(x < y for x, y in pairwise(b)), (n, b)
        assert own[0] == 0 and own[-1] == len(b) - 1 and own == sorted(own), (n, own)
        assert s.nxt.tolist() == own[:-1]
        widths = [y - x for x, y in pairwise(b)]
        assert s.width == max(widths, default=1) and s.width <= widest, (n, widths)
        if s.T == 1:
            assert T == 1 or n <= 1
            continue
        assert s.T == T
        rows = [b[own[t + 1]] - b[own[t]] for t in range(T)]
        q = VECTOR if n >= 2 * T * VECTOR else 1
        for t in range(T - 1):  # each thread's rows: an equal share, in whole vectors
            assert rows[t] % q == 0 and abs(sum(rows[:t + 1]) - (t + 1) * n / T) <= q / 2, (n, rows)
        if q == VECTOR:  # every chunk but the call's last a whole number of vectors
            assert all(w % VECTOR == 0 for w in widths[:-1]), (n, widths)
        for t in range(T):  # about rows / cap chunks per thread (more if one would pass widest)
            k, fewest = own[t + 1] - own[t], max(1, round(rows[t] / cap), -(-rows[t] // widest))
            assert (k == 0) if rows[t] == 0 else (fewest <= k <= fewest + 1), (n, t, k)


def _sleeping_kernel(per_row, log):
    """A kernel claiming a split's chunks like the compiled ones, each row taking
    ``per_row[t]`` seconds on thread ``t`` (a sleep: the threads run in parallel);
    ``log`` gets (thread, chunk, rows) per chunk."""
    import time

    from spnkit.kernels.claim import claim_chunk

    def kernel(bounds, own, nxt, t0, t1):
        for t in range(t0, t1):
            while (ci := claim_chunk(own, nxt, t)) >= 0:
                nb = int(bounds[ci + 1] - bounds[ci])
                log.append((t, ci, nb))
                time.sleep(nb * per_row[t])
    return kernel


def _rows_by_thread(log, T):
    return [sum(nb for t, _, nb in log if t == u) for u in range(T)]


def test_a_stalled_thread_leaves_its_chunks_to_the_others():
    import time

    from spnkit import _threads

    log = []
    work = _sleeping_kernel([0.0, 0.0], log)

    def kernel(bounds, own, nxt, t0, t1):
        if t0 == 1:
            time.sleep(0.5)  # thread 1 starts after thread 0 has taken every chunk
        work(bounds, own, nxt, t0, t1)

    s = _threads.split(1024, 2, 128, 192)
    _threads.run_split(kernel, s)
    assert sorted(ci for _, ci, _ in log) == list(range(s.bounds.size - 1))
    assert _rows_by_thread(log, 2) == [1024, 0]


def test_the_faster_thread_takes_the_slower_ones_chunks():
    from spnkit import _threads

    log = []
    s = _threads.split(1024, 2, 128, 192)  # 4 chunks of 128 rows per thread
    _threads.run_split(_sleeping_kernel([2e-5, 6e-5], log), s)  # thread 1 three times slower
    assert sorted(ci for _, ci, _ in log) == list(range(8))
    rows = _rows_by_thread(log, 2)
    assert sum(rows) == 1024 and rows[0] >= 640, rows  # (about 768: 6 chunks of 8)
    assert any(t == 0 and ci >= 4 for t, ci, _ in log)  # from thread 1's run
