"""Fast upward pass: scaled linear-domain float32 arithmetic (the default path).

Every node value is ``m[node, b] * 2**s[group(node), b]``: ``m`` is a float32 in
[0, 1] and ``s`` an integer (int64) power-of-two scale per sample shared by a
*scale group* of nodes chosen at compile time:

- indicators: groups of kind 0 (scale 0, m in {0, 1}), ``build.INDICATOR_GROUP_VARS``
  variables each, each just before the first group reading it;
- one group per variable for other leaves (scale = ceil(max log2 value of its leaves));
- products with the same multiset of child groups share a group whose scale is the
  sum of the child groups' scales;
- a product of more than ``LONG_PRODUCT`` factors is alone in its group (kind 4,
  always stored): its factors are multiplied in float64, renormalised every
  ``TRACK_EVERY`` factors from the exponent bits (exact, branch-free), and the
  exponents are added to its scale, so a product of thousands of small factors (a
  mixture component over every cell) neither underflows nor flags its row;
- sums with the same scope and the same set of child groups share a group; each is
  computed as ``sum_c w_c m_c 2**(s_g(c) - s*)`` (the factor is exact and built from
  exponent bits, so no exp per edge), then the group is renormalised by the power of
  two just above its per-sample maximum (exponent bits again: no log, exact).

A sum edge costs one float32 fused multiply-add over a contiguous batch row. Node
values, weights and accumulators are float32; a sum with more than
``ACC32_MAX_CHILDREN`` children adds float32 partial sums of that many children in
float64 (a 200k-child sum keeps ~1e-7 relative error). Every sum is divided by its
weight sum *as the kernel evaluates it* (:func:`weight_sums`, computed once per
weight update in the same order of adds), so a sum of children that are all exactly
1 (a marginalised sub-network, a fully missing row) is exactly 1; see "Precision" in
:mod:`spnkit.compiled`. Sums whose
members share one child list (dense blocks, as the DGSM generator makes) load each
child row once for all members. Products whose parents are all sums are never
stored: the sums compute them on the fly from their children's rows (in cache),
which removes most of the memory traffic. Rows and scales are addressed through a
:class:`spnkit.layout.RowMap` (``mrow``, ``erow``, ``gslot``): ``Layout.live`` reuses
a row or scale row once no later group reads it (DGSM network: 377 rows and 26 scale
rows instead of 13.3k and 3.7k, so a chunk's values stay in L2). No transcendental is evaluated per node
or edge; one log per sample gives the root's log value.

A sample whose group maximum falls below 2**-100 (possible float32 underflow, or an
exact zero) is flagged; the caller recomputes flagged rows with the float64
log-space path, so results are exact to float32 rounding and zero-probability rows
give -inf exactly.

Group kinds: 0 indicator/unit, 1 leaf-variable, 2 sum, 3 product, 4 tracked product.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._numba_config import CACHE, njit_serial
from .claim import claim_chunk
from .intrinsics import fma32
from .row import scaled_up_row
from .scaling import (
    ACC32_MAX_CHILDREN,
    FLAG_EXPONENT,
    GROUP_LEAF,
    GROUP_PRODUCT,
    GROUP_SUM,
    GROUP_TRACKED,
    GROUP_UNIT,
    LN2,
    LONG_PRODUCT,
    SCALE_ZERO,
    TRACK_EVERY,
    gated_zero_scale,
    tracked_product,
)
from .walk import ARG_DTYPE

# (the constants are re-exported: docs and callers name them kernels.scaled.*)
__all__ = ["ACC32_MAX_CHILDREN", "FLAG_EXPONENT", "GROUP_LEAF", "GROUP_PRODUCT", "GROUP_SUM",
           "GROUP_TRACKED", "GROUP_UNIT", "LN2", "LONG_PRODUCT", "SCALE_ZERO", "TRACK_EVERY",
           "gated_zero_scale", "root_log", "scaled_ll_kernel",
           "scaled_up_chunk", "scaled_up_row", "tracked_product", "weight_sums"]



@njit_serial
def _track_row(xr, j, nb, best, arg_in, arg_out):
    """Running argmax over a block's children (by value alone): child ``j``'s row.

    ``best`` holds bit patterns (non-negative floats order as their int32 patterns);
    the choices are read from ``arg_in`` and written to ``arg_out``, another row (the
    caller alternates them child by child). A running "if larger, keep" store into
    the row it reads compiles to masked stores, several times slower on AMD Zen."""
    jj = np.int32(j)
    for b in range(nb):
        t = np.float32(xr[b]).view(np.int32)
        a = arg_in[b]  # (loaded unconditionally: a load under the condition is masked)
        arg_out[b] = jj if t > best[b] else a
        best[b] = max(best[b], t)


@njit_serial
def _track_pair(M, a0, a1, b0, b1, j, nb, best, arg_in, arg_out):
    """:func:`_track_row` of child ``j`` = M[a0] * M[a1] and, if ``b0 >= 0``, child
    ``j + 1`` = M[b0] * M[b1] (the products the block's accumulation computes); with
    two children the result is back in ``arg_in``."""
    jj = np.int32(j)
    for b in range(nb):
        t = np.float32(M[a0, b] * M[a1, b]).view(np.int32)
        a = arg_in[b]
        arg_out[b] = jj if t > best[b] else a
        best[b] = max(best[b], t)
    if b0 >= 0:
        jj = np.int32(j + 1)
        for b in range(nb):
            t = np.float32(M[b0, b] * M[b1, b]).view(np.int32)
            a = arg_out[b]
            arg_in[b] = jj if t > best[b] else a
            best[b] = max(best[b], t)


@njit_serial
def scaled_up_chunk(X, LP, r0, nb, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch, wlin, egrp,
                    mrow, erow, gslot, leaf_var, leaf_state, leaf_col, sum_pos, gtab, ltab, ltab_max,
                    maxmode, rec, weighted, M, SC, FAC, XT, W32, W64, WI, A, A64, AI, arg):
    """Upward pass of rows r0..r0+nb: fills ``M``, ``SC``, flags in ``WI[1]`` (and ``arg``).

    Leaf groups with ``gtab[g]`` (table leaves, e.g. ``Categorical``) read
    ``ltab[col, state]`` (linear; ``ltab_max[col]`` for a missing value in max mode,
    else 1) instead of ``LP``; the others take ``exp(LP)`` scaled per row.

    Workspace rows: W32 = (2 scratch rows, gmax, product scratch of length >= max(nb, max fan-in));
    W64[0] = s* of a sum group (the running product of a tracked product);
    WI = (unused, flag, exponent bits); A = (block accumulators, the block's largest
    terms as int32 bit patterns);
    AI = block choices (2, max block, B). One row (``nb == 1``) runs
    :func:`spnkit.kernels.row.scaled_up_row` with the row plan ``rplan``.

    Callers pass ``maxmode``, ``rec`` and ``weighted`` as plain bools (``bool(True)``,
    not ``True``): numba types a constant argument as a literal and compiles this pass
    (several seconds cold) once more for every combination of literals.
    """
    if nb == 1:
        scaled_up_row(X, LP, r0, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch, wlin, egrp,
                      mrow, erow, gslot, leaf_var, leaf_state, leaf_col, sum_pos, gtab, ltab, ltab_max,
                      maxmode, rec, weighted, M, SC, FAC, W32, W64, WI, arg)
        return
    G = gkind.shape[0]
    E = ch.shape[0]
    nv = XT.shape[0]
    gmax = W32[2]
    prow = W32[3]
    sstar = W64[0]
    flag = WI[1]
    gbits = gmax.view(np.int32)
    fbits = WI[2]
    ffac = fbits.view(np.float32)
    A0 = A[0]
    A1 = A[1]
    # shared: the choice by S_c alone is one running argmax per block (best in row 0 of
    # A1), so the sums keep the fast accumulation paths; per_sum: the choice by w_c S_c,
    # sum by sum. The choices alternate between AI[0] and AI[1] child by child (child j
    # reads AI[j % 2], writes the other): see _track_row.
    shared = rec and not weighted
    per_sum = rec and weighted
    # the largest terms as int32 bit patterns: the sums' values in max mode
    BI = (A0 if maxmode else A1).view(np.int32)
    BS = A1.view(np.int32)[0]
    for v in range(nv):
        for b in range(nb):
            XT[v, b] = X[r0 + b, v]
    for b in range(nb):
        flag[b] = 0
    for g in range(G):
        gk = gkind[g]
        n0 = gstart[g]
        n1 = gstart[g + 1]
        sg = gslot[g]
        if gk == 0:
            for b in range(nb):
                SC[sg, b] = 0
            for n in range(n0, n1):
                var = leaf_var[n]
                st = np.float64(leaf_state[n])
                rn = mrow[n]
                for b in range(nb):
                    x = XT[var, b]
                    M[rn, b] = np.float32(1.0) if (x < 0.0 or x == st) else np.float32(0.0)
        elif gk == 1 and gtab[g]:
            for b in range(nb):
                SC[sg, b] = 0
                gmax[b] = 0.0
            var = leaf_var[n0]
            for n in range(n0, n1):
                col = leaf_col[n]
                rn = mrow[n]
                miss = ltab_max[col] if maxmode else 1.0
                for b in range(nb):
                    x = XT[var, b]
                    p = miss if x < 0.0 else ltab[col, np.int64(x)]
                    M[rn, b] = p
                    gbits[b] = max(gbits[b], np.float32(p).view(np.int32))
            for b in range(nb):
                if ((gbits[b] >> 23) & 0xFF) < FLAG_EXPONENT:
                    flag[b] = 1
        elif gk == 1:
            for b in range(nb):
                s = -np.inf
                for n in range(n0, n1):
                    lp = LP[r0 + b, leaf_col[n]]
                    s = max(s, lp)
                if s == -np.inf:
                    SC[sg, b] = SCALE_ZERO
                    for n in range(n0, n1):
                        M[mrow[n], b] = 0.0
                else:
                    si = math.ceil(s / LN2)
                    SC[sg, b] = si
                    for n in range(n0, n1):
                        M[mrow[n], b] = math.exp(LP[r0 + b, leaf_col[n]] - si * LN2)
        elif gk == 4:
            tracked_product(n0, g, nb, ptr, erow, mrow, gin_ptr, gin, gslot, M, SC, sstar)
        elif gk == 3:
            for b in range(nb):
                SC[sg, b] = 0
            gated = False
            for i in range(gin_ptr[g], gin_ptr[g + 1]):
                h = gslot[gin[i]]
                gated |= gkind[gin[i]] == GROUP_UNIT
                for b in range(nb):
                    SC[sg, b] = max(SC[sg, b] + SC[h, b], SCALE_ZERO)
            if gated:
                gated_zero_scale(sg, n0, n1, nb, ptr, egrp, gkind, erow, M, SC, W32[0], W32[1])
            for n in range(n0, n1):
                rn = mrow[n]
                if rn >= 0:
                    e0 = ptr[n]
                    e1 = ptr[n + 1]
                    rc = erow[e0]
                    for b in range(nb):
                        M[rn, b] = M[rc, b]
                    for e in range(e0 + 1, e1):
                        rc = erow[e]
                        for b in range(nb):
                            M[rn, b] *= M[rc, b]
        else:
            i0 = gin_ptr[g]
            i1 = gin_ptr[g + 1]
            multi = i1 - i0 > 1
            if not multi:
                h = gslot[gin[i0]]
                for b in range(nb):
                    sstar[b] = SC[h, b]
            else:
                for b in range(nb):
                    sstar[b] = SCALE_ZERO
                for i in range(i0, i1):
                    h = gslot[gin[i]]
                    for b in range(nb):
                        sstar[b] = max(sstar[b], SC[h, b])
                for i in range(i0, i1):
                    h = gslot[gin[i]]
                    for b in range(nb):
                        d = SC[h, b] - sstar[b]
                        ok = d > -126 and SC[h, b] > SCALE_ZERO
                        fbits[b] = ((127 + d) << 23) if ok else 0
                    for b in range(nb):
                        FAC[h, b] = ffac[b]
            for b in range(nb):
                gmax[b] = 0.0
            bn0 = n0
            while bn0 < n1:
                # a block: sums bn0..bn1 sharing the child list of bn0
                bn1 = bend[bn0]
                K = bn1 - bn0
                e0 = ptr[bn0]
                C = ptr[bn0 + 1] - e0
                # wide sums: float32 partial sums of ACC32_MAX_CHILDREN children, added in
                # float64 (A64)
                wide = C > ACC32_MAX_CHILDREN and not maxmode
                for k in range(K):
                    for b in range(nb):
                        A0[k, b] = 0.0
                    if wide:
                        for b in range(nb):
                            A64[k, b] = 0.0
                    if per_sum:
                        for b in range(nb):
                            A1[k, b] = 0.0
                            AI[0, k, b] = 0
                if shared:
                    for b in range(nb):
                        BS[b] = 0
                        AI[0, 0, b] = 0
                # (weight_sums mirrors the order of the adds below, pairs included)
                # Passes over the block's children: 0 the sums, 1 the largest term
                # w_c S_c of every sum (its value in max mode) as a maximum of int32 bit
                # patterns, with the first child attaining it (the choice by w_c S_c).
                cur = 0  # per_sum: the row of AI holding the choices so far
                for pss in range(1 if maxmode else 0, 2 if (per_sum or maxmode) else 1):
                    pair_ok = pss == 0 and not multi
                    j = np.int64(0)  # (not a literal 0: one compilation of the _track_*)
                    while j < C:
                        e = e0 + j
                        c = ch[e]
                        if wide and pss == 0 and j > 0 and j % ACC32_MAX_CHILDREN == 0:
                            for k in range(K):
                                for b in range(nb):
                                    A64[k, b] += A0[k, b]
                                    A0[k, b] = 0.0
                        if pair_ok and j + 1 < C and j % 2 == 0:
                            # two children that are 2-factor products: one pass feeds
                            # two edges of every sum (half the accumulator traffic)
                            d = ch[e + 1]
                            if (mrow[c] < 0 and mrow[d] < 0 and ptr[c + 1] - ptr[c] == 2
                                    and ptr[d + 1] - ptr[d] == 2):
                                a0 = erow[ptr[c]]
                                a1 = erow[ptr[c] + 1]
                                b0 = erow[ptr[d]]
                                b1 = erow[ptr[d] + 1]
                                if shared:
                                    _track_pair(M, a0, a1, b0, b1, j, nb, BS, AI[0, 0], AI[1, 0])
                                k4 = 0
                                while k4 + 4 <= K:
                                    wa0 = wlin[e0 + k4 * C + j]
                                    wa1 = wlin[e0 + (k4 + 1) * C + j]
                                    wa2 = wlin[e0 + (k4 + 2) * C + j]
                                    wa3 = wlin[e0 + (k4 + 3) * C + j]
                                    wb0 = wlin[e0 + k4 * C + j + 1]
                                    wb1 = wlin[e0 + (k4 + 1) * C + j + 1]
                                    wb2 = wlin[e0 + (k4 + 2) * C + j + 1]
                                    wb3 = wlin[e0 + (k4 + 3) * C + j + 1]
                                    for b in range(nb):
                                        # edge by edge, the order weight_sums mirrors
                                        x = M[a0, b] * M[a1, b]
                                        y = M[b0, b] * M[b1, b]
                                        A0[k4, b] = fma32(wb0, y, fma32(wa0, x, A0[k4, b]))
                                        A0[k4 + 1, b] = fma32(wb1, y, fma32(wa1, x, A0[k4 + 1, b]))
                                        A0[k4 + 2, b] = fma32(wb2, y, fma32(wa2, x, A0[k4 + 2, b]))
                                        A0[k4 + 3, b] = fma32(wb3, y, fma32(wa3, x, A0[k4 + 3, b]))
                                    k4 += 4
                                for k in range(k4, K):
                                    wa0 = wlin[e0 + k * C + j]
                                    wb0 = wlin[e0 + k * C + j + 1]
                                    for b in range(nb):
                                        A0[k, b] = fma32(wb0, M[b0, b] * M[b1, b],
                                                         fma32(wa0, M[a0, b] * M[a1, b], A0[k, b]))
                                j += 2
                                continue
                        if pss == 1 and per_sum and j + 1 < C:
                            # two children per loop: their rows into W32[3] and W32[0],
                            # then each sum takes both terms in turn (the second wins only
                            # if strictly larger: the same choice as child by child), with
                            # one load and one store of its running choice and largest
                            # term per pair. (The rows are gathered as the child row
                            # below gathers prow, written out again: the same gather as
                            # one inlined helper made MPE of 64 grids 1.22x and the
                            # likelihood of 1024 1.05x slower, 8 alternated rounds.)
                            for u in range(2):
                                cu = ch[e + u]
                                pr = 3 - 3 * u
                                ru = mrow[cu]
                                h = gslot[egrp[e + u]] if multi else 0
                                if ru >= 0:
                                    for b in range(nb):
                                        W32[pr, b] = M[ru, b]
                                else:
                                    f0 = ptr[cu]
                                    f1 = ptr[cu + 1]
                                    c0 = erow[f0]
                                    if f1 - f0 == 2:
                                        c1 = erow[f0 + 1]
                                        for b in range(nb):
                                            W32[pr, b] = M[c0, b] * M[c1, b]
                                    elif f1 - f0 == 4:
                                        c1 = erow[f0 + 1]
                                        c2 = erow[f0 + 2]
                                        c3 = erow[f0 + 3]
                                        for b in range(nb):
                                            W32[pr, b] = (M[c0, b] * M[c1, b]) * (M[c2, b] * M[c3, b])
                                    else:
                                        for b in range(nb):
                                            W32[pr, b] = M[c0, b]
                                        for f in range(f0 + 1, f1):
                                            c2 = erow[f]
                                            for b in range(nb):
                                                W32[pr, b] *= M[c2, b]
                                if multi:
                                    for b in range(nb):
                                        W32[pr, b] *= FAC[h, b]
                            p = cur
                            jj = np.int32(j)
                            jj1 = np.int32(j + 1)
                            for k in range(K):
                                wa = wlin[e0 + k * C + j]
                                wb = wlin[e0 + k * C + j + 1]
                                for b in range(nb):
                                    ai = AI[p, k, b]
                                    bt = BI[k, b]
                                    t0 = np.float32(wa * W32[3, b]).view(np.int32)
                                    ai = jj if t0 > bt else ai
                                    bt = max(bt, t0)
                                    t1 = np.float32(wb * W32[0, b]).view(np.int32)
                                    AI[1 - p, k, b] = jj1 if t1 > bt else ai
                                    BI[k, b] = max(bt, t1)
                            cur = 1 - p
                            j += 2
                            continue
                        # the child row: a stored row, or a virtual product of stored rows
                        rc = mrow[c]
                        fused = False
                        # (always into prow: assigning a row view to a variable costs an
                        # atomic incref + decref per child, ~10 % of the pass)
                        if rc >= 0:
                            if multi:
                                h = gslot[egrp[e]]
                                for b in range(nb):
                                    prow[b] = M[rc, b] * FAC[h, b]
                            else:
                                for b in range(nb):
                                    prow[b] = M[rc, b]
                        else:
                            f0 = ptr[c]
                            f1 = ptr[c + 1]
                            c0 = erow[f0]
                            c1 = erow[f0 + 1] if f1 - f0 > 1 else c0
                            if f1 - f0 == 2 and pair_ok:
                                fused = True
                            elif f1 - f0 == 2:
                                if multi:
                                    h = gslot[egrp[e]]
                                    for b in range(nb):
                                        prow[b] = M[c0, b] * M[c1, b] * FAC[h, b]
                                else:
                                    for b in range(nb):
                                        prow[b] = M[c0, b] * M[c1, b]
                            elif f1 - f0 == 4:
                                c2 = erow[f0 + 2]
                                c3 = erow[f0 + 3]
                                if multi:
                                    h = gslot[egrp[e]]
                                    for b in range(nb):
                                        prow[b] = (M[c0, b] * M[c1, b]) * (M[c2, b] * M[c3, b]) \
                                            * FAC[h, b]
                                else:
                                    for b in range(nb):
                                        prow[b] = (M[c0, b] * M[c1, b]) * (M[c2, b] * M[c3, b])
                            else:
                                for b in range(nb):
                                    prow[b] = M[c0, b]
                                for f in range(f0 + 1, f1):
                                    c2 = erow[f]
                                    for b in range(nb):
                                        prow[b] *= M[c2, b]
                                if multi:
                                    h = gslot[egrp[e]]
                                    for b in range(nb):
                                        prow[b] *= FAC[h, b]
                        if shared:
                            if fused:
                                _track_pair(M, c0, c1, np.int32(-1), np.int32(-1), j, nb, BS,
                                            AI[j & 1, 0], AI[1 - (j & 1), 0])
                            else:
                                _track_row(prow, j, nb, BS, AI[j & 1, 0], AI[1 - (j & 1), 0])
                        k4 = 0
                        if pss == 1 and per_sum:
                            # the largest term and the first child attaining it, sum by sum
                            # (four at a time would not vectorise: too many rows that may
                            # alias); bit patterns of non-negative floats order as their
                            # values; choices from AI[p] into AI[1 - p], see _track_row
                            p = cur
                            jj = np.int32(j)
                            for k in range(K):
                                w = wlin[e0 + k * C + j]
                                for b in range(nb):
                                    t0 = np.float32(w * prow[b]).view(np.int32)
                                    # (loaded unconditionally: a load under the
                                    # condition compiles to a masked load)
                                    ai = AI[p, k, b]
                                    AI[1 - p, k, b] = jj if t0 > BI[k, b] else ai
                                    BI[k, b] = max(BI[k, b], t0)
                            cur = 1 - p
                            j += 1
                            continue
                        # four sums at a time: one pass over the child row feeds 4 rows
                        while k4 + 4 <= K:
                            w0 = wlin[e0 + k4 * C + j]
                            w1 = wlin[e0 + (k4 + 1) * C + j]
                            w2 = wlin[e0 + (k4 + 2) * C + j]
                            w3 = wlin[e0 + (k4 + 3) * C + j]
                            if pss == 1:
                                # the largest term (max mode: the sums' values)
                                for b in range(nb):
                                    x = prow[b]
                                    BI[k4, b] = max(BI[k4, b], np.float32(w0 * x).view(np.int32))
                                    BI[k4 + 1, b] = max(BI[k4 + 1, b],
                                                        np.float32(w1 * x).view(np.int32))
                                    BI[k4 + 2, b] = max(BI[k4 + 2, b],
                                                        np.float32(w2 * x).view(np.int32))
                                    BI[k4 + 3, b] = max(BI[k4 + 3, b],
                                                        np.float32(w3 * x).view(np.int32))
                            elif fused:
                                # product of two stored rows computed inside the accumulation
                                for b in range(nb):
                                    x = M[c0, b] * M[c1, b]
                                    A0[k4, b] = fma32(w0, x, A0[k4, b])
                                    A0[k4 + 1, b] = fma32(w1, x, A0[k4 + 1, b])
                                    A0[k4 + 2, b] = fma32(w2, x, A0[k4 + 2, b])
                                    A0[k4 + 3, b] = fma32(w3, x, A0[k4 + 3, b])
                            else:
                                for b in range(nb):
                                    x = prow[b]
                                    A0[k4, b] = fma32(w0, x, A0[k4, b])
                                    A0[k4 + 1, b] = fma32(w1, x, A0[k4 + 1, b])
                                    A0[k4 + 2, b] = fma32(w2, x, A0[k4 + 2, b])
                                    A0[k4 + 3, b] = fma32(w3, x, A0[k4 + 3, b])
                            k4 += 4
                        if fused:
                            if k4 + 2 <= K:
                                w0 = wlin[e0 + k4 * C + j]
                                w1 = wlin[e0 + (k4 + 1) * C + j]
                                for b in range(nb):
                                    x = M[c0, b] * M[c1, b]
                                    A0[k4, b] = fma32(w0, x, A0[k4, b])
                                    A0[k4 + 1, b] = fma32(w1, x, A0[k4 + 1, b])
                                k4 += 2
                            if k4 < K:
                                w0 = wlin[e0 + k4 * C + j]
                                for b in range(nb):
                                    A0[k4, b] = fma32(w0, M[c0, b] * M[c1, b], A0[k4, b])
                                k4 += 1
                        for k in range(k4, K):
                            w = wlin[e0 + k * C + j]
                            if pss == 1:
                                for b in range(nb):
                                    BI[k, b] = max(BI[k, b], np.float32(w * prow[b]).view(np.int32))
                            else:
                                for b in range(nb):
                                    A0[k, b] = fma32(w, prow[b], A0[k, b])
                        j += 1
                for k in range(K):
                    n = bn0 + k
                    rn = mrow[n]
                    if maxmode:
                        for b in range(nb):
                            M[rn, b] = A0[k, b]
                    else:
                        # divide by the weight sum as the loop above evaluates it (1 up
                        # to rounding): a sum of children that are all exactly 1
                        # (marginalised) is exactly 1
                        d = wlin[E + n]
                        r = np.float32(1.0) / d
                        if wide:
                            for b in range(nb):
                                a = np.float32(A64[k, b] + A0[k, b])
                                M[rn, b] = np.float32(1.0) if a == d else a * r
                        else:
                            for b in range(nb):
                                a = A0[k, b]
                                M[rn, b] = np.float32(1.0) if a == d else a * r
                    # (as bit patterns: a float maximum compiles to masked stores)
                    for b in range(nb):
                        gbits[b] = max(gbits[b], np.float32(M[rn, b]).view(np.int32))
                    if rec:
                        # (after child C - 1 the choices are in AI[C % 2])
                        sp = sum_pos[n]
                        ka = k if weighted else 0
                        for b in range(nb):
                            arg[sp, b] = AI[cur if per_sum else C & 1, ka, b]
                bn0 = bn1
            # renormalise by the power of two just above the group maximum (exact)
            # (branch-free, so that it vectorises)
            for b in range(nb):
                e = (gbits[b] >> 23) & 0xFF
                flag[b] |= np.int32(e < FLAG_EXPONENT)
                SC[sg, b] = SCALE_ZERO if e == 0 else sstar[b] + (e - 126)
                fbits[b] = 0 if e == 0 else (253 - e) << 23
            for n in range(n0, n1):
                rn = mrow[n]
                for b in range(nb):
                    M[rn, b] *= ffac[b]


@numba.njit(cache=CACHE, nogil=True)
def weight_sums(ptr, kind, wlin):
    """``wlin[E + n]`` = sum node n's weight sum as the batch loop of
    :func:`scaled_up_chunk` evaluates it in sum mode: float32 adds edge by edge in its
    order (a pair step adds its two edges in turn, the same two roundings); wide sums
    add float32 partial sums of ACC32_MAX_CHILDREN children in float64 (a pair step
    never straddles a partial sum: pairs start at even children). No fastmath: the
    order must not change."""
    E = ptr[ptr.shape[0] - 1]
    for n in range(ptr.shape[0] - 1):
        if kind[n] != 2:
            continue
        e0 = ptr[n]
        C = ptr[n + 1] - e0
        wide = C > ACC32_MAX_CHILDREN
        tot = 0.0
        part = np.float32(0.0)
        for j in range(C):
            if wide and j > 0 and j % ACC32_MAX_CHILDREN == 0:
                tot += part
                part = np.float32(0.0)
            part = part + wlin[e0 + j]
        wlin[E + n] = np.float32(tot + part) if wide else part


@njit_serial
def root_log(M, SC, rroot, sroot, nb, r0, out, flag, out_flag):
    for b in range(nb):
        m = M[rroot, b]
        s = SC[sroot, b]
        if m > 0.0 and s > SCALE_ZERO:
            out[r0 + b] = math.log(np.float64(m)) + s * LN2
        else:
            out[r0 + b] = -np.inf
        out_flag[r0 + b] = flag[b]


def _scaled_ll_kernel(X, LP, B, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch, wlin, egrp, mrow, erow,
                     gslot, leaf_var, leaf_state, leaf_col, sum_pos, gtab, ltab, ltab_max, node_grp,
                     maxmode, WS_M, WS_SC,
                     WS_FAC, WS_XT, WS_W32, WS_W64, WS_WI, WS_A, WS_A64, WS_AI, out, out_flag, bounds,
                     own, nxt, t0, t1):
    """Root log value of every row (scaled float32 path); ``out_flag`` marks rows to redo.
    The threads claim the chunks of a :class:`spnkit._threads.Split` (``bounds, own,
    nxt``; chunks of at most ``B`` rows) with :func:`~spnkit.kernels.claim.claim_chunk`."""
    root = ptr.shape[0] - 2
    sroot = gslot[node_grp[root]]
    dummy = np.zeros((1, 1), dtype=ARG_DTYPE)
    for t in range(t0, t1):  # this call's threads (spnkit._threads)
        while True:
            ci = claim_chunk(own, nxt, t)
            if ci < 0:
                break
            r0 = bounds[ci]
            nb = bounds[ci + 1] - r0
            scaled_up_chunk(X, LP, r0, nb, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch, wlin,
                            egrp, mrow, erow, gslot, leaf_var, leaf_state, leaf_col, sum_pos, gtab,
                            ltab, ltab_max, maxmode, bool(False), bool(True), WS_M[t], WS_SC[t], WS_FAC[t], WS_XT[t], WS_W32[t], WS_W64[t],
                            WS_WI[t], WS_A[t], WS_A64[t], WS_AI[t], dummy)
            root_log(WS_M[t], WS_SC[t], mrow[root], sroot, nb, r0, out, WS_WI[t, 1], out_flag)


scaled_ll_kernel = njit_serial(_scaled_ll_kernel)
