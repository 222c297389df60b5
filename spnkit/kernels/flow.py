"""Backward pass on top of the scaled upward chunk: derivatives, flows, soft-EM counts.

After :func:`spnkit.kernels.scaled.scaled_up_chunk` every node value is
``S_n = M_n * 2**SC[g(n)]``. The backward pass computes, per node and row, the
*scaled derivative* ``G_n = (dS/dS_n) / S * 2**SC[g(n)]`` (float64, node-major
``Gd[n, b]``):

- root: ``G = 1 / M_root``;
- sum ``k`` (group ``g``) to child ``c`` (group ``h``): ``G_c += w_kc G_k 2**(SC[h] - SC[g])``
  (one power-of-two factor per (group, child group, row), built with ``ldexp``);
- product ``p`` to child ``c``: ``G_c += G_p * prod_{c' != c} M_c'`` (a product's
  scale is the sum of its children's, so no factor);
- tracked product ``p`` (group kind 4, whose scale also holds its own exponent) to
  child ``c``: ``G_c += G_p * M_p / M_c`` (the product of the other factors, in the
  scale of ``c``; 0 when ``M_c = 0``, where the product and so its flow are 0).

From it: the flow ``F_n = G_n M_n = P(node n is used | x)``, the expected count of
sum edge ``(k, c)``: ``w_kc G_k 2**(SC[h] - SC[g]) M_c``, leaf responsibilities
``F_leaf``, and ``log(d log S / d S_n) = log G_n - SC[g(n)] ln 2``. Virtual products
(no buffer row) get their value recomputed from their children's rows.

A row is flagged (``out_flag``; the caller redoes it on the float64 log-space path)
when the upward pass flagged it, when its root is zero, or -- for derivatives,
which need scales for every node -- when a group's scale is zero or a factor is out
of float64 range. Flagged rows contribute nothing to counts.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba_config import njit_serial
from .scaled import LN2, SCALE_ZERO, root_log, scaled_up_chunk
from .walk import ARG_DTYPE


@njit_serial
def _push_product(f0, f1, erow, M, Gd, nb, gv, XW, PS):
    """Product with factor rows erow[f0:f1] and scaled derivative ``gv``: ``Gd[r_i] += gv
    * prod_{j != i} M[r_j]`` (vectorised over the batch for small fan-in)."""
    k = f1 - f0
    if k == 2:
        ra = erow[f0]
        rb = erow[f0 + 1]
        for b in range(nb):
            Gd[ra, b] += gv[b] * M[rb, b]
            Gd[rb, b] += gv[b] * M[ra, b]
    elif k <= 6:
        for i in range(f0, f1):
            for b in range(nb):
                XW[b] = gv[b]
            for f in range(f0, f1):
                if f != i:
                    rf = erow[f]
                    for b in range(nb):
                        XW[b] *= M[rf, b]
            ri = erow[i]
            for b in range(nb):
                Gd[ri, b] += XW[b]
    else:
        for b in range(nb):
            if gv[b] == 0.0:
                continue
            # suffix products into PS, then a running prefix product
            suf = 1.0
            for f in range(f1 - 1, f0 - 1, -1):
                PS[f - f0] = suf
                suf *= M[erow[f], b]
            pre = gv[b]
            for f in range(f0, f1):
                Gd[erow[f], b] += pre * PS[f - f0]
                pre *= M[erow[f], b]


@njit_serial
def _push_tracked(p, ptr, erow, mrow, M, Gd, nb, XW):
    """Tracked product ``p``: ``Gd[r_c] += Gd[r_p] * M_p / M_c`` for every factor c."""
    rp = mrow[p]
    for b in range(nb):
        XW[b] = Gd[rp, b] * M[rp, b]
    for f in range(ptr[p], ptr[p + 1]):
        rc = erow[f]
        for b in range(nb):
            m = np.float64(M[rc, b])
            Gd[rc, b] += XW[b] / m if m > 0.0 else 0.0


@njit_serial
def _block_back(bn0, bn1, ptr, ch, wlin, egrp, mrow, erow, sedge, nb, strict, M, Gd, GP, FAC,
                Q, SCR, cnt):
    """Backward through sums bn0..bn1 that share one child list (child rows read once).

    A virtual product child passes its derivative straight on to its factors (and,
    when ``strict``, keeps it in ``GP`` for the log derivatives).
    """
    K = bn1 - bn0
    e0 = ptr[bn0]
    C = ptr[bn0 + 1] - e0
    XV = SCR[1]
    AC = SCR[2]
    XW = SCR[3]
    live = False
    E = ch.shape[0]
    for k in range(K):
        rk = mrow[bn0 + k]
        # the upward pass divides by the evaluated weight sum wlin[E + node] (~1)
        iden = 1.0 / wlin[E + bn0 + k]
        for b in range(nb):
            Q[k, b] = Gd[rk, b] * iden
            if Q[k, b] != 0.0:
                live = True
    if not live:
        return
    for j in range(C):
        e = e0 + j
        c = ch[e]
        h = egrp[e]
        rc = erow[e]
        # XV = the child's value times its group factor; AC = sum_k w_kj G_k
        if rc >= 0:
            for b in range(nb):
                XV[b] = M[rc, b] * FAC[h, b]
        else:
            f0 = ptr[c]
            ra = erow[f0]
            for b in range(nb):
                XV[b] = M[ra, b] * FAC[h, b]
            for f in range(f0 + 1, ptr[c + 1]):
                ra = erow[f]
                for b in range(nb):
                    XV[b] *= M[ra, b]
        # AC = sum_k w_kj Q_k and each edge's count sum_b w_kj Q_k XV, four sums
        # at a time (fewer, longer loops)
        for b in range(nb):
            AC[b] = 0.0
        k = 0
        while k + 4 <= K:
            ek = e0 + k * C + j
            w0 = np.float64(wlin[ek])
            w1 = np.float64(wlin[ek + C])
            w2 = np.float64(wlin[ek + 2 * C])
            w3 = np.float64(wlin[ek + 3 * C])
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            for b in range(nb):
                t0 = w0 * Q[k, b]
                t1 = w1 * Q[k + 1, b]
                t2 = w2 * Q[k + 2, b]
                t3 = w3 * Q[k + 3, b]
                xv = XV[b]
                a = (t0 + t1) + (t2 + t3)
                AC[b] += a
                s0 += t0 * xv
                s1 += t1 * xv
                s2 += t2 * xv
                s3 += t3 * xv
            cnt[sedge[ek]] += s0
            cnt[sedge[ek + C]] += s1
            cnt[sedge[ek + 2 * C]] += s2
            cnt[sedge[ek + 3 * C]] += s3
            k += 4
        while k < K:
            ek = e0 + k * C + j
            w = np.float64(wlin[ek])
            s = 0.0
            for b in range(nb):
                t = w * Q[k, b]
                AC[b] += t
                s += t * XV[b]
            cnt[sedge[ek]] += s
            k += 1
        for b in range(nb):
            AC[b] *= FAC[h, b]
        if rc >= 0:
            for b in range(nb):
                Gd[rc, b] += AC[b]
        else:
            if strict:
                for b in range(nb):
                    GP[c, b] += AC[b]
            f0 = ptr[c]
            if ptr[c + 1] - f0 == 2:
                # (inline: a helper call per child costs reference counts per array)
                ra = erow[f0]
                rb = erow[f0 + 1]
                for b in range(nb):
                    Gd[ra, b] += AC[b] * M[rb, b]
                    Gd[rb, b] += AC[b] * M[ra, b]
            else:
                _push_product(f0, ptr[c + 1], erow, M, Gd, nb, AC, XW, SCR[0])


@njit_serial
def scaled_flow_chunk(nb, gkind, gstart, gin_ptr, gin, bend, ptr, ch, wlin, egrp, mrow, erow,
                      gslot, node_grp, sedge, strict, M, SC, Gd, GP, FAC, SCR, Q, cnt, flag):
    """Scaled derivatives of the chunk's rows; adds expected edge counts to ``cnt``.

    ``Gd[buffer row, b]``: scaled derivative of every stored node; ``GP[node, b]``
    (only when ``strict``): that of virtual products. ``flag[b]`` set on entry: the
    row is skipped (zero flow). ``strict``: also flag rows whose derivatives cannot
    be represented (zero group scale, factor overflow). ``SCR``: float64 scratch rows
    (4, >= max(max fan-in, nb)); ``Q``: (max block, >= nb).
    """
    N = ptr.shape[0] - 1
    G = gkind.shape[0]
    root = N - 1
    sroot = gslot[node_grp[root]]
    rr = mrow[root]
    for r in range(Gd.shape[0]):
        for b in range(nb):
            Gd[r, b] = 0.0
    if strict:
        for n in range(N):
            if mrow[n] < 0:
                for b in range(nb):
                    GP[n, b] = 0.0
    for b in range(nb):
        m = np.float64(M[rr, b])
        if flag[b] == 0 and m > 0.0 and SC[sroot, b] > SCALE_ZERO:
            Gd[rr, b] = 1.0 / m
        elif flag[b] == 0:
            flag[b] = 1
    if strict:
        for g in range(G):
            sl = gslot[g]
            for b in range(nb):
                if SC[sl, b] <= SCALE_ZERO:
                    flag[b] = 1
        for b in range(nb):
            if flag[b] != 0:
                Gd[rr, b] = 0.0
    for g in range(G - 1, -1, -1):
        gk = gkind[g]
        n0 = gstart[g]
        n1 = gstart[g + 1]
        if gk == 2:
            for i in range(gin_ptr[g], gin_ptr[g + 1]):
                h = gin[i]
                for b in range(nb):
                    sg = SC[gslot[g], b]
                    sh = SC[gslot[h], b]
                    d = sh - sg
                    if sg <= SCALE_ZERO or sh <= SCALE_ZERO or d < -1074:
                        FAC[h, b] = 0.0
                    elif d > 1000:
                        FAC[h, b] = 0.0
                        flag[b] = 1
                    else:
                        FAC[h, b] = math.ldexp(1.0, d)
            bn0 = n0
            while bn0 < n1:
                bn1 = bend[bn0]
                _block_back(bn0, bn1, ptr, ch, wlin, egrp, mrow, erow, sedge, nb, strict, M,
                            Gd, GP, FAC, Q, SCR, cnt)
                bn0 = bn1
        elif gk == 3:
            for p in range(n0, n1):
                rp = mrow[p]
                if rp >= 0:
                    _push_product(ptr[p], ptr[p + 1], erow, M, Gd, nb, Gd[rp], SCR[3],
                                  SCR[0])
        elif gk == 4:
            _push_tracked(n0, ptr, erow, mrow, M, Gd, nb, SCR[3])


@njit_serial
def _log_derivatives(nb, r0, mrow, gslot, node_grp, SC, Gd, GP, flag, full_out, sel):
    """``full_out[row, i] = log G_n - SC[g(n)] ln 2`` (= log d log S / d S_n) for the
    selected nodes ``n = sel[i]``."""
    for b in range(nb):
        if flag[b] != 0:
            continue
        for i in range(sel.shape[0]):
            n = sel[i]
            r = mrow[n]
            gv = Gd[r, b] if r >= 0 else GP[n, b]
            full_out[r0 + b, i] = math.log(gv) - SC[gslot[node_grp[n]], b] * LN2 if gv > 0.0 \
                else -np.inf


def _scaled_flow_kernel(X, LP, B, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch, wlin, egrp, mrow,
                        erow, gslot, leaf_var, leaf_state, leaf_col, sum_pos, gtab, ltab, ltab_max,
                        node_grp, kind, sedge, want_full, sel, WS_M, WS_SC, WS_FAC, WS_XT, WS_W32,
                        WS_W64, WS_WI, WS_A, WS_A64, WS_AI, WS_G, WS_GP, WS_F64, WS_PS, WS_Q, full_out, counts,
                        leaf_resp, ll, out_flag, t0, t1):
    """Upward + backward pass of every row (scaled path).

    Writes ``ll`` (root log values), expected edge counts per thread into
    ``counts[t]``, leaf responsibilities ``leaf_resp[row, col]`` (if its width > 0),
    log derivatives ``full_out[row, i]`` of the nodes ``sel[i]`` (if ``want_full``);
    ``out_flag`` marks rows to redo
    on the log path (their outputs here are not meaningful).
    """
    n = X.shape[0]
    T = WS_M.shape[0]
    N = ptr.shape[0] - 1
    nchunks = (n + B - 1) // B
    root = N - 1
    sroot = gslot[node_grp[root]]
    dummy = np.zeros((1, 1), dtype=ARG_DTYPE)
    do_leaf = leaf_resp.shape[1] > 0
    for t in range(t0, t1):  # this call's threads of T (spnkit._threads)
        M = WS_M[t]
        SC = WS_SC[t]
        Gd = WS_G[t]
        flag = WS_WI[t, 1]
        for ci in range(t, nchunks, T):
            r0 = ci * B
            nb = min(B, n - r0)
            scaled_up_chunk(X, LP, r0, nb, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch, wlin,
                            egrp, mrow, erow, gslot, leaf_var, leaf_state, leaf_col, sum_pos,
                            gtab, ltab, ltab_max, bool(False), bool(False), bool(True), M, SC, WS_FAC[t], WS_XT[t],
                            WS_W32[t], WS_W64[t], WS_WI[t], WS_A[t], WS_A64[t], WS_AI[t], dummy)
            root_log(M, SC, mrow[root], sroot, nb, r0, ll, flag, out_flag)
            scaled_flow_chunk(nb, gkind, gstart, gin_ptr, gin, bend, ptr, ch, wlin, egrp, mrow,
                              erow, gslot, node_grp, sedge, want_full, M, SC, Gd, WS_GP[t], WS_F64[t],
                              WS_PS[t],
                              WS_Q[t], counts[t], flag)
            for b in range(nb):
                out_flag[r0 + b] = flag[b]
            if want_full:
                _log_derivatives(nb, r0, mrow, gslot, node_grp, SC, Gd, WS_GP[t], flag, full_out, sel)
            if do_leaf:
                for m in range(N):
                    if kind[m] == 1:
                        col = leaf_col[m]
                        rm = mrow[m]
                        for b in range(nb):
                            leaf_resp[r0 + b, col] = Gd[rm, b] * M[rm, b]


scaled_flow_kernel = njit_serial(_scaled_flow_kernel)
