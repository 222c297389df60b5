"""Scale constants and the group helpers shared by the batch and one-row upward
passes of the scaled path (see :mod:`spnkit.kernels.scaled` for the scheme)."""

from __future__ import annotations

import math

import numpy as np

from .._numba_config import njit_serial

GROUP_UNIT = 0
GROUP_LEAF = 1
GROUP_SUM = 2
GROUP_PRODUCT = 3
GROUP_TRACKED = 4

#: products with more factors than this track their own exponent (group kind 4)
LONG_PRODUCT = 8
#: a tracked product is renormalised every this many factors: from [0.5, 1), 6 float32
#: factors (>= 2**-149 unless 0) stay above float64's smallest normal 2**-1022
TRACK_EVERY = 6
_MANT64 = (1 << 52) - 1
_HALF64 = 1022 << 52

#: integer scale standing for log 0
SCALE_ZERO = -(1 << 60)
#: biased float32 exponent below which a sample is flagged (2**-100)
FLAG_EXPONENT = 27
LN2 = math.log(2.0)
#: sums with more children add float32 partial sums of this many children in float64
ACC32_MAX_CHILDREN = 16


@njit_serial
def tracked_product(n, g, nb, ptr, erow, mrow, gin_ptr, gin, gslot, M, SC, PI):
    """Product node ``n``, alone in group ``g`` (kind 4): ``M[row(n)]`` in [0.5, 1] and
    its scale (row ``gslot[g]`` of ``SC``) = the child groups' scales + the product's own
    exponent.

    The running product is float64 (``PI``: an int64 row viewed as float64); every
    ``TRACK_EVERY`` factors its exponent bits move into the scale and it is set back
    to [0.5, 1) (exact). A zero product gets ``SCALE_ZERO`` and 0.
    """
    sc = SC[gslot[g]]
    for b in range(nb):
        sc[b] = 0
    for i in range(gin_ptr[g], gin_ptr[g + 1]):
        h = gslot[gin[i]]
        for b in range(nb):
            sc[b] = max(sc[b] + SC[h, b], SCALE_ZERO)
    pf = PI.view(np.float64)
    for b in range(nb):
        pf[b] = 1.0
    e = ptr[n]
    e1 = ptr[n + 1]
    while e < e1:
        f1 = min(e + TRACK_EVERY, e1)
        for f in range(e, f1):
            rc = erow[f]
            for b in range(nb):
                pf[b] *= M[rc, b]
        for b in range(nb):
            bits = PI[b]
            ex = (bits >> 52) & 0x7FF
            sc[b] += ex - 1022
            PI[b] = ((bits & _MANT64) | _HALF64) if ex != 0 else 0
        e = f1
    rn = mrow[n]
    for b in range(nb):
        if pf[b] > 0.0 and sc[b] > SCALE_ZERO:
            M[rn, b] = pf[b]
        else:
            M[rn, b] = 0.0
            sc[b] = SCALE_ZERO


@njit_serial
def gated_zero_scale(sg, n0, n1, nb, ptr, egrp, gkind, erow, M, SC, live, anyl):
    """Product group of nodes n0..n1 with indicator factors (an input group of kind
    ``GROUP_UNIT``), scale row ``sg``: ``SC[sg] = SCALE_ZERO`` on the rows where an
    indicator factor of every member is 0.

    Such a group (e.g. ``[Y=c] * P(x | c)`` per class) is exactly 0 there; with its
    (large) scale it would set the scale of its parent sums and push their live
    children below float32 range.
    """
    for b in range(nb):
        anyl[b] = 0.0
    for n in range(n0, n1):
        for b in range(nb):
            live[b] = 1.0
        for e in range(ptr[n], ptr[n + 1]):
            if gkind[egrp[e]] == GROUP_UNIT:
                rc = erow[e]
                for b in range(nb):
                    live[b] *= M[rc, b]
        for b in range(nb):
            anyl[b] = max(anyl[b], live[b])
    for b in range(nb):
        if anyl[b] == 0.0:
            SC[sg, b] = SCALE_ZERO
