"""The one top-down pass over induced trees (MPE, hard EM, sampling).

All rows of a chunk at once: the nodes in reverse compiled order (parents before
children) with a reached bit mask per node (bit b: row b; chunks of at most 64 rows). A reached product reaches all its
children, a reached sum one child, chosen by a rule: with ``V=None`` the child
recorded by the upward pass (``arg[sum_pos, b]``: argmax of ``w_c S_c`` or ``S_c``);
with ``V`` the log values of a log-space upward pass, child ``c`` drawn with
probability ``w_c S_c / S_sum`` by a counter-based uniform keyed by (seed, row id,
node). The rule is chosen at compile time (numba prunes the ``V is None`` branch),
so the MPE pass carries no draw code. Missing indicator variables get the reached
indicator's state; for other leaves ``leaf_of[row, var]`` receives the reached
leaf's column.

Node by node, each node's data (children, the recorded choices of every row) is
read once per chunk; a walk per row read a cache line per node and row, and was
most of a hard-EM iteration on the DGSM network. A sum of at most
``LOCAL_MASK_CHILDREN`` children first gathers its rows into one mask per chosen
child, then updates each reached child and its count once (a count per row was a
chain of dependent read-modify-writes on the counts).
"""

from __future__ import annotations

import math

import numpy as np

from .._numba_config import njit_serial
from .intrinsics import prefetch

#: rows of one downward pass (the bits of a uint64 per node)
MAX_ROWS = 64
#: the recorded choices ``arg[sum_pos, row]`` (the chosen child's position in its sum)
#: as int16: half the bytes of int32, the largest buffer of MPE and hard EM (DGSM
#: network: 9781 sums x 256 rows, 5 MB per chunk instead of 10; hard-EM counts over
#: 2000 grids on two threads 0.157 -> 0.139 s, 6 alternated pairs). A network with
#: more children in one node than int16 holds records int32 choices
#: (``queries.arg_dtype``), for which the kernels compile once more. Kernels that
#: record nothing pass a (1, 1) dummy of this type (one compilation of the passes).
ARG_DTYPE = np.int16
#: position of the lowest set bit: ((x & -x) * _DEBRUIJN) >> 58 indexes _DEBRUIJN_POS
_DEBRUIJN = np.uint64(0x03F79D71B4CB0A89)
_DEBRUIJN_POS = np.zeros(64, dtype=np.int64)
for _i in range(64):
    _DEBRUIJN_POS[(((1 << _i) * 0x03F79D71B4CB0A89) & (2**64 - 1)) >> 58] = _i


@njit_serial
def uniform(seed, row, node):
    """Counter-based uniform in [0, 1): splitmix64 of (seed, row, node)."""
    z = np.uint64(seed) ^ (np.uint64(row) * np.uint64(0x9E3779B97F4A7C15))
    z = z ^ (np.uint64(node) * np.uint64(0xD1B54A32D192ED03))
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit_serial
def _draw_child(m, b, ptr, ch, logw, V, seed, row_id):
    """Edge of sum ``m`` drawn with probability w_c S_c / S_m (log values ``V``)."""
    e0 = ptr[m]
    u = uniform(seed, row_id, m)
    vm = V[m, b]
    acc = 0.0
    last = e0
    for e in range(e0, ptr[m + 1]):
        z = logw[e] + V[ch[e], b] - vm
        if z != -np.inf:
            last = e
            acc += math.exp(z)
            if acc > u:
                return e
    return last


@njit_serial
def _walk_one(r0, N, kind, ptr, ch, leaf_var, leaf_state, leaf_col, sum_pos, arg, logw, V,
              seed, row0, X, out, leaf_of, S, counts_row, sedge, do_counts, fill, c0):
    """One row: a depth-first walk of its tree (only the tree is visited); ``S`` is the
    stack (as uint64); the same choices as the batched pass."""
    S[0] = N - 1
    top = 1
    while top > 0:
        top -= 1
        m = np.int64(S[top])
        k = kind[m]
        if k == 3:
            for e in range(ptr[m], ptr[m + 1]):
                S[top] = ch[e]
                top += 1
        elif k == 2:
            if V is None:
                e = ptr[m] + arg[sum_pos[m], c0]
            else:
                e = _draw_child(m, 0, ptr, ch, logw, V, seed, row0 + r0)
            S[top] = ch[e]
            top += 1
            if do_counts:
                counts_row[sedge[e]] += 1.0
        elif not fill:
            continue
        elif k == 0:
            if X[r0, leaf_var[m]] < 0.0:
                out[r0, leaf_var[m]] = leaf_state[m]
        else:
            leaf_of[r0, leaf_var[m]] = leaf_col[m]


#: the walk asks for a sum's recorded choices this many nodes before it gets there
PREFETCH_NODES = 24
#: sums with at most this many children are walked with a reach mask per child
LOCAL_MASK_CHILDREN = 64


@njit_serial
def _popcount(x):
    """Number of set bits of the uint64 ``x`` (LLVM emits one popcnt)."""
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@njit_serial
def sweep_down(r0, nb, kind, ptr, ch, leaf_var, leaf_state, leaf_col, sum_pos, arg, logw, V,
               seed, row0, X, out, leaf_of, R, live, counts_row, sedge, do_counts, fill, c0):
    """Induced trees of the rows r0..r0+nb (nb <= 64) of ``X`` whose ``live[b]`` is 1
    (see the module). ``R``: (>= num_nodes,) uint64 scratch, bit b of ``R[node]`` = row
    b reaches the node (one row: the stack of :func:`_walk_one`); draws are keyed by the
    row id ``row0 + r0 + b``; ``do_counts`` adds 1 per row to every chosen sum edge;
    ``fill`` writes the reached leaves into ``out`` / ``leaf_of`` (else they are not
    touched: counts only). The recorded choices of row ``b`` are column ``c0 + b`` of
    ``arg`` (an upward chunk wider than 64 rows is walked 64 rows at a time)."""
    N = kind.shape[0]
    if nb == 1:
        if live[0] != 0:
            _walk_one(r0, N, kind, ptr, ch, leaf_var, leaf_state, leaf_col, sum_pos, arg, logw,
                      V, seed, row0, X, out, leaf_of, R, counts_row, sedge, do_counts, fill, c0)
        return
    one = np.uint64(1)
    # rows by recorded child of one sum (bit b: row b chose child j)
    CM = np.zeros(LOCAL_MASK_CHILDREN, dtype=np.uint64)
    # rows whose value of a variable is missing (< 0: the only values an indicator
    # fills), read row by row from X once, so a reached indicator visits just those
    nv = X.shape[1]
    MISS = np.zeros(nv if fill else 1, dtype=np.uint64)
    if fill:
        for b in range(nb):
            bit = one << np.uint64(b)
            for v in range(nv):
                MISS[v] |= bit if X[r0 + b, v] < 0.0 else np.uint64(0)
    for n in range(N):
        R[n] = 0
    root_bits = np.uint64(0)
    for b in range(nb):
        if live[b] != 0:
            root_bits |= one << np.uint64(b)
    R[N - 1] = root_bits
    for m in range(N - 1, -1, -1):
        if V is None and m >= PREFETCH_NODES:
            # the choices of the sum PREFETCH_NODES nodes on: the upward pass wrote them
            # long ago (its last rows first), so they come from L3 or memory
            mp = m - PREFETCH_NODES
            if kind[mp] == 2:
                for q in range(0, nb, 16):
                    prefetch(arg, sum_pos[mp], c0 + q)
        bits = R[m]
        if bits == 0:
            continue
        k = kind[m]
        if k == 3:
            for e in range(ptr[m], ptr[m + 1]):
                R[ch[e]] |= bits
            continue
        if k != 2 and not fill:
            continue
        e0 = ptr[m]
        sp = sum_pos[m]
        var = leaf_var[m]
        if k == 0:
            bits &= MISS[var]
        # a sum's edges are consecutive sum edges: edge e is sum edge s0 + e
        s0 = sedge[e0] - e0 if (k == 2 and do_counts) else 0
        C = ptr[m + 1] - e0
        if V is None and k == 2 and C <= LOCAL_MASK_CHILDREN:
            # the rows' choices gathered into one mask per child, then one reach update
            # and one count per chosen child (not one per row: the counts were a chain
            # of dependent read-modify-writes)
            for j in range(C):
                CM[j] = 0
            while bits != 0:
                low = bits & (~bits + one)
                bits ^= low
                b = _DEBRUIJN_POS[((low * _DEBRUIJN) >> np.uint64(58)) & np.uint64(63)]
                CM[arg[sp, c0 + b]] |= low
            for j in range(C):
                cm = CM[j]
                if cm != 0:
                    R[ch[e0 + j]] |= cm
                    if do_counts:
                        counts_row[s0 + e0 + j] += np.float64(_popcount(cm))
            continue
        while bits != 0:
            low = bits & (~bits + one)
            bits ^= low
            b = _DEBRUIJN_POS[((low * _DEBRUIJN) >> np.uint64(58)) & np.uint64(63)]
            if k == 2:
                if V is None:
                    e = e0 + arg[sp, c0 + b]
                else:
                    e = _draw_child(m, b, ptr, ch, logw, V, seed, row0 + r0 + b)
                R[ch[e]] |= low
                if do_counts:
                    counts_row[s0 + e] += 1.0
            elif k == 0:
                out[r0 + b, var] = leaf_state[m]
            else:
                leaf_of[r0 + b, var] = leaf_col[m]
