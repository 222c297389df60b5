"""Fast upward pass: scaled linear-domain float32 arithmetic (the default path).

Every node value is ``m[node, b] * exp(s[group(node), b])``: ``m`` is a float32 in
[0, 1] and ``s`` a float64 log-scale per sample shared by a *scale group* of nodes
chosen at compile time:

- group 0: indicators (scale 0, m in {0, 1});
- one group per variable for generic leaves (scale = max log value of its leaves);
- products with the same multiset of child groups share a group whose scale is the
  sum of the child groups' scales (no transcendental);
- sums with the same scope and the same set of child groups share a group; each is
  computed as ``sum_c w_c m_c exp(s_g(c) - s*)`` (one exp per distinct child group
  per sample, none per edge), then the group is renormalised by its per-sample
  maximum M (one log per group per sample): ``s = s* + log M``.

So a sum edge costs one fused multiply-add over a contiguous batch row, and the
network needs about one exp and one log per *group* per sample (a few thousand on
the DGSM network instead of 55k). A sample whose group maximum falls below
``FLAG_BELOW`` (possible float32 underflow, or an exact zero) is flagged; the caller
recomputes flagged rows with the float64 log-space path, so results are exact to
float32 rounding and zero-probability rows give -inf exactly.

Group kinds: 0 indicator/unit, 1 leaf-variable, 2 sum, 3 product.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .._numba_config import njit_parallel, njit_serial

GROUP_UNIT = 0
GROUP_LEAF = 1
GROUP_SUM = 2
GROUP_PRODUCT = 3

FLAG_BELOW = 1e-30


@njit_serial
def scaled_up_chunk(X, LP, r0, nb, gkind, gstart, gin_ptr, gin, ptr, ch, wlin, egrp, leaf_var,
                    leaf_state, leaf_col, sum_pos, maxmode, rec, weighted, M, SC, FAC, XT,
                    acc, best, am, gmax, sstar, flag, arg):
    """Upward pass of rows r0..r0+nb; returns nothing, fills M, SC (and ``arg``)."""
    G = gkind.shape[0]
    nv = XT.shape[0]
    for v in range(nv):
        for b in range(nb):
            XT[v, b] = X[r0 + b, v]
    for b in range(nb):
        flag[b] = 0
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
                    x = XT[var, b]
                    M[n, b] = np.float32(1.0) if (x < 0.0 or x == st) else np.float32(0.0)
        elif gk == 1:
            for b in range(nb):
                s = -np.inf
                for n in range(n0, n1):
                    lp = LP[r0 + b, leaf_col[n]]
                    s = max(s, lp)
                if s == -np.inf:
                    SC[g, b] = -np.inf
                    for n in range(n0, n1):
                        M[n, b] = 0.0
                else:
                    SC[g, b] = s
                    for n in range(n0, n1):
                        M[n, b] = math.exp(LP[r0 + b, leaf_col[n]] - s)
        elif gk == 3:
            for b in range(nb):
                SC[g, b] = 0.0
            for i in range(gin_ptr[g], gin_ptr[g + 1]):
                h = gin[i]
                for b in range(nb):
                    SC[g, b] += SC[h, b]
            for n in range(n0, n1):
                e0 = ptr[n]
                e1 = ptr[n + 1]
                if e1 - e0 == 2:
                    c0 = ch[e0]
                    c1 = ch[e0 + 1]
                    for b in range(nb):
                        M[n, b] = M[c0, b] * M[c1, b]
                else:
                    c0 = ch[e0]
                    for b in range(nb):
                        M[n, b] = M[c0, b]
                    for e in range(e0 + 1, e1):
                        c = ch[e]
                        for b in range(nb):
                            M[n, b] *= M[c, b]
        else:
            i0 = gin_ptr[g]
            i1 = gin_ptr[g + 1]
            single = i1 - i0 == 1
            if single:
                h = gin[i0]
                for b in range(nb):
                    sstar[b] = SC[h, b]
            else:
                for b in range(nb):
                    sstar[b] = -np.inf
                for i in range(i0, i1):
                    h = gin[i]
                    for b in range(nb):
                        sstar[b] = max(sstar[b], SC[h, b])
                for i in range(i0, i1):
                    h = gin[i]
                    for b in range(nb):
                        sh = SC[h, b]
                        FAC[h, b] = 0.0 if sh == -np.inf else math.exp(sh - sstar[b])
            for b in range(nb):
                gmax[b] = 0.0
            for n in range(n0, n1):
                e0 = ptr[n]
                e1 = ptr[n + 1]
                for b in range(nb):
                    acc[b] = 0.0
                if rec:
                    for b in range(nb):
                        best[b] = -1.0
                        am[b] = 0
                for e in range(e0, e1):
                    c = ch[e]
                    w = wlin[e]
                    j = e - e0
                    if single:
                        if maxmode:
                            if rec:
                                for b in range(nb):
                                    t = w * M[c, b]
                                    acc[b] = max(acc[b], t)
                                    crit = t if weighted else M[c, b]
                                    if crit > best[b]:
                                        best[b] = crit
                                        am[b] = j
                            else:
                                for b in range(nb):
                                    t = w * M[c, b]
                                    acc[b] = max(acc[b], t)
                        else:
                            if rec:
                                for b in range(nb):
                                    t = w * M[c, b]
                                    acc[b] += t
                                    crit = t if weighted else M[c, b]
                                    if crit > best[b]:
                                        best[b] = crit
                                        am[b] = j
                            else:
                                for b in range(nb):
                                    acc[b] += w * M[c, b]
                    else:
                        h = egrp[e]
                        for b in range(nb):
                            u = M[c, b] * FAC[h, b]
                            t = w * u
                            if maxmode:
                                acc[b] = max(acc[b], t)
                            else:
                                acc[b] += t
                            if rec:
                                crit = t if weighted else u
                                if crit > best[b]:
                                    best[b] = crit
                                    am[b] = j
                for b in range(nb):
                    M[n, b] = acc[b]
                    gmax[b] = max(gmax[b], acc[b])
                if rec:
                    sp = sum_pos[n]
                    for b in range(nb):
                        arg[sp, b] = am[b]
            for b in range(nb):
                mx = gmax[b]
                if mx > 0.0:
                    SC[g, b] = sstar[b] + math.log(mx)
                    acc[b] = 1.0 / mx
                else:
                    SC[g, b] = -np.inf
                    acc[b] = 0.0
                if mx < FLAG_BELOW:
                    flag[b] = 1
            for n in range(n0, n1):
                for b in range(nb):
                    M[n, b] *= acc[b]


@njit_serial
def root_log(M, SC, root, groot, nb, r0, out, flag, out_flag):
    for b in range(nb):
        m = M[root, b]
        out[r0 + b] = (math.log(m) + SC[groot, b]) if m > 0.0 else -np.inf
        out_flag[r0 + b] = flag[b]


@njit_parallel
def scaled_ll_kernel(X, LP, B, gkind, gstart, gin_ptr, gin, ptr, ch, wlin, egrp, leaf_var,
                     leaf_state, leaf_col, sum_pos, node_grp, maxmode, WS_M, WS_SC, WS_FAC,
                     WS_XT, WS_VEC, WS_V64, WS_I, out, out_flag):
    """Root log value of every row (scaled float32 path); ``out_flag`` marks rows to redo."""
    n = X.shape[0]
    T = WS_M.shape[0]
    nchunks = (n + B - 1) // B
    root = ptr.shape[0] - 2
    groot = node_grp[root]
    dummy = np.zeros((1, 1), dtype=np.int32)
    for t in prange(T):
        M = WS_M[t]
        vec = WS_VEC[t]
        for ci in range(t, nchunks, T):
            r0 = ci * B
            nb = min(B, n - r0)
            scaled_up_chunk(X, LP, r0, nb, gkind, gstart, gin_ptr, gin, ptr, ch, wlin, egrp,
                            leaf_var, leaf_state, leaf_col, sum_pos, maxmode, False, True,
                            M, WS_SC[t], WS_FAC[t], WS_XT[t], vec[0], vec[1], WS_I[t, 0],
                            vec[2], WS_V64[t, 0], WS_I[t, 1], dummy)
            root_log(M, WS_SC[t], root, groot, nb, r0, out, WS_I[t, 1], out_flag)
