"""The one-row upward pass of the scaled path (``scaled_up_chunk`` with ``nb == 1``).

The same arithmetic as the batch pass (see :mod:`spnkit.kernels.scaled`: float32
values with a power-of-two scale per group, weight sums evaluated in the loop's own
order, so a marginalised sum is exactly 1), written for one row:

- group scales, maxima and flags are scalars (no loop over a batch of one);
- a block's child values are built into one contiguous vector, then every sum of the
  block is one contiguous dot product (the compiler vectorises it);
- blocks whose children are runs of cross products of consecutive buffer rows (the
  DGSM and RAT-SPN shape: the products of every pair of two child sums, or a run of
  stored children) build that vector from the *row plan*
  (:func:`spnkit.layout.row_plan`) as outer products of short contiguous vectors, with
  no per-edge index loads; the other blocks gather child by child. Both give the
  same float32 products in the same order, so the values do not depend on the plan.

Two things decide the speed (measured on the DGSM network, 0.5 ms before):

- indices into the weights, the buffer rows and the child vector are unsigned (note:
  int64 + uint64 is int64 in numba): a signed index makes numba check it for
  wrap-around, and LLVM then turns contiguous loads into gathers;
- the pass is one function body: every call of a jitted helper with array arguments
  costs an atomic reference-count increment and decrement per array (with helpers per
  group and per block these took 65 % of the time).
"""

from __future__ import annotations

import math

import numpy as np

from .._numba_config import njit_serial
from .scaling import (
    ACC32_MAX_CHILDREN,
    FLAG_EXPONENT,
    GROUP_UNIT,
    LN2,
    SCALE_ZERO,
    gated_zero_scale,
    tracked_product,
)

_U0 = np.uint64(0)


@njit_serial
def _exponent(x):
    """Biased float32 exponent of ``x``."""
    return (np.float32(x).view(np.int32) >> 23) & 0xFF


@njit_serial
def _pow2_f32(e):
    """The float32 2**(e - 127) for a biased exponent 1 <= e <= 254 (0.0 for e <= 0)."""
    return np.int32(e << 23).view(np.float32) if e > 0 else np.float32(0.0)


@njit_serial
def scaled_up_row(X, LP, r0, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch, wlin, egrp,
                  mrow, erow, gslot, leaf_var, leaf_state, leaf_col, sum_pos, gtab, ltab, ltab_max,
                  maxmode, rec, weighted, M, SC, FAC, W32, W64, WI, arg):
    """Upward pass of row ``r0``: column 0 of ``M``, ``SC``, ``FAC``, the flag in
    ``WI[1, 0]`` and, with ``rec``, ``arg[:, 0]`` (the arguments of
    :func:`spnkit.kernels.scaled.scaled_up_chunk`).

    Block plan (``rplan[n] >= 0`` for the first sum ``n`` of a planned block, see
    :func:`spnkit.layout.row_plan`): per segment the scale-factor group ``h`` (-1:
    none), the factor count ``F`` and ``F`` (first buffer row, count) pairs; the
    segment's children are the cross product of the runs, the last factor fastest,
    each the product of its factors from the first (a gathered product multiplies its
    factor rows in the same order, so both give the same float32 values).
    """
    prow = W32[3]
    flag = 0
    for g in range(gkind.shape[0]):
        gk = gkind[g]
        n0 = gstart[g]
        n1 = gstart[g + 1]
        sg = gslot[g]
        if gk == 0:
            SC[sg, 0] = 0
            for n in range(n0, n1):
                x = X[r0, leaf_var[n]]
                M[mrow[n], 0] = np.float32(1.0) if (x < 0.0 or x == leaf_state[n]) \
                    else np.float32(0.0)
        elif gk == 1 and gtab[g]:
            SC[sg, 0] = 0
            gm = np.float32(0.0)
            x = X[r0, leaf_var[n0]]
            for n in range(n0, n1):
                col = leaf_col[n]
                miss = ltab_max[col] if maxmode else 1.0
                p = np.float32(miss if x < 0.0 else ltab[col, np.int64(x)])
                M[mrow[n], 0] = p
                gm = max(gm, p)
            if _exponent(gm) < FLAG_EXPONENT:
                flag = 1
        elif gk == 1:
            s = -np.inf
            for n in range(n0, n1):
                s = max(s, LP[r0, leaf_col[n]])
            if s == -np.inf:
                SC[sg, 0] = SCALE_ZERO
                for n in range(n0, n1):
                    M[mrow[n], 0] = 0.0
            else:
                si = math.ceil(s / LN2)
                SC[sg, 0] = si
                for n in range(n0, n1):
                    M[mrow[n], 0] = math.exp(LP[r0, leaf_col[n]] - si * LN2)
        elif gk == 4:
            tracked_product(n0, g, np.int64(1), ptr, erow, mrow, gin_ptr, gin, gslot, M, SC, W64[0])
        elif gk == 3:
            s = 0
            gated = False
            for i in range(gin_ptr[g], gin_ptr[g + 1]):
                s = max(s + SC[gslot[gin[i]], 0], SCALE_ZERO)
                gated |= gkind[gin[i]] == GROUP_UNIT
            SC[sg, 0] = s
            if gated:
                gated_zero_scale(sg, n0, n1, np.int64(1), ptr, egrp, gkind, erow, M, SC, W32[0],
                                 W32[1])
            for n in range(n0, n1):
                rn = mrow[n]
                if rn >= 0:
                    e0 = ptr[n]
                    v = M[erow[e0], 0]
                    for e in range(e0 + 1, ptr[n + 1]):
                        v *= M[erow[e], 0]
                    M[rn, 0] = v
        else:
            # sum group: the scale s* of its inputs (and a power-of-two factor per input
            # group if several)
            i0 = gin_ptr[g]
            i1 = gin_ptr[g + 1]
            multi = i1 - i0 > 1
            if not multi:
                ss = SC[gslot[gin[i0]], 0]
            else:
                ss = SCALE_ZERO
                for i in range(i0, i1):
                    ss = max(ss, SC[gslot[gin[i]], 0])
                for i in range(i0, i1):
                    h = gslot[gin[i]]
                    d = SC[h, 0] - ss
                    FAC[h, 0] = _pow2_f32(127 + d) if (d > -126 and SC[h, 0] > SCALE_ZERO) \
                        else np.float32(0.0)
            gm = np.float32(0.0)
            bn0 = n0
            while bn0 < n1:
                bn1 = bend[bn0]
                e0 = ptr[bn0]
                C = ptr[bn0 + 1] - e0
                # the block's child values into prow
                o = rplan[bn0]
                if o >= 0:
                    nseg = rplan[o]
                    o += 1
                    j0 = 0
                    for _ in range(nseg):
                        h = rplan[o]
                        F = rplan[o + 1]
                        r = np.uint64(rplan[o + 2])
                        L = rplan[o + 3]
                        o += 4
                        ju = np.uint64(j0)
                        for t in range(_U0, np.uint64(L)):
                            prow[ju + t] = M[r + t, 0]
                        for _f in range(1, F):
                            r = np.uint64(rplan[o])
                            sz = rplan[o + 1]
                            o += 2
                            # expand in place from the back (block i is written after
                            # prow[i] is read)
                            for i in range(L - 1, -1, -1):
                                a = prow[j0 + i]
                                base = np.uint64(j0 + i * sz)
                                for t in range(_U0, np.uint64(sz)):
                                    prow[base + t] = a * M[r + t, 0]
                            L *= sz
                        if h >= 0:
                            fh = FAC[gslot[h], 0]
                            for t in range(_U0, np.uint64(L)):
                                prow[ju + t] *= fh
                        j0 += L
                else:
                    for j in range(C):
                        e = e0 + j
                        rc = erow[e]
                        if rc >= 0:
                            x = M[rc, 0]
                        else:
                            c = ch[e]
                            f0 = ptr[c]
                            x = M[erow[f0], 0]
                            for f in range(f0 + 1, ptr[c + 1]):
                                x *= M[erow[f], 0]
                        if multi:
                            x *= FAC[gslot[egrp[e]], 0]
                        prow[j] = x
                # every sum of the block: one contiguous dot product (or max); with
                # ``rec`` also the chosen child (a loop of its own: ``rec`` is a plain
                # bool, and tested per sum it cost single-row MPE ~5 %)
                K = bn1 - bn0
                if rec:
                    for k in range(K):
                        wk = np.uint64(e0 + k * C)
                        acc = 0.0
                        den = 0.0
                        best = -1.0
                        bj = 0
                        for j in range(C):
                            x = prow[j]
                            t = wlin[wk + np.uint64(j)] * x
                            if maxmode:
                                acc = max(acc, t)
                            else:
                                acc += t
                                den += wlin[wk + np.uint64(j)]
                            cr = t if weighted else x
                            if cr > best:
                                best = cr
                                bj = j
                        arg[sum_pos[bn0 + k], 0] = bj
                        if not maxmode:
                            acc = 1.0 if acc == den else acc / den
                        v = np.float32(acc)
                        M[mrow[bn0 + k], 0] = v
                        gm = max(gm, v)
                    bn0 = bn1
                    continue
                for k in range(K):
                    wk = np.uint64(e0 + k * C)
                    acc = 0.0
                    den = 0.0
                    if maxmode:
                        # (a maximum is exact in float32)
                        accm = np.float32(0.0)
                        for j in range(_U0, np.uint64(C)):
                            accm = max(accm, wlin[wk + j] * prow[j])
                        acc = accm
                    elif C <= ACC32_MAX_CHILDREN:
                        # float32 dot product; the weight sum in the same loop (the same
                        # order, so children that are all 1 give exactly 1)
                        acc32 = np.float32(0.0)
                        den32 = np.float32(0.0)
                        for j in range(_U0, np.uint64(C)):
                            acc32 += wlin[wk + j] * prow[j]
                            den32 += wlin[wk + j]
                        acc = acc32
                        den = den32
                    else:
                        for j in range(_U0, np.uint64(C)):
                            acc += wlin[wk + j] * prow[j]
                            den += wlin[wk + j]
                    if not maxmode:
                        acc = 1.0 if acc == den else acc / den
                    v = np.float32(acc)
                    M[mrow[bn0 + k], 0] = v
                    gm = max(gm, v)
                bn0 = bn1
            # renormalise by the power of two just above the group maximum (exact)
            e = _exponent(gm)
            if e < FLAG_EXPONENT:
                flag = 1
            SC[sg, 0] = SCALE_ZERO if e == 0 else ss + (e - 126)
            f = _pow2_f32(253 - e) if e > 0 else np.float32(0.0)
            for n in range(n0, n1):
                M[mrow[n], 0] *= f
    WI[1, 0] = flag
