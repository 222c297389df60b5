"""Log values of selected nodes from one upward pass (``CompiledSPN.node_log_values``).

Scaled path: node ``n`` with a buffer row is ``log m + s * ln 2``; a virtual product
(no row) is the sum of its children's logs. A row where any requested value (or a
virtual product's factor) is below 2**-100 of its scale group, or zero, is flagged
and recomputed by the float64 log-space path, so results are exact to float32
rounding and zeros give -inf exactly.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba_config import njit_serial
from .logspace import log_up_chunk
from .scaled import FLAG_EXPONENT, LN2, SCALE_ZERO, scaled_up_chunk
from .walk import ARG_DTYPE


@njit_serial
def _row_log(M, SC, r, sg, b):
    """(log value, tiny) of buffer row ``r`` with scale row ``sg`` at column ``b``."""
    m = M[r, b]
    s = SC[sg, b]
    e = (np.int32(np.float32(m).view(np.int32)) >> 23) & 0xFF
    if m > 0.0 and s > SCALE_ZERO:
        return math.log(np.float64(m)) + s * LN2, e < FLAG_EXPONENT
    return -np.inf, True


def _scaled_nodes_kernel(X, LP, B, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch, wlin, egrp, mrow, erow,
                         gslot, leaf_var, leaf_state, leaf_col, sum_pos, gtab, ltab, ltab_max, node_grp,
                         nodes, WS_M, WS_SC,
                         WS_FAC, WS_XT, WS_W32, WS_W64, WS_WI, WS_A, WS_A64, WS_AI, out, out_flag, t0, t1):
    """``out[row, i]`` = log value of node ``nodes[i]``; ``out_flag`` marks rows to redo."""
    n = X.shape[0]
    T = WS_M.shape[0]
    nchunks = (n + B - 1) // B
    dummy = np.zeros((1, 1), dtype=ARG_DTYPE)
    for t in range(t0, t1):  # this call's threads of T (spnkit._threads)
        M = WS_M[t]
        SC = WS_SC[t]
        for ci in range(t, nchunks, T):
            r0 = ci * B
            nb = min(B, n - r0)
            scaled_up_chunk(X, LP, r0, nb, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch, wlin,
                            egrp, mrow, erow, gslot, leaf_var, leaf_state, leaf_col, sum_pos, gtab,
                            ltab, ltab_max, bool(False), bool(False), bool(True), M, SC, WS_FAC[t], WS_XT[t], WS_W32[t], WS_W64[t], WS_WI[t],
                            WS_A[t], WS_A64[t], WS_AI[t], dummy)
            flag = WS_WI[t, 1]
            for b in range(nb):
                bad = flag[b] != 0
                for i in range(nodes.shape[0]):
                    nd = nodes[i]
                    r = mrow[nd]
                    if r >= 0:
                        v, tiny = _row_log(M, SC, r, gslot[node_grp[nd]], b)
                        bad = bad or tiny
                    else:
                        v = 0.0
                        for f in range(ptr[nd], ptr[nd + 1]):
                            c = ch[f]
                            lv, tiny = _row_log(M, SC, mrow[c], gslot[node_grp[c]], b)
                            bad = bad or tiny
                            v += lv
                    out[r0 + b, i] = v
                out_flag[r0 + b] = 1 if bad else 0


def _log_nodes_kernel(X, LP, B, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col, sum_pos,
                      nodes, WS_V, out, t0, t1):
    """Float64 log-space reference: ``out[row, i]`` = log value of node ``nodes[i]``."""
    n = X.shape[0]
    T = WS_V.shape[0]
    nchunks = (n + B - 1) // B
    dummy = np.zeros((1, 1), dtype=ARG_DTYPE)
    for t in range(t0, t1):  # this call's threads of T (spnkit._threads)
        V = WS_V[t]
        for ci in range(t, nchunks, T):
            r0 = ci * B
            nb = min(B, n - r0)
            log_up_chunk(X, LP, r0, nb, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col,
                         sum_pos, False, False, True, V, dummy)
            for b in range(nb):
                for i in range(nodes.shape[0]):
                    out[r0 + b, i] = V[nodes[i], b]


scaled_nodes_kernel = njit_serial(_scaled_nodes_kernel)
log_nodes_kernel = njit_serial(_log_nodes_kernel)
