"""The query code of ``CompiledSPN``: kernel call sites over (layout, parameters,
workspace).

Every function takes the network's :class:`~spnkit.layout.Layout` ``L``, one
:class:`~spnkit.params.Parameters` snapshot ``p`` (read once per query by the
facade, so a concurrent ``set_weights`` cannot mix two parameter sets in one answer)
and the :class:`~spnkit.workspace.Workspace` ``ws``, and checked float64 rows.
Batches run in calls of at most :data:`ROWS_PER_CALL` rows (bounded memory), each
call in chunks on :func:`threads_and_chunk` threads.
"""

from __future__ import annotations

import numpy as np

from . import _numba_config, _threads
from .build import VAR_CATEGORICAL
from .kernels.downward import mpe_kernel
from .kernels.flow import scaled_flow_kernel
from .kernels.logspace import backward_kernel, log_likelihood_kernel, sample_kernel
from .kernels.nodes import log_nodes_kernel, scaled_nodes_kernel
from .kernels.scaled import scaled_ll_kernel
from .kernels.walk import ARG_DTYPE
from .kernels.walk import MAX_ROWS as WALK_MAX_ROWS
from .layout import Layout, RowMap
from .params import Parameters
from .workspace import Workspace

#: rows per kernel call (bounds the memory of leaf tables and outputs)
ROWS_PER_CALL = 16384
#: Batch columns of a node-major chunk buffer, per query. Wider chunks spread the
#: per-chunk cost of the layout's loops over more rows; the buffers grow with them
#: (DGSM network, 13.3k buffer rows: 3.4 MB float32 values per thread at 64 columns).
#: Measured on one core, DGSM network (benchmarks/bench_inference.py's net):
#: one upward pass (log_likelihood, log_max_product, node_log_values): 256 columns,
#: B=1024 ~10 % faster than 128 and ~30 % faster than 64 (on two threads too);
UPWARD_CHUNK = 256
#: MPE and hard-EM statistics (upward pass with recorded choices, then the walk,
#: walk.MAX_ROWS rows at a time): 256 columns, weighted hard-EM counts over 2000 grids
#: 0.131 -> 0.105 s on two threads against 128 (0.209 -> 0.195 s on one; 128 against
#: 64: 0.25 -> 0.20 s);
SCALED_CHUNK = 256
#: derivatives, flows and soft-EM statistics (float64 derivatives: twice the buffer):
#: 256 columns, 2000 rows' expected counts 0.23 -> 0.18 s on two threads against 128
#: (0.38 -> 0.32 s on one). (Session 7 measured "256: no better" for both: its runs
#: alternated queries of two chunk shapes, and the workspace then reallocated its
#: buffers on every call; it now keeps them, see Workspace.buffer.)
FLOW_CHUNK = 256
#: one thread's chunk buffers stay under this many bytes: a network with more buffer
#: rows gets narrower chunks (at least 16 columns), not proportionally more memory.
#: DGSM network, bytes per column: 106 kB upward, 145 kB MPE, 241 kB flows, so 256
#: columns fit (59 MB per thread for flows); derivatives of every node (677 kB per
#: column) get 96 columns
WORK_BYTES = 64 << 20
#: a thread's chunks of a likelihood or MPE call may be this many times the chunk
#: size above, so a thread owning 300 rows works them in one chunk, not two
WIDEST = 1.5
#: the float64 log-space path
LOG_CHUNK = 16
# (sampling walks a log-space chunk at once: at most walk.MAX_ROWS rows)
assert LOG_CHUNK <= WALK_MAX_ROWS


def column_cap(cap: int, bytes_per_column: int) -> int:
    """``cap`` columns, or fewer (a multiple of 16, at least 16 unless ``cap`` is smaller) so that one thread's
    buffers of ``bytes_per_column`` bytes per column stay within :data:`WORK_BYTES`."""
    fit = WORK_BYTES // max(int(bytes_per_column), 1) // 16 * 16
    return int(min(cap, max(16, fit)))


def _scaled_bytes(L: Layout, m: RowMap) -> int:
    """Bytes per column of the scaled pass's buffers (values, scales, factors, data)
    on the rows ``m`` (``L.rows`` or ``L.live``)."""
    return 4 * m.num_rows + 12 * m.num_slots + 8 * max(L.num_vars, 1)


def threads_and_chunk(n: int, cap: int) -> tuple[int, int]:
    """(threads, chunk columns): one thread on one core or for one row.

    The number of chunks is a multiple of the threads, the chunks of about equal
    size: n = 200 rows on 2 threads with ``cap`` 64 are 4 chunks of 50, not 64, 64,
    64, 8 (128 rows for one thread, 72 for the other). (The likelihood and MPE
    kernels deal their rows with :func:`row_split` instead.) A size is rounded up to
    a multiple of 16 (whole float32 vectors) only where that keeps the number of
    chunks and the last chunk stays within 16 rows of full.
    """
    T = max(1, _numba_config.num_threads())
    if T == 1 or n <= 1:
        return 1, max(1, min(cap, n))
    chunks = T * -(-n // (T * cap))  # the same number per thread
    B = -(-n // chunks)
    aligned = min(cap, -(-B // 16) * 16)
    if -(-n // aligned) == chunks and n - (chunks - 1) * aligned >= aligned - 16:
        B = aligned
    return T, B


def row_split(n: int, cap: int, bytes_per_column: int) -> _threads.Split:
    """``n`` rows of a scaled likelihood or MPE call dealt to the threads
    (:func:`spnkit._threads.split`): about ``cap`` rows per chunk, at most
    :data:`WIDEST` times that and never past :data:`WORK_BYTES` per thread."""
    widest = column_cap(int(cap * WIDEST) // _threads.VECTOR * _threads.VECTOR, bytes_per_column)
    return _threads.split(n, _numba_config.num_threads(), min(cap, widest), widest)


# ---------------------------------------------------------------------- leaves
def leaf_lp(L: Layout, p: Parameters, Xf: np.ndarray, maxmode: bool,
            scaled: bool = False) -> np.ndarray:
    """(n, num_generic) log values of the non-indicator leaves.

    ``scaled=True``: for the scaled kernels, which evaluate table leaves
    themselves (their columns are left at 0).
    """
    LP = np.zeros((Xf.shape[0], max(L.num_generic, 1)), dtype=np.float64)
    for tb in p.tables:
        if scaled and tb.cls.kind in p.lp_skip:
            continue
        vals = Xf[:, tb.vars]
        lp = np.asarray(tb.cls.log_prob(vals, tb.params), dtype=np.float64)
        if lp.shape != vals.shape:
            raise ValueError(
                f"leaf type {tb.cls.kind!r}: log_prob returned shape {lp.shape}, "
                f"expected {vals.shape}"
            )
        if maxmode:
            miss = np.isnan(vals)
            if tb.cls.value_type == "categorical":
                miss |= vals < 0
            if miss.any():
                mlp = np.asarray(tb.cls.max_log_prob(tb.params), dtype=np.float64)
                lp = np.where(miss, mlp[None, :], lp)
        LP[:, tb.col0:tb.col0 + tb.size] = lp
    return LP


def fill_generic(L: Layout, p: Parameters, Xf: np.ndarray, out: np.ndarray,
                 leaf_of: np.ndarray, how: str, rng: np.random.Generator | None = None) -> None:
    """Fill missing entries reached at non-indicator leaves (mode or a draw)."""
    if not p.tables:
        return
    col_table = np.empty(L.num_generic, dtype=np.int64)
    col_local = np.empty(L.num_generic, dtype=np.int64)
    for ti, tb in enumerate(p.tables):
        col_table[tb.col0:tb.col0 + tb.size] = ti
        col_local[tb.col0:tb.col0 + tb.size] = np.arange(tb.size)
    lo = leaf_of[:, : L.num_vars]
    miss = np.isnan(Xf) | ((L.var_kinds == VAR_CATEGORICAL)[None, :] & (Xf < 0))
    rows, vars_ = np.nonzero(miss & (lo >= 0))
    if rows.size == 0:
        return
    cols = lo[rows, vars_]
    for ti, tb in enumerate(p.tables):
        sel = col_table[cols] == ti
        if not sel.any():
            continue
        loc = col_local[cols[sel]]
        if how == "mode":
            vals = np.asarray(tb.cls.mode(tb.params), dtype=np.float64)[loc]
        else:
            vals = np.asarray(tb.cls.sample(tb.params, loc, rng), dtype=np.float64)
        out[rows[sel], vars_[sel]] = vals


def reached_leaves(L: Layout, leaf_of: np.ndarray) -> np.ndarray:
    """(n, num_generic) with 1 where a row's selected tree reaches that leaf column."""
    resp = np.zeros((leaf_of.shape[0], max(L.num_generic, 1)))
    r, v = np.nonzero(leaf_of[:, : L.num_vars] >= 0)
    resp[r, leaf_of[r, v]] = 1.0
    return resp


# ---------------------------------------------------------------------- upward passes
def _scaled_pass(L: Layout, p: Parameters, m: RowMap) -> tuple:
    """The layout and parameter arrays of the scaled upward pass on the rows ``m``, in
    the order the likelihood, node-value and flow kernels take them (after ``X, LP,
    B``). ``L.live`` (rows reused) for the root value alone, ``L.rows`` where every
    node's value is read after the pass (node values, flows)."""
    return (L.group_kind, L.group_ptr, L.group_in_ptr, L.group_in, L.block_end, m.plan,
            L.child_ptr, L.child_idx, p.wlin, L.edge_group, m.row, m.edge_row, m.group_slot,
            L.leaf_var, L.leaf_state, L.leaf_col, L.sum_pos, p.gtab, p.ltab, p.ltab_max,
            L.node_grp)


def root_values(L: Layout, p: Parameters, ws: Workspace, Xf: np.ndarray, maxmode: bool,
                method: str) -> np.ndarray:
    """The root's log value per row (sum or max-product upward pass)."""
    n = Xf.shape[0]
    out = np.empty(n, dtype=np.float64)
    for s in range(0, n, ROWS_PER_CALL):
        Xc = Xf[s:s + ROWS_PER_CALL]
        LP = leaf_lp(L, p, Xc, maxmode, scaled=method == "scaled")
        o = out[s:s + Xc.shape[0]]
        if method == "scaled":
            sp = row_split(Xc.shape[0], UPWARD_CHUNK, _scaled_bytes(L, L.live))
            flag = np.zeros(Xc.shape[0], dtype=np.int32)
            _threads.run_split(scaled_ll_kernel, sp, Xc, LP, sp.width, *_scaled_pass(L, p, L.live),
                               maxmode, *ws.scaled(sp.T, sp.width, L.live), o, flag)
            redo = np.flatnonzero(flag)
            if redo.size:
                Xr = Xc[redo]
                o[redo] = log_root(L, p, ws, Xr, leaf_lp(L, p, Xr, maxmode), maxmode)
        else:
            o[:] = log_root(L, p, ws, Xc, LP, maxmode)
    return out


def log_root(L: Layout, p: Parameters, ws: Workspace, Xc: np.ndarray, LP: np.ndarray,
             maxmode: bool) -> np.ndarray:
    """The float64 log-space upward pass of one call's rows."""
    Xc = np.ascontiguousarray(Xc)
    LP = np.ascontiguousarray(LP)
    out = np.empty(Xc.shape[0], dtype=np.float64)
    T, B = threads_and_chunk(Xc.shape[0], LOG_CHUNK)
    _threads.run(log_likelihood_kernel, T, Xc, LP, B, L.kind, L.child_ptr, L.child_idx,
                 p.log_weights, L.leaf_var, L.leaf_state, L.leaf_col, L.sum_pos, maxmode,
                 ws.log_values(T, B), out)
    return out


def node_values(L: Layout, p: Parameters, ws: Workspace, Xf: np.ndarray, idx: np.ndarray,
                method: str) -> np.ndarray:
    """(n, len(idx)) log values of the nodes ``idx``, one upward pass."""
    n = Xf.shape[0]
    out = np.empty((n, idx.size), dtype=np.float64)
    if idx.size == 0:
        return out
    for s in range(0, n, ROWS_PER_CALL):
        Xc = Xf[s:s + ROWS_PER_CALL]
        LP = leaf_lp(L, p, Xc, False, scaled=method == "scaled")
        o = np.empty((Xc.shape[0], idx.size), dtype=np.float64)
        if method == "scaled":
            T, B = threads_and_chunk(Xc.shape[0], column_cap(UPWARD_CHUNK, _scaled_bytes(L, L.rows)))
            flag = np.zeros(Xc.shape[0], dtype=np.int32)
            _threads.run(scaled_nodes_kernel, T, Xc, LP, B, *_scaled_pass(L, p, L.rows), idx,
                         *ws.scaled(T, B, L.rows), o, flag)
            redo = np.flatnonzero(flag)
            if redo.size:
                Xr = Xc[redo]
                o[redo] = log_nodes(L, p, ws, Xr, leaf_lp(L, p, Xr, False), idx)
        else:
            o = log_nodes(L, p, ws, Xc, LP, idx)
        out[s:s + Xc.shape[0]] = o
    return out


def log_nodes(L: Layout, p: Parameters, ws: Workspace, Xc: np.ndarray, LP: np.ndarray,
              idx: np.ndarray) -> np.ndarray:
    Xc = np.ascontiguousarray(Xc)
    LP = np.ascontiguousarray(LP)
    out = np.empty((Xc.shape[0], idx.size), dtype=np.float64)
    T, B = threads_and_chunk(Xc.shape[0], LOG_CHUNK)
    _threads.run(log_nodes_kernel, T,
                 Xc, LP, B, L.kind, L.child_ptr, L.child_idx, p.log_weights, L.leaf_var,
                 L.leaf_state, L.leaf_col, L.sum_pos, idx, ws.log_values(T, B), out)
    return out


# ---------------------------------------------------------------------- downward passes
def mpe_pass(L: Layout, p: Parameters, ws: Workspace, Xf: np.ndarray, maxmode: bool,
             weighted: bool, do_counts: bool, method: str, fill: bool = True):
    """Upward + downward selection. Returns (X_out, leaf_of, val, counts).

    ``counts`` is None unless ``do_counts`` (saves zeroing one float per edge);
    ``X_out`` and ``leaf_of`` are None unless ``fill`` (counts only: no copy of the
    data, no write per reached leaf).
    """
    n = Xf.shape[0]
    scaled = method == "scaled"
    code = 0 if scaled else 1
    if n <= ROWS_PER_CALL:
        LP = leaf_lp(L, p, Xf, maxmode, scaled)
        return _mpe_call(L, p, ws, Xf, LP, maxmode, weighted, do_counts, fill, code)
    out = Xf.copy() if fill else None
    leaf_of = np.full((n, max(L.num_vars, 1)), -1, dtype=np.int32) if fill else None
    val = np.empty(n, dtype=np.float64)
    counts = np.zeros(p.weights.size, dtype=np.float64) if do_counts else None
    for s in range(0, n, ROWS_PER_CALL):
        sl = slice(s, min(n, s + ROWS_PER_CALL))
        Xc = Xf[sl]
        LP = leaf_lp(L, p, Xc, maxmode, scaled)
        _merge_mpe((out, leaf_of, val, counts), sl,
                   _mpe_call(L, p, ws, Xc, LP, maxmode, weighted, do_counts, fill, code))
    return out, leaf_of, val, counts


def _merge_mpe(dst: tuple, rows, part: tuple) -> None:
    """Write the (completions, leaf columns, values, counts) of an MPE call on
    ``rows`` into ``dst``; completions are None without fill, counts without counts."""
    out, leaf_of, val, counts = dst
    o, lo, v, c = part
    val[rows] = v
    if out is not None:
        out[rows], leaf_of[rows] = o, lo
    if counts is not None:
        counts += c


#: dummy (T, 1, ...) buffers of the scaled pass for a log-space MPE call
_LOG_DUMMIES = [(2, np.float32), (2, np.int64), (2, np.float32), (2, np.float64),
                (2, np.float32), (2, np.int64), (2, np.int32), (3, np.float32),
                (2, np.float64), (3, np.int32)]


def arg_dtype(L: Layout) -> type:
    """The dtype of the recorded choices: ``kernels.walk.ARG_DTYPE`` unless a node has
    more children than it holds."""
    return ARG_DTYPE if L.max_fanin <= np.iinfo(ARG_DTYPE).max else np.int32


def _mpe_call(L, p, ws, Xc, LP, maxmode, weighted, do_counts, fill, method_code):
    nr = Xc.shape[0]
    if method_code == 0:
        sp = row_split(nr, SCALED_CHUNK, _scaled_bytes(L, L.live) + 4 * L.sum_nodes.size)
    else:
        sp = _threads.split(nr, _numba_config.num_threads(), LOG_CHUNK, LOG_CHUNK)
    T, B = sp.T, sp.width
    if fill:
        out = Xc.copy()
        leaf_of = np.full((nr, max(L.num_vars, 1)), -1, dtype=np.int32)
    else:
        out, leaf_of = np.zeros((1, 1)), np.zeros((1, 1), dtype=np.int32)
    val = np.empty(nr, dtype=np.float64)
    flag = np.zeros(nr, dtype=np.int32)
    nw = p.weights.size
    counts = np.zeros((T, max(nw, 1) if do_counts else 1), dtype=np.float64)
    if method_code == 0:
        sws = ws.scaled(T, B, L.live)
        V = np.zeros((1, 1, 1))
    else:
        sws = tuple(np.zeros((T,) + (1,) * k, dtype=d) for k, d in _LOG_DUMMIES)
        V = ws.log_values(T, B)
    arg = ws.buffer("ARG", (T, max(L.sum_nodes.size, 1), B), arg_dtype(L))
    reach = ws.buffer("REACH", (T, L.num_nodes), np.uint64)
    _threads.run_split(mpe_kernel, sp,
                 Xc, LP, B, method_code, maxmode, weighted, do_counts, fill, L.kind,
                 L.child_ptr, L.child_idx, p.log_weights, p.wlin, L.leaf_var, L.leaf_state,
                 L.leaf_col, L.sum_pos, p.gtab, p.ltab, p.ltab_max, L.sum_edge_of,
                 L.group_kind, L.group_ptr, L.group_in_ptr, L.group_in, L.block_end,
                 L.live.plan, L.edge_group, L.live.row, L.live.edge_row, L.live.group_slot,
                 L.node_grp, V, *sws,
                 arg, reach, out, leaf_of, val, flag, counts)
    counts = counts.sum(axis=0)[:nw] if do_counts else None
    if not fill:
        out = leaf_of = None
    redo = np.flatnonzero(flag)
    if redo.size:
        Xr = np.ascontiguousarray(Xc[redo])
        _merge_mpe((out, leaf_of, val, counts), redo,
                   _mpe_call(L, p, ws, Xr, leaf_lp(L, p, Xr, maxmode), maxmode, weighted,
                             do_counts, fill, 1))
    return out, leaf_of, val, counts


def sample_rows(L: Layout, p: Parameters, ws: Workspace, Xf: np.ndarray,
                seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Draws for the missing entries of ``Xf`` (indicators; generic leaves are filled
    by the caller from ``leaf_of``): ``(out, leaf_of, log P(evidence))``."""
    n = Xf.shape[0]
    out = Xf.copy()
    leaf_of = np.full((n, max(L.num_vars, 1)), -1, dtype=np.int32)
    ll = np.empty(n, dtype=np.float64)
    for s in range(0, n, ROWS_PER_CALL):
        sl = slice(s, min(n, s + ROWS_PER_CALL))
        Xc = np.ascontiguousarray(Xf[sl])
        LP = leaf_lp(L, p, Xc, False)
        T, B = threads_and_chunk(Xc.shape[0], LOG_CHUNK)
        o, lo, lc = Xc.copy(), leaf_of[sl].copy(), np.empty(Xc.shape[0])
        reach = ws.buffer("REACH", (T, L.num_nodes), np.uint64)
        # rows are numbered globally so chunking does not change the draws
        _threads.run(sample_kernel, T, Xc, LP, B, L.kind, L.child_ptr, L.child_idx,
                     p.log_weights, L.leaf_var, L.leaf_state, L.leaf_col, L.sum_pos, seed, s,
                     ws.log_values(T, B), reach, o, lo, lc)
        out[sl], leaf_of[sl], ll[sl] = o, lo, lc
    return out, leaf_of, ll


# ---------------------------------------------------------------------- derivatives
def backward(L: Layout, p: Parameters, ws: Workspace, Xf: np.ndarray, sel: np.ndarray | None,
             want_leaf: bool, method: str = "scaled"):
    """(ll, counts, log derivatives, leaf responsibilities) of the derivative pass;
    ``sel``: the nodes whose log derivatives to return (None: none)."""
    n = Xf.shape[0]
    want_full = sel is not None
    sel = np.asarray(sel if want_full else (), dtype=np.int64)
    counts = np.zeros(p.weights.size, dtype=np.float64)
    ll = np.empty(n, dtype=np.float64)
    full = np.empty((n, sel.size) if want_full else (0, 0), dtype=np.float64)
    resp = np.zeros((n, L.num_generic if want_leaf else 0), dtype=np.float64)
    call = _flow_call if method == "scaled" else _log_backward_call
    for s in range(0, n, ROWS_PER_CALL):
        sl = slice(s, min(n, s + ROWS_PER_CALL))
        Xc = np.ascontiguousarray(Xf[sl])
        lc, cnt, fo, ro = call(L, p, ws, Xc, want_full, resp.shape[1], sel)
        counts += cnt
        ll[sl] = lc
        if want_full:
            full[sl] = fo
        resp[sl] = ro
    return ll, counts, full, resp


def _flow_call(L, p, ws, Xc, want_full, width, sel):
    """Scaled upward + backward pass; flagged rows are redone on the log path."""
    nr, N, nw = Xc.shape[0], L.num_nodes, p.weights.size
    LP = leaf_lp(L, p, Xc, False, scaled=True)
    full_bytes = 8 * (L.num_rows + L.num_groups + (L.num_nodes if want_full else 0))
    T, B = threads_and_chunk(nr, column_cap(FLOW_CHUNK, _scaled_bytes(L, L.rows) + full_bytes))
    cnt, fo, ro, lc = _backward_outputs(nw, nr, T, want_full, width, sel.size)
    flag = np.zeros(nr, dtype=np.int32)
    bufs = (ws.buffer("GD", (T, L.num_rows, B), np.float64),
            ws.buffer("GP", (T, N, B) if want_full else (T, 1, 1), np.float64),
            ws.buffer("FAC64", (T, L.num_groups, B), np.float64),
            ws.buffer("PS", (T, 4, max(L.max_fanin, B)), np.float64),
            ws.buffer("Q", (T, L.max_block, B), np.float64))
    _threads.run(scaled_flow_kernel, T, Xc, LP, B, *_scaled_pass(L, p, L.rows),
                 L.kind, L.sum_edge_of, want_full, sel,
                 *ws.scaled(T, B, L.rows), *bufs, fo, cnt, ro, lc, flag)
    counts = cnt.sum(axis=0)[:nw]
    redo = np.flatnonzero(flag)
    if redo.size:
        l2, c2, f2, r2 = _log_backward_call(L, p, ws, np.ascontiguousarray(Xc[redo]),
                                            want_full, width, sel)
        lc[redo] = l2
        counts += c2
        if want_full:
            fo[redo] = f2
        ro[redo] = r2
    return lc, counts, fo, ro


def _backward_outputs(nw: int, nr: int, T: int, want_full: bool, width: int, nsel: int):
    """(per-thread counts, log derivatives, leaf responsibilities, ll) of one call."""
    cnt = np.zeros((T, max(nw, 1)), dtype=np.float64)
    fo = np.empty((nr, nsel) if want_full else (1, 1), dtype=np.float64)
    return cnt, fo, np.zeros((nr, width), dtype=np.float64), np.empty(nr, dtype=np.float64)


def _log_backward_call(L, p, ws, Xc, want_full, width, sel):
    """Float64 log-space upward + backward pass of one call's rows."""
    nr, nw = Xc.shape[0], p.weights.size
    LP = leaf_lp(L, p, Xc, False)
    T, B = threads_and_chunk(nr, LOG_CHUNK)
    cnt, fo, ro, lc = _backward_outputs(nw, nr, T, want_full, width, sel.size)
    _threads.run(backward_kernel, T, Xc, LP, B, L.kind, L.child_ptr, L.child_idx,
                 p.log_weights, L.leaf_var, L.leaf_state, L.leaf_col, L.sum_pos, L.sum_edge_of,
                 nw, want_full, sel, ws.log_values(T, B), ws.log_values(T, B, "D"), fo, cnt,
                 ro, lc)
    return lc, cnt.sum(axis=0)[:nw], fo, ro
