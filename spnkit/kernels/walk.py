"""The one top-down walk of an induced tree (MPE, hard EM, sampling).

From the root, a reached product visits all its children and a reached sum one
child, chosen by a rule: with ``V=None`` the child recorded by the upward pass
(``arg[sum_pos, b]``: argmax of ``w_c S_c`` or ``S_c``); with ``V`` the log values of
a log-space upward pass, child ``c`` drawn with probability ``w_c S_c / S_sum`` by a
counter-based uniform keyed by (seed, row id, node). The rule is chosen at compile
time (numba prunes the ``V is None`` branch), so the MPE walk carries no draw code.
Missing indicator variables get the reached indicator's state; for other leaves
``leaf_of[row, var]`` receives the reached leaf's column.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba_config import njit_serial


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
def walk_down(b, row, root, kind, ptr, ch, leaf_var, leaf_state, leaf_col, sum_pos, arg,
              logw, V, seed, row_id, X, out, leaf_of, stack, counts_row, sedge, do_counts):
    """Walk the induced tree of row ``row`` (column ``b`` of the chunk); see the module."""
    stack[0] = root
    top = 1
    while top > 0:
        top -= 1
        m = stack[top]
        k = kind[m]
        if k == 2:
            if V is None:
                e = ptr[m] + arg[sum_pos[m], b]
            else:
                e = _draw_child(m, b, ptr, ch, logw, V, seed, row_id)
            if do_counts:
                counts_row[sedge[e]] += 1.0
            stack[top] = ch[e]
            top += 1
        elif k == 3:
            for e in range(ptr[m], ptr[m + 1]):
                stack[top] = ch[e]
                top += 1
        elif k == 0:
            var = leaf_var[m]
            if X[row, var] < 0.0:
                out[row, var] = leaf_state[m]
        else:
            leaf_of[row, leaf_var[m]] = leaf_col[m]
