"""Fast E-step kernels for EM: scaled upward pass + flow backward / max downward.

They work on the compiled network's scale-group layout (see
``spnkit/kernels/scaled.py``): every node value is ``M[n, b] * exp(SC[g(n), b])``
with ``M`` linear (float64 here) and one log-scale per group and row, so a sum
edge costs one multiply-add and only one exp per (group, child group, row) is
needed.

Soft EM (``flow_counts_kernel``): the backward pass propagates *flows*
``F_n = S_n (dS/dS_n) / S = P(node n is used | x)`` (all in [0, 1], no scaling
needed): ``F_root = 1``; a product passes its flow to every child; a sum k passes
``F_k w_kc S_c / S_k`` to child c, which is also the expected count of edge (k, c).
With ``S_c / S_k = (M_c / M_k) exp(SC[g(c)] - SC[g(k)])`` this is again one
multiply-add per edge and row. Rows of probability zero contribute nothing.

Hard EM uses the network's own MPE kernel (``CompiledSPN.hard_em_statistics``,
:mod:`spnkit.kernels.downward`), so ``fit`` sees the counts and tie-breaks of
``net.mpe_counts``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .. import compiled as _compiled
from .._numba_config import njit_parallel, njit_serial, num_threads

CHUNK = 64
#: node values and flows are stored in float32 (in [0, 1] after group scaling;
#: accumulations are done in float64): half the memory traffic of float64
VALUE_DTYPE = np.float32


@njit_serial
def _upward(X, LP, r0, nb, gkind, gstart, gin_ptr, gin, ptr, ch, wl, egrp, leaf_var,
            leaf_state, leaf_col, maxmode, rec, weighted, sum_pos, gdense, M, SC, FAC, ARG, A,
            BEST, AM):
    G = gkind.shape[0]
    acc = np.empty(nb, dtype=M.dtype)
    best = np.empty(nb, dtype=M.dtype)
    am = np.empty(nb, dtype=np.int32)
    gmax = np.empty(nb, dtype=M.dtype)
    sstar = np.empty(nb)
    for g in range(G):
        gk = gkind[g]
        n0 = gstart[g]
        n1 = gstart[g + 1]
        if gk == 0:
            for b in range(nb):
                SC[g, b] = 0.0
            for n in range(n0, n1):
                var = leaf_var[n]
                st = np.float64(leaf_state[n])
                for b in range(nb):
                    x = X[r0 + b, var]
                    M[n, b] = 1.0 if (x < 0.0 or x == st) else 0.0
        elif gk == 1:
            for b in range(nb):
                s = -np.inf
                for n in range(n0, n1):
                    s = max(s, LP[r0 + b, leaf_col[n]])
                SC[g, b] = s
                for n in range(n0, n1):
                    M[n, b] = 0.0 if s == -np.inf else math.exp(LP[r0 + b, leaf_col[n]] - s)
        elif gk == 3:
            for b in range(nb):
                SC[g, b] = 0.0
            for i in range(gin_ptr[g], gin_ptr[g + 1]):
                h = gin[i]
                for b in range(nb):
                    SC[g, b] += SC[h, b]
            for n in range(n0, n1):
                e0 = ptr[n]
                c0 = ch[e0]
                if ptr[n + 1] - e0 == 2:
                    c1 = ch[e0 + 1]
                    for b in range(nb):
                        M[n, b] = M[c0, b] * M[c1, b]
                    continue
                for b in range(nb):
                    M[n, b] = M[c0, b]
                for e in range(e0 + 1, ptr[n + 1]):
                    c = ch[e]
                    for b in range(nb):
                        M[n, b] *= M[c, b]
        else:
            i0 = gin_ptr[g]
            i1 = gin_ptr[g + 1]
            for b in range(nb):
                sstar[b] = -np.inf
                gmax[b] = 0.0
            for i in range(i0, i1):
                h = gin[i]
                for b in range(nb):
                    sstar[b] = max(sstar[b], SC[h, b])
            # one child group: children share the scale sstar, no factor needed
            single = i1 - i0 == 1
            if not single:
                for i in range(i0, i1):
                    h = gin[i]
                    for b in range(nb):
                        sh = SC[h, b]
                        FAC[h, b] = 0.0 if sh == -np.inf else math.exp(sh - sstar[b])
            if gdense[g] != 0:
                _dense_up(M, FAC, n0, n1, ptr, ch, wl, egrp, nb, maxmode, rec, weighted,
                          sum_pos, ARG, A, BEST, AM, gmax, single)
            for n in range(n0, n1 if gdense[g] == 0 else n0):
                for b in range(nb):
                    acc[b] = 0.0
                if rec:
                    for b in range(nb):
                        best[b] = -1.0
                        am[b] = 0
                e0 = ptr[n]
                for e in range(e0, ptr[n + 1]):
                    c = ch[e]
                    w = wl[e]
                    h = egrp[e]
                    if rec:
                        j = e - e0
                        for b in range(nb):
                            u = M[c, b] if single else M[c, b] * FAC[h, b]
                            t = w * u
                            if maxmode:
                                acc[b] = max(acc[b], t)
                            else:
                                acc[b] += t
                            crit = t if weighted else u
                            better = crit > best[b]
                            best[b] = crit if better else best[b]
                            am[b] = j if better else am[b]
                    elif maxmode:
                        if single:
                            for b in range(nb):
                                acc[b] = max(acc[b], w * M[c, b])
                        else:
                            for b in range(nb):
                                acc[b] = max(acc[b], w * M[c, b] * FAC[h, b])
                    elif single:
                        for b in range(nb):
                            acc[b] += w * M[c, b]
                    else:
                        for b in range(nb):
                            acc[b] += w * M[c, b] * FAC[h, b]
                for b in range(nb):
                    M[n, b] = acc[b]
                    gmax[b] = max(gmax[b], acc[b])
                if rec:
                    sp = sum_pos[n]
                    for b in range(nb):
                        ARG[sp, b] = am[b]
            for b in range(nb):
                mx = gmax[b]
                if mx > 0.0:
                    SC[g, b] = sstar[b] + math.log(mx)
                    acc[b] = 1.0 / mx
                else:
                    SC[g, b] = -np.inf
                    acc[b] = 0.0
            for n in range(n0, n1):
                for b in range(nb):
                    M[n, b] *= acc[b]


@njit_serial
def _dense_up(M, FAC, n0, n1, ptr, ch, wl, egrp, nb, maxmode, rec, weighted, sum_pos, ARG, A,
              BEST, AM, gmax, single):
    """Sums n0..n1 sharing one child list: each child row is read once for all K sums."""
    K = n1 - n0
    e0 = ptr[n0]
    C = ptr[n0 + 1] - e0
    u = np.empty(nb, dtype=M.dtype)
    for k in range(K):
        for b in range(nb):
            A[k, b] = 0.0
            BEST[k, b] = -1.0
            AM[k, b] = 0
    for j in range(C):
        c = ch[e0 + j]
        h = egrp[e0 + j]
        if single and not rec:
            for k in range(K):
                w = wl[e0 + k * C + j]
                if maxmode:
                    for b in range(nb):
                        A[k, b] = max(A[k, b], w * M[c, b])
                else:
                    for b in range(nb):
                        A[k, b] += w * M[c, b]
            continue
        for b in range(nb):
            u[b] = M[c, b] if single else M[c, b] * FAC[h, b]
        for k in range(K):
            w = wl[e0 + k * C + j]
            if rec:
                for b in range(nb):
                    t = w * u[b]
                    if maxmode:
                        A[k, b] = max(A[k, b], t)
                    else:
                        A[k, b] += t
                    crit = t if weighted else u[b]
                    better = crit > BEST[k, b]
                    BEST[k, b] = crit if better else BEST[k, b]
                    AM[k, b] = j if better else AM[k, b]
            elif maxmode:
                for b in range(nb):
                    A[k, b] = max(A[k, b], w * u[b])
            else:
                for b in range(nb):
                    A[k, b] += w * u[b]
    for k in range(K):
        n = n0 + k
        for b in range(nb):
            M[n, b] = A[k, b]
            gmax[b] = max(gmax[b], A[k, b])
        if rec:
            sp = sum_pos[n]
            for b in range(nb):
                ARG[sp, b] = AM[k, b]


@njit_serial
def _dense_down(M, F, FAC, n0, n1, ptr, ch, wl, egrp, sedge, nb, Q, f, cnt):
    """Flow backward through a dense sum group (child rows read once)."""
    K = n1 - n0
    e0 = ptr[n0]
    C = ptr[n0 + 1] - e0
    anyf = False
    single = True
    h0 = egrp[e0]
    for j in range(1, C):
        if egrp[e0 + j] != h0:
            single = False
            break
    for k in range(K):
        n = n0 + k
        for b in range(nb):
            mk = M[n, b]
            Q[k, b] = F[n, b] / mk if mk > 0.0 else 0.0
            if single:  # fold the one child-group factor into Q
                Q[k, b] *= FAC[h0, b]
            if Q[k, b] != 0.0:
                anyf = True
    if not anyf:
        return
    u = np.empty(nb, dtype=M.dtype)
    for j in range(C):
        c = ch[e0 + j]
        h = egrp[e0 + j]
        for b in range(nb):
            u[b] = M[c, b] if single else M[c, b] * FAC[h, b]
            f[b] = 0.0
        for k in range(K):
            e = e0 + k * C + j
            w = wl[e]
            s = 0.0
            for b in range(nb):
                tt = w * u[b] * Q[k, b]
                f[b] += tt
                s += tt
            cnt[sedge[e]] += s
        for b in range(nb):
            F[c, b] += f[b]


@njit_parallel
def flow_counts_kernel(X, LP, B, gkind, gstart, gin_ptr, gin, ptr, ch, wl, egrp, sedge,
                       leaf_var, leaf_state, leaf_col, sum_pos, node_grp, gdense, kmax,
                       want_resp, WS_M, WS_F, WS_SC, WS_FAC, counts, ll, resp):
    """Expected sum-edge counts (per thread in ``counts[t]``), root log values, leaf flows."""
    n = X.shape[0]
    T = WS_M.shape[0]
    N = ptr.shape[0] - 1
    root = N - 1
    groot = node_grp[root]
    G = gkind.shape[0]
    nchunks = (n + B - 1) // B
    dummy = np.zeros((1, 1), dtype=np.int32)
    for t in prange(T):
        M = WS_M[t]
        F = WS_F[t]
        SC = WS_SC[t]
        FAC = WS_FAC[t]
        cnt = counts[t]
        q = np.empty(B, dtype=M.dtype)
        f = np.empty(B, dtype=M.dtype)
        A = np.empty((kmax, B), dtype=M.dtype)
        BEST = np.empty((kmax, B), dtype=M.dtype)
        AM = np.empty((kmax, B), dtype=np.int32)
        for ci in range(t, nchunks, T):
            r0 = ci * B
            nb = min(B, n - r0)
            _upward(X, LP, r0, nb, gkind, gstart, gin_ptr, gin, ptr, ch, wl, egrp, leaf_var,
                    leaf_state, leaf_col, False, False, True, sum_pos, gdense, M, SC, FAC,
                    dummy, A, BEST, AM)
            for nn in range(N):
                for b in range(nb):
                    F[nn, b] = 0.0
            for b in range(nb):
                m = M[root, b]
                if m > 0.0 and SC[groot, b] > -np.inf:
                    ll[r0 + b] = math.log(m) + SC[groot, b]
                    F[root, b] = 1.0
                else:
                    ll[r0 + b] = -np.inf
            for g in range(G - 1, -1, -1):
                gk = gkind[g]
                n0 = gstart[g]
                n1 = gstart[g + 1]
                if gk == 3:
                    for p in range(n0, n1):
                        for e in range(ptr[p], ptr[p + 1]):
                            c = ch[e]
                            for b in range(nb):
                                F[c, b] += F[p, b]
                elif gk == 2:
                    for i in range(gin_ptr[g], gin_ptr[g + 1]):
                        h = gin[i]
                        for b in range(nb):
                            sh = SC[h, b]
                            sg = SC[g, b]
                            FAC[h, b] = 0.0 if (sh == -np.inf or sg == -np.inf) \
                                else math.exp(sh - sg)
                    if gdense[g] != 0:
                        _dense_down(M, F, FAC, n0, n1, ptr, ch, wl, egrp, sedge, nb, A, f, cnt)
                        continue
                    single = gin_ptr[g + 1] - gin_ptr[g] == 1
                    h0 = gin[gin_ptr[g]]
                    for k in range(n0, n1):
                        anyf = False
                        for b in range(nb):
                            mk = M[k, b]
                            q[b] = F[k, b] / mk if mk > 0.0 else 0.0
                            if single:  # fold the one child-group factor into q
                                q[b] *= FAC[h0, b]
                            if q[b] != 0.0:
                                anyf = True
                        if not anyf:
                            continue
                        for e in range(ptr[k], ptr[k + 1]):
                            c = ch[e]
                            h = egrp[e]
                            w = wl[e]
                            s = 0.0
                            if single:
                                for b in range(nb):
                                    tt = w * M[c, b] * q[b]
                                    F[c, b] += tt
                                    s += tt
                            else:
                                for b in range(nb):
                                    tt = w * M[c, b] * FAC[h, b] * q[b]
                                    F[c, b] += tt
                                    s += tt
                            cnt[sedge[e]] += s
                elif gk == 1 and want_resp:
                    for nn in range(n0, n1):
                        col = leaf_col[nn]
                        for b in range(nb):
                            resp[r0 + b, col] = F[nn, b]


def _layout(net):
    """The kernels' arguments, from the network's public layout and weights."""
    L = net.layout
    wl = np.ones(L.child_idx.shape[0], dtype=VALUE_DTYPE)
    wl[L.sum_edge_pos] = net.weights
    return (L.group_kind, L.group_ptr, L.group_in_ptr, L.group_in, L.child_ptr,
            L.child_idx, wl, L.edge_group, L.sum_edge_of, L.leaf_var, L.leaf_state,
            L.leaf_col, L.sum_pos, L.node_grp, L.dense_groups, L.max_dense)


def supported(net) -> bool:
    """Whether ``net`` exposes the scale-group layout these kernels run on."""
    return hasattr(net, "layout") and hasattr(net, "leaf_log_values")


def expected_counts(net, Xf: np.ndarray, want_resp: bool = False):
    """(counts per sum edge, per-row log-likelihood, leaf responsibilities or None)."""
    (gkind, gstart, gin_ptr, gin, ptr, ch, wl, egrp, sedge, lvar, lstate, lcol, spos,
     ngrp, dense, kmax) = _layout(net)
    n = Xf.shape[0]
    E = net.weights.size
    N = net.num_nodes
    G = gkind.shape[0]
    T = max(1, min(num_threads(), (n + CHUNK - 1) // CHUNK))
    counts = np.zeros((T, max(E, 1)))
    ll = np.empty(n)
    ng = max(net.layout.num_generic, 1)
    resp = np.zeros((n, ng)) if want_resp else np.zeros((1, 1))
    WS_M = np.empty((T, N, CHUNK), dtype=VALUE_DTYPE)
    WS_F = np.empty((T, N, CHUNK), dtype=VALUE_DTYPE)
    WS_SC = np.empty((T, G, CHUNK))
    WS_FAC = np.empty((T, G, CHUNK), dtype=VALUE_DTYPE)
    for s in range(0, n, _compiled.ROWS_PER_CALL):
        Xc = np.ascontiguousarray(Xf[s:s + _compiled.ROWS_PER_CALL])
        LP = np.ascontiguousarray(net.leaf_log_values(Xc, False))
        r = resp[s:s + _compiled.ROWS_PER_CALL] if want_resp else resp
        flow_counts_kernel(Xc, LP, CHUNK, gkind, gstart, gin_ptr, gin, ptr, ch, wl, egrp, sedge,
                           lvar, lstate, lcol, spos, ngrp, dense, kmax, want_resp, WS_M, WS_F, WS_SC,
                           WS_FAC, counts, ll[s:s + _compiled.ROWS_PER_CALL], r)
    counts = counts.sum(axis=0)[:E]
    bad = np.flatnonzero(~np.isfinite(ll))
    if bad.size and hasattr(net, "expected_counts"):
        # float32 underflow or a true zero: redo these rows on the float64 log path
        c2, _ = net.expected_counts(Xf[bad])
        counts += c2
        ll[bad] = net.log_likelihood(Xf[bad], method="log")
    return counts, ll, (resp if want_resp else None)
