"""MPE / hard-EM kernels: upward pass recording each sum's chosen child, then the
downward pass of :mod:`spnkit.kernels.walk` over the chunk's rows (one child of each
reached sum, all children of each reached product). Works with either upward path
(``method`` 0 = scaled float32, 1 = float64 log space)."""

from __future__ import annotations

import numpy as np

from .._numba_config import njit_serial
from .claim import claim_chunk
from .logspace import log_up_chunk
from .scaled import root_log, scaled_up_chunk
from .walk import MAX_ROWS, sweep_down


@njit_serial
def down_chunk(r0, nb, kind, ptr, ch, leaf_var, leaf_state, leaf_col, sum_pos, arg, X, out,
               leaf_of, R, live, counts_row, sedge, do_counts, fill, val, out_flag):
    """Downward selection of the rows r0..r0+nb of a chunk (skips flagged / zero rows),
    walk.MAX_ROWS rows at a time."""
    for s0 in range(0, nb, MAX_ROWS):
        ns = min(MAX_ROWS, nb - s0)
        for b in range(ns):
            row = r0 + s0 + b
            live[b] = 0 if (out_flag[row] != 0 or val[row] == -np.inf) else 1
        sweep_down(r0 + s0, ns, kind, ptr, ch, leaf_var, leaf_state, leaf_col, sum_pos, arg,
                   None, None, 0, 0, X, out, leaf_of, R, live, counts_row, sedge, do_counts,
                   fill, s0)


def _mpe_kernel(X, LP, B, method, maxmode, weighted, do_counts, fill, kind, ptr, ch, logw, wlin,
               leaf_var, leaf_state, leaf_col, sum_pos, gtab, ltab, ltab_max, sedge, gkind,
               gstart, gin_ptr, gin,
               bend, rplan, egrp, mrow, erow, gslot, node_grp, WS_V, WS_M, WS_SC, WS_FAC, WS_XT, WS_W32, WS_W64,
               WS_WI, WS_A, WS_A64, WS_AI, WS_ARG, WS_R, out, leaf_of, val, out_flag, counts,
               bounds, own, nxt, t0, t1):
    """Upward (max or sum) pass with argmax recording, then the downward selection.

    The threads claim the chunks of a :class:`spnkit._threads.Split` (``bounds, own,
    nxt``; chunks of at most ``B`` rows) with
    :func:`~spnkit.kernels.claim.claim_chunk`: every chunk's results (its rows'
    completions, integer counts) do not depend on which thread ran it.

    ``val[row]`` = root log value of the upward pass. In the scaled path a row whose
    ``out_flag`` is set is skipped (no completion, no counts): redo it with method 1.
    Without ``fill`` (counts only) ``out`` and ``leaf_of`` are not touched (may be dummies).
    """
    root = ptr.shape[0] - 2
    sroot = gslot[node_grp[root]]
    for t in range(t0, t1):  # this call's threads (spnkit._threads)
        arg = WS_ARG[t]
        R = WS_R[t]
        live = np.zeros(B, dtype=np.uint8)
        while True:
            ci = claim_chunk(own, nxt, t)
            if ci < 0:
                break
            r0 = bounds[ci]
            nb = bounds[ci + 1] - r0
            if method == 0:
                scaled_up_chunk(X, LP, r0, nb, gkind, gstart, gin_ptr, gin, bend, rplan, ptr, ch,
                                wlin, egrp, mrow, erow, gslot, leaf_var, leaf_state, leaf_col, sum_pos,
                                gtab, ltab, ltab_max, maxmode, bool(True), weighted, WS_M[t], WS_SC[t], WS_FAC[t], WS_XT[t],
                                WS_W32[t], WS_W64[t], WS_WI[t], WS_A[t], WS_A64[t], WS_AI[t], arg)
                root_log(WS_M[t], WS_SC[t], mrow[root], sroot, nb, r0, val, WS_WI[t, 1], out_flag)
            else:
                V = WS_V[t]
                log_up_chunk(X, LP, r0, nb, kind, ptr, ch, logw, leaf_var, leaf_state, leaf_col,
                             sum_pos, maxmode, True, weighted, V, arg)
                for b in range(nb):
                    val[r0 + b] = V[root, b]
                    out_flag[r0 + b] = 0
            down_chunk(r0, nb, kind, ptr, ch, leaf_var, leaf_state, leaf_col, sum_pos, arg, X,
                       out, leaf_of, R, live, counts[t], sedge, do_counts, fill, val, out_flag)


mpe_kernel = njit_serial(_mpe_kernel)
