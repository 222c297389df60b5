"""``Layout.live``: buffer rows and scale slots reused once nothing reads them.

Truth: the intervals during which a row or slot is read, derived here from the
edges and the groups directly (not from the allocator), and the answers of the same
network run on ``Layout.rows`` (every node its own row and every group its own
slot), which must be bit-identical.
"""

import dataclasses
import itertools

import numpy as np
import pytest
from scipy.special import logsumexp

import spnkit as sk
from spnkit.build import INDICATOR_GROUP_VARS
from spnkit.testing import random_evidence, random_spn

from .test_long_products import _grids, _mixture, _truth
from .test_precision import _check
from .test_row_path import cross_net


def _nets():
    rng = np.random.default_rng(5)
    yield "random", random_spn(rng, num_vars=6, depth=4), 6
    yield "selective", random_spn(rng, num_vars=5, depth=3, selective=True), 5
    yield "cross", cross_net(rng, num_vars=40, k=3), 40
    yield "cross-categorical", cross_net(rng, num_vars=12, k=2, leaf="categorical"), 12
    root, _ = _mixture(rng, 60, 3, classes=3)
    yield "mixture", root, 61


NETS = list(_nets())


def _intervals(L):
    """(first, last) group of every stored node's row and every group's scale: a
    node's row is read by its stored parents' groups, and a product computed on the
    fly is read (through its factors) by its parents' groups; a group's scale by the
    groups it is an input of. The root's row and scale are read at the end."""
    N, G = L.num_nodes, L.num_groups
    stored = L.rows.row >= 0
    readers = [[] for _ in range(N)]
    for q in range(N):
        for c in L.child_idx[L.child_ptr[q]:L.child_ptr[q + 1]]:
            readers[c].append(q)

    def read_at(n):
        at = []
        for q in readers[n]:
            at.extend([L.node_grp[q]] if stored[q] else read_at(q))
        return at

    rows = {n: (L.node_grp[n], max(read_at(n), default=G)) for n in np.flatnonzero(stored)}
    rows[N - 1] = (L.node_grp[N - 1], G)
    slots = {g: (g, g) for g in range(G)}
    for g in range(G):
        for h in L.group_in[L.group_in_ptr[g]:L.group_in_ptr[g + 1]]:
            slots[h] = (h, max(slots[h][1], g))
    slots[L.node_grp[N - 1]] = (L.node_grp[N - 1], G)
    return rows, slots


def _overlapping(where, spans):
    """Pairs of keys placed at one position whose spans overlap."""
    by_pos = {}
    for k, pos in where.items():
        by_pos.setdefault(pos, []).append(spans[k])
    bad = 0
    for group in by_pos.values():
        group.sort()
        bad += sum(b[0] <= a[1] for a, b in itertools.pairwise(group))
    return bad


@pytest.mark.parametrize("name,root,nv", NETS, ids=[n for n, _, _ in NETS])
def test_no_row_or_slot_is_shared_while_both_users_are_read(name, root, nv):
    L = sk.compile(root).layout
    live = L.live
    rows, slots = _intervals(L)
    stored = np.flatnonzero(L.rows.row >= 0)
    assert np.array_equal(np.flatnonzero(live.row >= 0), stored)  # the same stored nodes
    assert _overlapping({n: live.row[n] for n in stored}, rows) == 0
    assert _overlapping({g: live.group_slot[g] for g in range(L.num_groups)}, slots) == 0
    # each group's stored nodes: consecutive rows, in node order (the one-row plans
    # find the same runs as on the full rows)
    for g in range(L.num_groups):
        r = live.row[L.group_ptr[g]:L.group_ptr[g + 1]]
        r = r[r >= 0]
        assert np.array_equal(r, r[0] + np.arange(r.size)) if r.size else True
    assert np.array_equal(live.edge_row, live.row[L.child_idx])
    assert live.num_rows <= L.rows.num_rows and live.num_slots <= L.num_groups
    assert L.rows.num_slots == L.num_groups


def test_a_layered_network_reuses_most_rows():
    # 40 variables: 120 indicators in 3 groups, each computed just before its first
    # use; 697 stored nodes, at most 162 of them read later at any one time
    L = sk.compile(NETS[2][1]).layout
    assert L.live.num_rows < L.rows.num_rows / 2


def _on_full_rows(net):
    """The same network with the live passes run on ``Layout.rows``."""
    L = net.layout
    return sk.CompiledSPN(dataclasses.replace(L, live=L.rows), net.params, net.node_names)


@pytest.mark.parametrize("name,root,nv", NETS, ids=[n for n, _, _ in NETS])
def test_live_rows_give_the_answers_of_the_full_rows(name, root, nv):
    rng = np.random.default_rng(7)
    net = sk.compile(root)
    full = _on_full_rows(net)
    if name == "mixture":
        X = np.column_stack([_grids(rng, 300, nv - 1, missing=0.3), rng.integers(-1, 3, 300)])
    else:
        X = random_evidence(root, rng, 300, p_missing=0.3)
    for rows in (slice(None), slice(7, 8), slice(0, 33)):  # chunks, one row, a short call
        x = X[rows]
        assert np.array_equal(net.log_likelihood(x), full.log_likelihood(x))
        assert np.array_equal(net.log_max_product(x), full.log_max_product(x))
        a, b = net.mpe(x), full.mpe(x)
        assert np.array_equal(a[0], b[0], equal_nan=True) and np.array_equal(a[1], b[1])
        for kw in ({}, {"weighted": False}, {"upward": "max"}):
            assert np.array_equal(net.mpe_counts(x, **kw)[0], full.mpe_counts(x, **kw)[0])


def test_indicators_are_grouped_by_first_use_and_class_products_stay_gated(no_redo):
    cells = 1176  # the DGSM grid: 74 indicator groups, the class variable in the last
    rng = np.random.default_rng(3)
    root, params = _mixture(rng, cells, 2, classes=2)
    net = no_redo(sk.compile(root))
    L = net.layout
    ind = np.flatnonzero(L.kind == 0)
    groups = L.node_grp[ind]
    assert np.all(L.group_kind[groups] == 0)
    pairs = np.unique(np.column_stack([groups, L.leaf_var[ind]]), axis=0)
    assert np.bincount(pairs[:, 0]).max() == INDICATOR_GROUP_VARS
    assert L.node_grp[ind[L.leaf_var[ind] == cells]].min() > 0
    # a class product is zeroed where its class indicator is 0 (gated_zero_scale);
    # otherwise its scale would push the other class's value out of float32 range
    # and the rows would be redone on the log-space path (no_redo fails then)
    X = np.column_stack([_grids(rng, 20, cells), np.arange(20) % 2])
    _check(net.log_likelihood(X), logsumexp(_truth(params, X, cells), axis=1))
