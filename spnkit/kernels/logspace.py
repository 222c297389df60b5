"""Float64 log-space kernels: the exact reference path and the derivative pass.

Node-major buffers ``V[node, b]`` hold log values for a chunk of ``B`` rows. Nodes
are in topological order (children first). Node kinds: 0 indicator, 1 generic leaf
(log values precomputed per leaf type into ``LP[row, col]``), 2 sum, 3 product.
All functions take only arrays; one compilation serves every network.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba_config import njit_serial
from .walk import ARG_DTYPE, sweep_down

KIND_INDICATOR = 0
KIND_LEAF = 1
KIND_SUM = 2
KIND_PRODUCT = 3

NEG_INF = -np.inf


@njit_serial
def log_up_chunk(X, LP, r0, nb, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col,
                 sum_pos, maxmode, rec, weighted, V, arg):
    """Upward pass for rows r0..r0+nb into ``V`` (log values).

    ``maxmode``: sums are weighted maxima. ``rec``: record per sum node the chosen
    child (argmax of logw+V, or of V when not ``weighted``) into ``arg[sum, b]``.
    """
    N = kind.shape[0]
    for n in range(N):
        k = kind[n]
        if k == 0:
            var = leaf_var[n]
            st = leaf_state[n]
            for b in range(nb):
                x = X[r0 + b, var]
                V[n, b] = 0.0 if (x < 0.0 or x == st) else NEG_INF
        elif k == 1:
            col = leaf_col[n]
            for b in range(nb):
                V[n, b] = LP[r0 + b, col]
        elif k == 3:
            for b in range(nb):
                V[n, b] = 0.0
            for e in range(ptr[n], ptr[n + 1]):
                c = ch[e]
                for b in range(nb):
                    V[n, b] += V[c, b]
        else:
            e0 = ptr[n]
            e1 = ptr[n + 1]
            sp = sum_pos[n]
            for b in range(nb):
                mx = NEG_INF
                am = 0
                for e in range(e0, e1):
                    t = logw[e] + V[ch[e], b]
                    if t > mx:
                        mx = t
                        am = e - e0
                if maxmode or mx == NEG_INF:
                    V[n, b] = mx
                else:
                    s = 0.0
                    for e in range(e0, e1):
                        s += math.exp(logw[e] + V[ch[e], b] - mx)
                    V[n, b] = mx + math.log(s)
                if rec:
                    if not weighted:
                        mv = NEG_INF
                        am = 0
                        for e in range(e0, e1):
                            t = V[ch[e], b]
                            if t > mv:
                                mv = t
                                am = e - e0
                    arg[sp, b] = am


def _log_likelihood_kernel(X, LP, B, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col,
                          sum_pos, maxmode, WS_V, out, t0, t1):
    """Root log value of every row of ``X`` (float64 log-space reference)."""
    n = X.shape[0]
    T = WS_V.shape[0]
    nchunks = (n + B - 1) // B
    root = kind.shape[0] - 1
    dummy = np.zeros((1, 1), dtype=ARG_DTYPE)
    for t in range(t0, t1):  # this call's threads of T (spnkit._threads)
        V = WS_V[t]
        for ci in range(t, nchunks, T):
            r0 = ci * B
            nb = min(B, n - r0)
            log_up_chunk(X, LP, r0, nb, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col,
                         sum_pos, maxmode, False, True, V, dummy)
            for b in range(nb):
                out[r0 + b] = V[root, b]


@njit_serial
def _logaddexp(a, b):
    if a == NEG_INF:
        return b
    if b == NEG_INF:
        return a
    if a > b:
        return a + math.log1p(math.exp(b - a))
    return b + math.log1p(math.exp(a - b))


@njit_serial
def log_down_chunk(nb, kind, ptr, ch, logw, V, D):
    """Backward pass: ``D[node, b]`` = log dS_root/dS_node for rows of the chunk."""
    N = kind.shape[0]
    for n in range(N):
        for b in range(nb):
            D[n, b] = NEG_INF
    for b in range(nb):
        D[N - 1, b] = 0.0
    for n in range(N - 1, -1, -1):
        k = kind[n]
        if k == 2:
            for e in range(ptr[n], ptr[n + 1]):
                c = ch[e]
                for b in range(nb):
                    d = D[n, b]
                    if d != NEG_INF:
                        D[c, b] = _logaddexp(D[c, b], d + logw[e])
        elif k == 3:
            e0 = ptr[n]
            e1 = ptr[n + 1]
            for b in range(nb):
                d = D[n, b]
                if d == NEG_INF:
                    continue
                total = 0.0
                nzero = 0
                for e in range(e0, e1):
                    v = V[ch[e], b]
                    if v == NEG_INF:
                        nzero += 1
                    else:
                        total += v
                for e in range(e0, e1):
                    c = ch[e]
                    v = V[c, b]
                    if nzero == 0:
                        others = total - v
                    elif nzero == 1 and v == NEG_INF:
                        others = total
                    else:
                        continue
                    D[c, b] = _logaddexp(D[c, b], d + others)


def _backward_kernel(X, LP, B, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col, sum_pos,
                    sedge, n_sedge, want_full, sel, WS_V, WS_D, full_out, counts, leaf_resp, ll, t0, t1):
    """Derivative pass over all rows.

    Writes ``ll`` (root log values); if ``want_full`` writes
    ``full_out[row, i] = log dS/dS_n - log S`` (= log d log S / d S_n) of the nodes
    ``n = sel[i]``;
    accumulates per-thread expected edge counts ``counts[t, sum_edge]`` and leaf
    responsibilities ``leaf_resp[row, col]`` for generic leaves (if its width > 0).
    """
    n = X.shape[0]
    T = WS_V.shape[0]
    N = kind.shape[0]
    nchunks = (n + B - 1) // B
    root = N - 1
    dummy = np.zeros((1, 1), dtype=ARG_DTYPE)
    do_leaf = leaf_resp.shape[1] > 0
    for t in range(t0, t1):  # this call's threads of T (spnkit._threads)
        V = WS_V[t]
        D = WS_D[t]
        for ci in range(t, nchunks, T):
            r0 = ci * B
            nb = min(B, n - r0)
            log_up_chunk(X, LP, r0, nb, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col,
                         sum_pos, False, False, True, V, dummy)
            log_down_chunk(nb, kind, ptr, ch, logw, V, D)
            for b in range(nb):
                ll[r0 + b] = V[root, b]
            if want_full:
                for b in range(nb):
                    lr = V[root, b]
                    for i in range(sel.shape[0]):
                        full_out[r0 + b, i] = D[sel[i], b] - lr
            for m in range(N):
                k = kind[m]
                if k == 2:
                    for e in range(ptr[m], ptr[m + 1]):
                        c = ch[e]
                        acc = 0.0
                        for b in range(nb):
                            lr = V[root, b]
                            if lr != NEG_INF:
                                z = D[m, b] + logw[e] + V[c, b] - lr
                                if z != NEG_INF:
                                    acc += math.exp(z)
                        counts[t, sedge[e]] += acc
                elif k == 1 and do_leaf:
                    col = leaf_col[m]
                    for b in range(nb):
                        lr = V[root, b]
                        z = D[m, b] + V[m, b] - lr
                        leaf_resp[r0 + b, col] = (
                            math.exp(z) if (lr != NEG_INF and z != NEG_INF) else 0.0
                        )


def _sample_kernel(X, LP, B, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col, sum_pos,
                  seed, row0, WS_V, WS_R, out, leaf_of, ll, t0, t1):
    """Ancestral sampling from P(missing | observed) for every row of ``X``.

    Upward sum pass with the evidence, then top-down: a sum picks child c with
    probability w_c S_c / S_sum (exact posterior), a product visits all children.
    Missing indicator variables get the reached indicator's state; for generic
    leaves ``leaf_of[row, var]`` receives the reached leaf's column (drawn later by
    the leaf type's vectorised ``sample``). Draws depend on (seed, ``row0`` + row,
    node) only, so splitting a batch into calls does not change them.
    """
    n = X.shape[0]
    T = WS_V.shape[0]
    N = kind.shape[0]
    nchunks = (n + B - 1) // B
    root = N - 1
    dummy = np.zeros((1, 1), dtype=ARG_DTYPE)
    dummy_counts = np.zeros(1)
    dummy_sedge = np.zeros(1, dtype=np.int32)
    for t in range(t0, t1):  # this call's threads of T (spnkit._threads)
        V = WS_V[t]
        R = WS_R[t]
        live = np.zeros(B, dtype=np.uint8)
        for ci in range(t, nchunks, T):
            r0 = ci * B
            nb = min(B, n - r0)
            log_up_chunk(X, LP, r0, nb, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col,
                         sum_pos, False, False, True, V, dummy)
            for b in range(nb):
                ll[r0 + b] = V[root, b]
                live[b] = 1 if V[root, b] != NEG_INF else 0
            sweep_down(r0, nb, kind, ptr, ch, leaf_var, leaf_state, leaf_col, sum_pos, dummy,
                       logw, V, seed, row0, X, out, leaf_of, R, live, dummy_counts,
                       dummy_sedge, False, True, 0)


log_likelihood_kernel = njit_serial(_log_likelihood_kernel)


backward_kernel = njit_serial(_backward_kernel)


sample_kernel = njit_serial(_sample_kernel)
