"""Compile the structure IR into flat arrays and query it with cached numba kernels.

``net = spnkit.compile(root)`` validates ``root`` (an invalid network never
compiles) and lays it out as arrays:

- nodes in topological order (children before parents, root last), grouped into
  *scale groups* (see :mod:`spnkit.kernels.scaled`) that also serve as layers;
- ``kind`` codes (0 indicator, 1 other leaf, 2 sum, 3 product), CSR children
  ``child_ptr`` / ``child_idx``, ``log_weights`` aligned with ``child_idx``
  (0 for product edges);
- leaf tables: ``leaf_var``, ``leaf_state`` for indicators; other leaves are
  grouped by leaf type (one vectorised ``log_prob`` call per type per batch) and
  their packed parameters kept per type.

Sum weights as a flat vector: ``net.weights`` holds one weight per *sum edge*,
sum nodes in compiled order and each node's children in IR order; sum node
``net.sum_nodes[i]`` owns ``net.weights[net.sum_edge_ptr[i]:net.sum_edge_ptr[i+1]]``
and ``net.sum_edge_pos`` maps every sum edge to its position in ``child_idx``. All
edge statistics (``expected_counts``, ``mpe_counts``) are aligned with
``net.weights``.

Queries run batched, in chunks (bounded memory), parallel over chunks. Default
``method="scaled"`` (``dtype="float32"``): scaled linear-domain arithmetic with exact
fallback to the float64 log-space path for rows that could underflow;
``method="log"`` (``dtype="float64"``): the float64 log-space path.

Threads: a network can be queried from many threads at once (work buffers are per
thread, parameters are replaced, never written in place, and the kernels release
the GIL); each batch query also runs parallel over chunks of rows, on
``numba.get_num_threads()`` threads (:mod:`spnkit._threads`).

Precision (what each path guarantees; tested in ``tests/core/test_precision.py``):

- ``dtype="float32"`` (default): node values are stored as float32 with a per-row
  power-of-two scale (no underflow: rows that could underflow are redone in
  float64). Sums accumulate float32 products in float32 (sums of more than
  ``kernels.scaled.ACC32_MAX_CHILDREN`` = 16 children: float32 partial sums of 16
  added in float64) and divide by their weight sum as evaluated in the same order,
  so a sum adds at most about ``min(C, 16) + 2`` float32 roundings (relative 6e-8
  each) and a marginalised sum is exactly 1. A product of more than
  ``kernels.scaled.LONG_PRODUCT`` = 8 factors is multiplied in float64 with its
  exponent tracked in its own scale (no underflow, no fallback, however many small
  factors: tested up to 5000); its value carries the float32 roundings of its
  factors (a product of ``F`` factors: about ``sqrt(F) * 6e-8`` relative). Tested: ``|error| <= 1e-6 max(1,
  |log P|)`` on random networks, dense blocks, a 200k-child sum and depth 800. A
  fully missing row gives log 1 = 0 to within 1e-9 (exactly 0 on the tested
  networks). Zero-probability rows give exactly -inf.
- ``dtype="float64"``: float64 log-space arithmetic throughout (log-sum-exp per
  sum): about 1e-15 relative per level; slower.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _numba_config, _threads
from .kernels.checks import to_float_checked
from .kernels.downward import mpe_kernel
from .kernels.flow import scaled_flow_kernel
from .kernels.logspace import (
    backward_kernel,
    log_likelihood_kernel,
    sample_kernel,
)
from .kernels.nodes import (
    log_nodes_kernel,
    scaled_nodes_kernel,
)
from .kernels.scaled import (
    GROUP_PRODUCT,
    GROUP_TRACKED,
    LONG_PRODUCT,
    scaled_ll_kernel,
    weight_sums,
)
from .kernels.walk import MAX_ROWS as WALK_MAX_ROWS
from .layout import Layout, row_plan
from .structure.nodes import Indicator, Leaf, Node, Product, Sum, topological_order
from .structure.validity import ValidityReport, validate
from .workspace import WorkSizes, Workspace

__all__ = ["CheckedData", "CompiledSPN", "compile"]

KIND_INDICATOR, KIND_LEAF, KIND_SUM, KIND_PRODUCT = 0, 1, 2, 3
VAR_UNUSED, VAR_CATEGORICAL, VAR_REAL = 0, 1, 2
_METHODS = ("scaled", "log")
#: value dtype of each path: ``dtype="float32"`` is the scaled path, ``"float64"`` the log path
_DTYPES = {"float32": "scaled", "float64": "log"}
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
#: walk.MAX_ROWS rows at a time);
SCALED_CHUNK = 128
#: derivatives, flows and soft-EM statistics (float64 derivatives: twice the buffer):
#: 128 columns, 2000 rows' expected counts 0.44 -> 0.34 s against 64;
FLOW_CHUNK = 128
#: the float64 log-space path
LOG_CHUNK = 16
#: input dtypes ``check_data`` converts and checks in one pass (others: a float64 copy first)
_CHECK_DTYPES = tuple(np.dtype(t) for t in (np.int64, np.int32, np.float64, np.float32))
#: inputs with at least this many entries are checked in parallel
_PARALLEL_CHECK_MIN = 1 << 16
# (sampling walks a log-space chunk at once: at most walk.MAX_ROWS rows)
assert LOG_CHUNK <= WALK_MAX_ROWS


class CheckedData:
    """Rows checked once by :meth:`CompiledSPN.prepare`: every query takes them in
    place of ``X`` and skips its input checks (e.g. every iteration of ``fit``).

    Valid for any network over the same variables (number, kinds, state counts);
    another network checks them again. Behaves as a read-only 2-D array for ``len``,
    ``shape``, ``np.asarray`` and indexing (which gives plain arrays, checked again
    when queried). ``array`` is the checked float64 copy: do not modify it.
    """

    __slots__ = ("array", "input_dtype", "signature")

    def __init__(self, array: np.ndarray, signature: tuple, input_dtype: np.dtype) -> None:
        self.array = array
        self.signature = signature
        self.input_dtype = input_dtype

    def __len__(self) -> int:
        return int(self.array.shape[0])

    @property
    def shape(self) -> tuple[int, ...]:
        return self.array.shape

    @property
    def ndim(self) -> int:
        return 2

    def __getitem__(self, key: Any) -> np.ndarray:
        return self.array[key]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        if dtype is not None and np.dtype(dtype) != self.array.dtype:
            return self.array.astype(dtype)
        return self.array.copy() if copy else self.array

    def copy(self) -> np.ndarray:
        return self.array.copy()


class _LeafTable:
    """All leaves of one (non-indicator) leaf type: columns col0..col0+m of LP."""

    __slots__ = ("cls", "col0", "names", "nodes", "params", "vars")

    def __init__(self, cls, col0, nodes, vars_, params, names):
        self.cls = cls
        self.col0 = col0
        self.nodes = nodes
        self.vars = vars_
        self.params = params
        self.names = names

    @property
    def size(self) -> int:
        return int(self.vars.shape[0])

    def copy(self) -> _LeafTable:
        return _LeafTable(self.cls, self.col0, self.nodes.copy(), self.vars.copy(),
                          {k: v.copy() for k, v in self.params.items()}, list(self.names))


def compile(root: Node, normalize: bool = False) -> CompiledSPN:
    """Validate ``root`` and compile it into a :class:`CompiledSPN`.

    ``normalize=True`` accepts sum weights that do not sum to one and normalises them.
    """
    report = validate(root, normalize=normalize)
    order = topological_order(root)
    return CompiledSPN._from_order(order, report)


def _group_layout(order: list[Node]):
    """Assign scale groups; returns (group id per node position, group kinds, keys)."""
    key_to_gid: dict[tuple, int] = {}
    gkinds: list[int] = []
    gins: list[tuple[int, ...]] = []
    gid_of: dict[int, int] = {}
    node_gid = np.empty(len(order), dtype=np.int64)

    def gid_for(key, kind, ins):
        g = key_to_gid.get(key)
        if g is None:
            g = len(gkinds)
            key_to_gid[key] = g
            gkinds.append(kind)
            gins.append(ins)
        return g

    gid_for(("unit",), 0, ())
    for i, node in enumerate(order):
        if type(node) is Indicator:
            g = 0
        elif isinstance(node, Leaf):
            g = gid_for(("leaf", node.var), 1, ())
        elif isinstance(node, Product):
            ins = tuple(sorted(gid_of[id(c)] for c in node.children))
            if len(node.children) > LONG_PRODUCT:
                # its own group: the product's exponent is part of the group scale
                g = gid_for(("tracked", i), GROUP_TRACKED, ins)
            else:
                g = gid_for(("prod", ins), GROUP_PRODUCT, ins)
        else:
            ins = tuple(sorted({gid_of[id(c)] for c in node.children}))
            g = gid_for(("sum", node.scope_mask, ins), 2, ins)
        gid_of[id(node)] = g
        node_gid[i] = g
    return node_gid, gkinds, gins


class CompiledSPN:
    """A compiled, queryable SPN (flat arrays + cached numba kernels).

    Build with :func:`spnkit.compile` or :func:`spnkit.load`. Data ``X`` has shape
    ``(n, num_vars)``; missing values are -1 for categorical and NaN for real
    variables; columns of variables the network does not use are ignored.
    """

    # ------------------------------------------------------------------ building
    @classmethod
    def _from_order(cls, order: list[Node], report: ValidityReport | None) -> CompiledSPN:
        node_gid, gkinds, gins = _group_layout(order)
        perm = np.lexsort((np.arange(len(order)), node_gid))  # by group, then topo
        nodes = [order[i] for i in perm]
        pos = {id(nd): i for i, nd in enumerate(nodes)}
        N = len(nodes)
        kind = np.empty(N, dtype=np.int8)
        ptr = np.zeros(N + 1, dtype=np.int64)
        leaf_var = np.full(N, -1, dtype=np.int32)
        leaf_state = np.full(N, -1, dtype=np.int32)
        ind_states = np.full(N, -1, dtype=np.int32)
        names = [nd.name for nd in nodes]
        children: list[int] = []
        weights_list: list[np.ndarray] = []
        leaf_groups: dict[type, list[int]] = {}
        for i, nd in enumerate(nodes):
            if type(nd) is Indicator:
                kind[i] = KIND_INDICATOR
                leaf_var[i] = nd.var
                leaf_state[i] = nd.state
                ind_states[i] = -1 if nd.num_states is None else nd.num_states
            elif isinstance(nd, Leaf):
                kind[i] = KIND_LEAF
                leaf_var[i] = nd.var
                leaf_groups.setdefault(type(nd), []).append(i)
            elif isinstance(nd, Sum):
                kind[i] = KIND_SUM
                children.extend(pos[id(c)] for c in nd.children)
                w = np.asarray(nd.weights, dtype=np.float64)
                weights_list.append(w / w.sum())
            else:
                kind[i] = KIND_PRODUCT
                children.extend(pos[id(c)] for c in nd.children)
            ptr[i + 1] = len(children)
        tables = []
        col = 0
        for lcls, idxs in leaf_groups.items():
            leaves = [nodes[i] for i in idxs]
            params = {k: np.ascontiguousarray(v) for k, v in lcls.pack(leaves).items()}
            tables.append(_LeafTable(lcls, col, np.array(idxs, dtype=np.int64),
                                     np.array([lf.var for lf in leaves], dtype=np.int64),
                                     params, [lf.name for lf in leaves]))
            col += len(idxs)
        net = cls.__new__(cls)
        net._init_arrays(
            kind=kind, ptr=ptr, child_idx=np.array(children, dtype=np.int32),
            leaf_var=leaf_var, leaf_state=leaf_state, ind_states=ind_states,
            sum_weights=np.concatenate(weights_list) if weights_list else np.zeros(0),
            node_grp=node_gid[perm].astype(np.int32), gkinds=np.array(gkinds, dtype=np.int8),
            gins=gins, tables=tables, names=names, report=report,
        )
        return net

    def _init_arrays(self, *, kind, ptr, child_idx, leaf_var, leaf_state, ind_states,
                     sum_weights, node_grp, gkinds, gins, tables, names, report) -> None:
        N = kind.shape[0]
        self.kind = kind
        self.child_ptr = ptr
        self.child_idx = child_idx
        self.leaf_var = leaf_var
        self.leaf_state = leaf_state
        self._ind_states = ind_states
        self.node_grp = node_grp
        self.group_kind = gkinds
        G = gkinds.shape[0]
        self.group_ptr = np.searchsorted(node_grp, np.arange(G + 1)).astype(np.int64)
        gin_ptr = np.zeros(G + 1, dtype=np.int64)
        gin_ptr[1:] = np.cumsum([len(x) for x in gins])
        self._gin_ptr = gin_ptr
        self._gin = np.array([h for x in gins for h in x], dtype=np.int32)
        self._gins = gins
        self._tables: list[_LeafTable] = tables
        self.node_names: list[str | None] = names
        self.root_index = N - 1
        leaf_col = np.full(N, -1, dtype=np.int32)
        for tb in tables:
            leaf_col[tb.nodes] = tb.col0 + np.arange(tb.size, dtype=np.int32)
        self.leaf_col = leaf_col
        self._num_generic = int(sum(tb.size for tb in tables))
        is_sum = kind == KIND_SUM
        self.sum_nodes = np.flatnonzero(is_sum).astype(np.int64)
        sum_pos = np.full(N, -1, dtype=np.int32)
        sum_pos[self.sum_nodes] = np.arange(self.sum_nodes.size, dtype=np.int32)
        self._sum_pos = sum_pos
        deg = np.diff(ptr)
        edge_owner = np.repeat(np.arange(N), deg)
        edge_is_sum = is_sum[edge_owner]
        self.sum_edge_pos = np.flatnonzero(edge_is_sum).astype(np.int64)
        sedge = np.full(child_idx.shape[0], -1, dtype=np.int32)
        sedge[self.sum_edge_pos] = np.arange(self.sum_edge_pos.size, dtype=np.int32)
        self._sedge = sedge
        sptr = np.zeros(self.sum_nodes.size + 1, dtype=np.int64)
        sptr[1:] = np.cumsum(deg[self.sum_nodes])
        self.sum_edge_ptr = sptr
        self._egrp = node_grp[child_idx].astype(np.int32) if child_idx.size else child_idx
        self._gdense, _ = self._dense_groups()
        self._bend, self._dense_k = self._sum_blocks()
        self._max_fanin = int(np.diff(ptr).max()) if N else 1
        # products whose parents are all sums are computed on the fly by those sums
        # (not tracked products: their exponent is computed in their own group)
        parent_is_prod = np.zeros(N, dtype=bool)
        prod_edges = ~edge_is_sum
        parent_is_prod[child_idx[prod_edges]] = True
        virt = (kind == KIND_PRODUCT) & ~parent_is_prod & (gkinds[node_grp] == GROUP_PRODUCT)
        if N:
            virt[N - 1] = False
        # compact rows of the scaled buffer: only stored (non-virtual) nodes get one
        mrow = np.full(N, -1, dtype=np.int32)
        mrow[~virt] = np.arange(int((~virt).sum()), dtype=np.int32)
        self._mrow = mrow
        #: buffer row of every edge's child (-1: a virtual product)
        self._erow = mrow[child_idx] if child_idx.size else np.zeros(0, dtype=np.int32)
        self._num_rows = int((~virt).sum())
        self._rplan = row_plan(kind, ptr, child_idx, mrow, self._erow, node_grp, gkinds,
                               self.group_ptr, gin_ptr, self._bend)
        # variables
        vkinds: dict[int, int] = {}
        vstates: dict[int, int] = {}
        for i in np.flatnonzero(kind == KIND_INDICATOR):
            v = int(leaf_var[i])
            vkinds[v] = VAR_CATEGORICAL
            k = int(ind_states[i]) if ind_states[i] >= 0 else int(leaf_state[i]) + 1
            vstates[v] = max(vstates.get(v, 0), k)
        for tb in tables:
            real = tb.cls.value_type == "real"
            for j, v in enumerate(tb.vars):
                v = int(v)
                vkinds[v] = VAR_REAL if real else VAR_CATEGORICAL
                if not real:
                    leaf = tb.cls.unpack(tb.params, j, v, None)
                    k = leaf.num_states
                    if k is not None:
                        vstates[v] = max(vstates.get(v, 0), int(k))
        nv = max(vkinds) + 1 if vkinds else 0
        self.num_vars = nv
        self.var_kinds = np.zeros(nv, dtype=np.int8)
        self.num_states = np.full(nv, -1, dtype=np.int64)
        for v, k in vkinds.items():
            self.var_kinds[v] = k
        for v, k in vstates.items():
            self.num_states[v] = k
        #: what CheckedData rows must match to skip the checks
        self._data_sig = (nv, self.var_kinds.tobytes(), self.num_states.tobytes())
        #: per variable: its number of states if categorical (checked), else -2
        self._state_limit = np.where(self.var_kinds == VAR_CATEGORICAL, self.num_states,
                                     -2).astype(np.int64)
        self.report = report
        self.layout = Layout(
            kind=kind, child_ptr=ptr, child_idx=child_idx, leaf_var=leaf_var,
            leaf_state=leaf_state, indicator_states=ind_states, leaf_col=self.leaf_col,
            num_generic=self._num_generic, node_grp=node_grp, group_kind=gkinds,
            group_ptr=self.group_ptr, group_in_ptr=gin_ptr, group_in=self._gin,
            edge_group=self._egrp, sum_nodes=self.sum_nodes, sum_pos=sum_pos,
            sum_edge_pos=self.sum_edge_pos, sum_edge_ptr=sptr, sum_edge_of=sedge,
            dense_groups=self._gdense, max_dense=int(max([1] + [
                int(self.group_ptr[g + 1] - self.group_ptr[g])
                for g in np.flatnonzero(self._gdense)])),
            block_end=self._bend, max_block=self._dense_k, max_fanin=self._max_fanin,
            buffer_row=mrow, edge_row=self._erow, num_rows=self._num_rows,
            row_plan=self._rplan)
        self._build_state_tables()
        #: free-form JSON-able metadata saved with the model (e.g. class names)
        self.metadata: dict[str, Any] = {}
        self._ws = Workspace(WorkSizes(
            num_nodes=self.num_nodes, num_rows=self._num_rows, num_groups=self.num_groups,
            num_vars=self.num_vars, max_fanin=self._max_fanin, max_block=self._dense_k))
        self._set_sum_weights(sum_weights)
        self.depth = self._compute_depth()

    def _build_state_tables(self) -> None:
        """Linear state tables of the table leaves (``Leaf.state_table``), new arrays.

        ``_ltab[col, state]``, ``_ltab_max[col]`` (max over states) and ``_gtab[g]``
        (leaf group ``g`` is all table leaves: evaluated in the kernel, no log_prob).
        """
        width = max([int(k) for k in self.num_states] + [1])
        ltab = np.zeros((max(self._num_generic, 1), width), dtype=np.float64)
        is_tab = np.zeros(max(self._num_generic, 1), dtype=bool)
        for tb in self._tables:
            if tb.cls.value_type != "categorical":
                continue
            t = tb.cls.state_table(tb.params)
            if t is None:
                continue
            t = np.asarray(t, dtype=np.float64)
            k = min(t.shape[1], width)
            ltab[tb.col0:tb.col0 + tb.size, :k] = t[:, :k]
            is_tab[tb.col0:tb.col0 + tb.size] = True
        gtab = np.zeros(self.num_groups, dtype=np.int8)
        for g in np.flatnonzero(self.group_kind == 1):
            n0, n1 = int(self.group_ptr[g]), int(self.group_ptr[g + 1])
            gtab[g] = bool(np.all(is_tab[self.leaf_col[n0:n1]]))
        skip = set()
        for tb in self._tables:
            cols = np.arange(tb.col0, tb.col0 + tb.size)
            grp = self.node_grp[tb.nodes]
            if is_tab[cols].all() and np.all(gtab[grp] == 1):
                skip.add(tb.cls.kind)
        self._ltab, self._ltab_max, self._gtab = ltab, ltab.max(axis=1), gtab
        #: leaf kinds the scaled kernels evaluate themselves (no log_prob needed)
        self._lp_skip = frozenset(skip)

    def _dense_groups(self) -> tuple[np.ndarray, int]:
        """Flag sum groups whose members all share one child list (matrix blocks)."""
        G = self.num_groups
        dense = np.zeros(G, dtype=np.int8)
        kmax = 1
        ptr, ch = self.child_ptr, self.child_idx
        for g in np.flatnonzero(self.group_kind == 2):
            if self._gin_ptr[g + 1] - self._gin_ptr[g] != 1:
                continue
            n0, n1 = int(self.group_ptr[g]), int(self.group_ptr[g + 1])
            deg = ptr[n0 + 1] - ptr[n0]
            if n1 - n0 < 2 or np.any(np.diff(ptr[n0:n1 + 1]) != deg):
                continue
            blk = ch[ptr[n0]:ptr[n1]].reshape(n1 - n0, deg)
            if np.all(blk == blk[0]):
                dense[g] = 1
                kmax = max(kmax, n1 - n0)
        return dense, kmax

    def _sum_blocks(self) -> tuple[np.ndarray, int]:
        """Blocks of consecutive sums of one group sharing one child list.

        ``bend[n]`` is the end (exclusive) of the block starting at sum ``n``; the
        scaled kernel loads each child row once per block. Returns (bend, max size).
        """
        N = self.num_nodes
        bend = np.arange(1, N + 1, dtype=np.int32)
        ptr, ch, grp = self.child_ptr, self.child_idx, self.node_grp
        kind = self.kind
        deg = np.diff(ptr)
        # same[n]: sum n has the same group and child list as sum n - 1
        cand = np.flatnonzero((kind[1:] == KIND_SUM) & (kind[:-1] == KIND_SUM)
                              & (grp[1:] == grp[:-1]) & (deg[1:] == deg[:-1])) + 1
        same = np.zeros(N, dtype=bool)
        for n in cand.tolist():
            a, b = ptr[n - 1], ptr[n]
            same[n] = np.array_equal(ch[a:b], ch[b:ptr[n + 1]])
        starts = np.flatnonzero(~same)
        ends = np.append(starts[1:], N)
        bend[starts] = ends
        kmax = int((ends - starts).max()) if N else 1
        return bend, max(kmax, 1)

    def _compute_depth(self) -> int:
        N = self.kind.shape[0]
        d = [0] * N
        ptr, ch = self.child_ptr.tolist(), self.child_idx.tolist()
        for n in range(N):  # children precede parents
            e0, e1 = ptr[n], ptr[n + 1]
            if e1 > e0:
                d[n] = 1 + max(d[c] for c in ch[e0:e1])
        return d[-1] if N else 0

    def _set_sum_weights(self, w: np.ndarray) -> None:
        E = self.child_idx.shape[0]
        self._weights = np.ascontiguousarray(w, dtype=np.float64)
        self._weights.setflags(write=False)
        logw = np.zeros(E, dtype=np.float64)
        with np.errstate(divide="ignore"):
            logw[self.sum_edge_pos] = np.log(self._weights)
        # float32 weights per edge, then every sum node's weight sum as the scaled
        # kernel evaluates it (wlin[E + node], see kernels.scaled.weight_sums)
        wlin = np.ones(E + self.num_nodes, dtype=np.float32)
        wlin[self.sum_edge_pos] = self._weights
        weight_sums(self.child_ptr, self.kind, wlin)
        self.log_weights = logw
        self._wlin = wlin

    # ------------------------------------------------------------------ properties
    @property
    def num_nodes(self) -> int:
        return int(self.kind.shape[0])

    @property
    def num_edges(self) -> int:
        return int(self.child_idx.shape[0])

    @property
    def num_sums(self) -> int:
        return int(self.sum_nodes.size)

    @property
    def num_products(self) -> int:
        return int((self.kind == KIND_PRODUCT).sum())

    @property
    def num_leaves(self) -> int:
        return int(((self.kind == KIND_INDICATOR) | (self.kind == KIND_LEAF)).sum())

    @property
    def num_params(self) -> int:
        """Number of sum weights plus leaf parameters (indicators have none)."""
        leaf = 0
        for tb in self._tables:
            for v in tb.params.values():
                leaf += int(np.prod(v.shape)) if v.dtype.kind == "f" else 0
        return int(self._weights.size) + leaf

    @property
    def workspace(self) -> Workspace:
        """The queries' work buffers (per thread, reused between calls; see
        :mod:`spnkit.workspace`)."""
        return self._ws

    @property
    def weights(self) -> np.ndarray:
        """Linear sum weights, one per sum edge (read-only; see ``set_weights``)."""
        return self._weights

    @property
    def num_groups(self) -> int:
        return int(self.group_kind.shape[0])

    @property
    def leaf_types(self) -> dict[str, dict[str, Any]]:
        """Per non-indicator leaf type: node indices, variables and packed parameters."""
        return {tb.cls.kind: {"nodes": tb.nodes, "vars": tb.vars, "params": tb.params,
                              "cls": tb.cls} for tb in self._tables}

    def __repr__(self) -> str:
        return (f"CompiledSPN(num_vars={self.num_vars}, num_nodes={self.num_nodes}, "
                f"num_edges={self.num_edges}, num_params={self.num_params}, depth={self.depth})")

    # ------------------------------------------------------------------ parameters
    def set_weights(self, w: np.ndarray, normalize: bool = True) -> None:
        """Replace all sum weights (one per sum edge); renormalised per sum node.

        ``normalize=False`` sets them exactly as given (e.g. to copy the parameters
        of another network bit for bit); they must then already sum to one.
        """
        w = np.asarray(w, dtype=np.float64)
        if w.shape != self._weights.shape:
            raise ValueError(
                f"set_weights: expected {self._weights.size} weights (one per sum edge), "
                f"got shape {w.shape}"
            )
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            bad = int(np.flatnonzero(~np.isfinite(w) | (w < 0))[0])
            raise ValueError(
                f"set_weights: weights must be finite and non-negative, weight {bad} is {w[bad]}"
            )
        totals = np.add.reduceat(w, self.sum_edge_ptr[:-1]) if w.size else np.zeros(0)
        if np.any(totals <= 0):
            i = int(np.flatnonzero(totals <= 0)[0])
            raise ValueError(
                f"set_weights: sum node {int(self.sum_nodes[i])} has weights summing to 0"
            )
        if not normalize:
            if np.any(np.abs(totals - 1.0) > 1e-6):
                i = int(np.flatnonzero(np.abs(totals - 1.0) > 1e-6)[0])
                raise ValueError(f"set_weights(normalize=False): sum node "
                                 f"{int(self.sum_nodes[i])} has weights summing to "
                                 f"{totals[i]:.9g}, expected 1")
            self._set_sum_weights(w.copy())
            return
        self._set_sum_weights(w / np.repeat(totals, np.diff(self.sum_edge_ptr)))

    def set_leaf_params(self, kind: str, params: dict[str, np.ndarray]) -> None:
        """Replace the packed parameters of all leaves of type ``kind`` (validated)."""
        for tb in self._tables:
            if tb.cls.kind == kind:
                new = {k: np.ascontiguousarray(np.asarray(v)) for k, v in params.items()}
                missing = set(tb.params) - set(new)
                if missing:
                    raise ValueError(f"set_leaf_params({kind!r}): missing arrays {sorted(missing)}")
                for j in range(tb.size):
                    tb.cls.unpack(new, j, int(tb.vars[j]), tb.names[j]).check_params()
                tb.params = new
                self._build_state_tables()
                return
        raise ValueError(
            f"set_leaf_params: network has no leaves of type {kind!r} "
            f"(has {[tb.cls.kind for tb in self._tables]})"
        )

    def copy(self) -> CompiledSPN:
        """An independent copy (weights and leaf parameters can then change separately)."""
        new = CompiledSPN.__new__(CompiledSPN)
        new.__dict__.update(self.__dict__)
        new._tables = [tb.copy() for tb in self._tables]
        new.metadata = dict(self.metadata)
        new._ws = self._ws.fresh()
        new._set_sum_weights(self._weights.copy())
        new._build_state_tables()
        return new

    def to_ir(self) -> Node:
        """Rebuild the structure IR with the current weights and leaf parameters."""
        N = self.num_nodes
        built: list[Node | None] = [None] * N
        leaf_of: dict[int, tuple[_LeafTable, int]] = {}
        for tb in self._tables:
            for j, n in enumerate(tb.nodes):
                leaf_of[int(n)] = (tb, j)
        ptr, ch = self.child_ptr, self.child_idx
        for n in range(N):
            k = self.kind[n]
            name = self.node_names[n]
            if k == KIND_INDICATOR:
                st = int(self._ind_states[n])
                built[n] = Indicator(int(self.leaf_var[n]), int(self.leaf_state[n]),
                                     None if st < 0 else st, name=name)
            elif k == KIND_LEAF:
                tb, j = leaf_of[n]
                built[n] = tb.cls.unpack(tb.params, j, int(self.leaf_var[n]), name)
            else:
                kids = [built[c] for c in ch[ptr[n]:ptr[n + 1]]]
                if k == KIND_SUM:
                    i = self._sum_pos[n]
                    w = self._weights[self.sum_edge_ptr[i]:self.sum_edge_ptr[i + 1]]
                    built[n] = Sum(kids, w, name=name)
                else:
                    built[n] = Product(kids, name=name)
        return built[N - 1]

    def to_arrays(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The network as numeric arrays and a JSON-able description (no pickle).

        ``arrays``: ``kind``, ``child_ptr``, ``child_idx``, ``sum_weights``,
        ``leaf_var``, ``leaf_state``, ``indicator_states`` and per leaf type
        ``leaf.<kind>.nodes`` and ``leaf.<kind>.<param>``; ``info``: ``num_nodes``,
        ``num_edges``, ``num_vars``, ``node_names``, ``leaf_types``. The inverse is
        :meth:`from_arrays` (what :func:`spnkit.save` / :func:`spnkit.load` store).
        """
        arrays: dict[str, np.ndarray] = {
            "kind": self.kind,
            "child_ptr": self.child_ptr,
            "child_idx": self.child_idx,
            "sum_weights": np.asarray(self.weights),
            "leaf_var": self.leaf_var,
            "leaf_state": self.leaf_state,
            "indicator_states": self.layout.indicator_states,
        }
        leaf_types = []
        for tb in self._tables:
            kind = tb.cls.kind
            arrays[f"leaf.{kind}.nodes"] = tb.nodes
            for k, v in tb.params.items():
                a = np.asarray(v)
                if a.dtype == object:
                    raise ValueError(f"leaf type {kind!r}: parameter {k!r} is not a numeric "
                                     "array")
                arrays[f"leaf.{kind}.{k}"] = a
            leaf_types.append({"kind": kind, "params": sorted(tb.params)})
        info = {"num_nodes": self.num_nodes, "num_edges": self.num_edges,
                "num_vars": self.num_vars, "node_names": list(self.node_names),
                "leaf_types": leaf_types}
        return arrays, info

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], info: dict[str, Any],
                    leaf_types: dict[str, type] | None = None) -> CompiledSPN:
        """Rebuild a network from :meth:`to_arrays` output (checked as a model file)."""
        from .io import from_arrays

        return from_arrays(arrays, info, leaf_types)

    @classmethod
    def from_order(cls, order: list[Node], report: ValidityReport | None = None) -> CompiledSPN:
        """Compile nodes already in topological order (children first, root last)."""
        return cls._from_order(order, report)

    def index_of(self, name: str) -> int:
        """Compiled index of the node named ``name``."""
        try:
            return self.node_names.index(name)
        except ValueError:
            raise KeyError(f"no node named {name!r}") from None

    # ------------------------------------------------------------------ data checks
    def prepare(self, X: Any, what: str = "X") -> CheckedData:
        """Check ``X`` once for many queries: a :class:`CheckedData` every query takes
        in place of ``X`` without checking it again (the checks of :meth:`check_data`)."""
        if isinstance(X, CheckedData) and X.signature == self._data_sig:
            return X
        dt = X.input_dtype if isinstance(X, CheckedData) else np.asarray(X).dtype
        return CheckedData(self.check_data(X, what), self._data_sig, dt)

    def check_data(self, X: Any, what: str = "X") -> np.ndarray:
        """Validate data and return it as a C-contiguous float64 array (a copy).

        Raises ``ValueError`` naming the column/row for a wrong shape, NaN in a
        categorical column, non-integer or out-of-range states. A :class:`CheckedData`
        prepared for a network over the same variables is returned as is (its array,
        no copy, no checks).
        """
        if isinstance(X, CheckedData):
            if X.signature == self._data_sig:
                return X.array
            X = X.array
        try:
            A = np.asarray(X)
        except Exception as exc:  # pragma: no cover - exotic inputs
            raise ValueError(f"{what}: expected a numeric array, got {type(X).__name__}") from exc
        if A.dtype.kind not in "biuf":
            raise ValueError(f"{what}: expected a numeric array, got dtype {A.dtype}")
        if A.ndim != 2:
            raise ValueError(
                f"{what}: expected a 2-D array of shape (n, {self.num_vars}), got shape {A.shape}"
            )
        if A.shape[1] != self.num_vars:
            raise ValueError(
                f"{what}: expected {self.num_vars} columns (one per variable), got {A.shape[1]}"
            )
        if A.dtype not in _CHECK_DTYPES:
            A = np.array(A, dtype=np.float64, order="C")
            Xf = A  # converted in place below
        else:
            A = np.ascontiguousarray(A)
            Xf = np.empty(A.shape, dtype=np.float64)
        # one pass: convert and check the categorical states (row blocks on the
        # query threads for large inputs)
        big = A.size >= _PARALLEL_CHECK_MIN and _numba_config.num_threads() > 1
        T = min(_numba_config.num_threads(), A.shape[0]) if big else 1
        bad = np.zeros(max(T, 1), dtype=np.uint8)
        if A.shape[0]:
            _threads.run(to_float_checked, T, A, self._state_limit, Xf, bad, T)
        if not bad.any():
            return Xf
        self._raise_data_error(A, Xf, what)
        raise ValueError(f"{what}: invalid categorical states")  # pragma: no cover

    def _raise_data_error(self, A: np.ndarray, Xf: np.ndarray, what: str) -> None:
        """Raise the error naming the first bad categorical entry of ``Xf`` (= ``A``)."""
        cat = np.flatnonzero(self.var_kinds == VAR_CATEGORICAL)
        if cat.size:
            C = Xf if cat.size == Xf.shape[1] else Xf[:, cat]
            integral = A.dtype.kind in "biu"
            K = self.num_states[cat][None, :]
            bad = np.isnan(C) if not integral else np.zeros((1, 1), dtype=bool)
            if bad.any():
                r, c = np.argwhere(bad)[0]
                raise ValueError(
                    f"{what}: NaN in categorical column {cat[c]} (row {r}); categorical "
                    "variables mark missing values with -1"
                )
            bad = C != np.floor(C) if not integral else bad
            if bad.any():
                r, c = np.argwhere(bad)[0]
                raise ValueError(
                    f"{what}: column {cat[c]} (row {r}) holds {float(C[r, c])}; categorical "
                    "variables expect integer states (missing = -1)"
                )
            bad = (C < -1) | (C >= K)
            if bad.any():
                r, c = np.argwhere(bad)[0]
                raise ValueError(
                    f"{what}: column {cat[c]} (row {r}) holds state {C[r, c]:g}, expected "
                    f"a state in [0, {int(K[0, c])}) or -1 for missing"
                )

    # ------------------------------------------------------------------ internals
    def leaf_log_values(self, X: np.ndarray, maxmode: bool = False) -> np.ndarray:
        """(n, layout.num_generic) log values of the non-indicator leaves for checked
        data ``X`` (from :meth:`check_data`); column = ``layout.leaf_col[node]``.
        ``maxmode``: a missing value gives the leaf's maximum (max-product) instead of 0.
        """
        return self._leaf_lp(np.ascontiguousarray(X, dtype=np.float64), maxmode)

    def _leaf_lp(self, Xf: np.ndarray, maxmode: bool, scaled: bool = False) -> np.ndarray:
        """(n, num_generic_leaves) log values of the non-indicator leaves.

        ``scaled=True``: for the scaled kernels, which evaluate table leaves
        themselves (their columns are left at 0).
        """
        n = Xf.shape[0]
        LP = np.zeros((n, max(self._num_generic, 1)), dtype=np.float64)
        for tb in self._tables:
            if scaled and tb.cls.kind in self._lp_skip:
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

    def _threads_and_chunk(self, n: int, cap: int) -> tuple[int, int]:
        """(threads, chunk columns): one thread on one core or for one row.

        Every thread gets the same number of chunks, of about equal size: n = 200 rows
        on 2 threads with ``cap`` 64 are 4 chunks of 50, not 64, 64, 64, 8 (128 rows for
        one thread, 72 for the other). A size is rounded up to a multiple of 16 (whole
        float32 vectors) only where that keeps the number of chunks and the last chunk
        stays within 16 rows of full.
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

    @staticmethod
    def _check_method(method: str, dtype: str | None = None) -> str:
        """The path to run: ``method``, or the one ``dtype`` selects."""
        if method not in _METHODS:
            raise ValueError(f"method: expected one of {_METHODS}, got {method!r}")
        if dtype is None:
            return method
        if dtype not in _DTYPES:
            raise ValueError(f"dtype: expected one of {tuple(_DTYPES)}, got {dtype!r}")
        return _DTYPES[dtype]

    def _root_values(self, Xf: np.ndarray, maxmode: bool, method: str) -> np.ndarray:
        n = Xf.shape[0]
        out = np.empty(n, dtype=np.float64)
        for s in range(0, n, ROWS_PER_CALL):
            Xc = Xf[s:s + ROWS_PER_CALL]
            LP = self._leaf_lp(Xc, maxmode, scaled=method == "scaled")
            o = out[s:s + Xc.shape[0]]
            if method == "scaled":
                T, B = self._threads_and_chunk(Xc.shape[0], UPWARD_CHUNK)
                flag = np.zeros(Xc.shape[0], dtype=np.int32)
                _threads.run(scaled_ll_kernel, T,
                             Xc, LP, B, self.group_kind, self.group_ptr, self._gin_ptr,
                                 self._gin, self._bend, self._rplan, self.child_ptr, self.child_idx,
                                 self._wlin, self._egrp, self._mrow, self._erow, self.leaf_var,
                                 self.leaf_state, self.leaf_col, self._sum_pos, self._gtab,
                                 self._ltab, self._ltab_max, self.node_grp,
                                 maxmode, *self._ws.scaled(T, B),
                                 o, flag)
                redo = np.flatnonzero(flag)
                if redo.size:
                    Xr = Xc[redo]
                    o[redo] = self._log_root(Xr, self._leaf_lp(Xr, maxmode), maxmode)
            else:
                o[:] = self._log_root(Xc, LP, maxmode)
        return out

    def _log_root(self, Xc: np.ndarray, LP: np.ndarray, maxmode: bool) -> np.ndarray:
        Xc = np.ascontiguousarray(Xc)
        LP = np.ascontiguousarray(LP)
        out = np.empty(Xc.shape[0], dtype=np.float64)
        T, B = self._threads_and_chunk(Xc.shape[0], LOG_CHUNK)
        _threads.run(log_likelihood_kernel, T, Xc, LP, B, self.kind, self.child_ptr, self.child_idx,
                              self.log_weights, self.leaf_var, self.leaf_state, self.leaf_col,
                              self._sum_pos, maxmode, self._ws.log_values(T, B), out)
        return out

    def _mpe_pass(self, Xf: np.ndarray, maxmode: bool, weighted: bool, do_counts: bool,
                  method: str, fill: bool = True):
        """Upward + downward selection. Returns (X_out, leaf_of, val, counts).

        ``counts`` is None unless ``do_counts`` (saves zeroing one float per edge);
        ``X_out`` and ``leaf_of`` are None unless ``fill`` (counts only: no copy of the
        data, no write per reached leaf).
        """
        n = Xf.shape[0]
        scaled = method == "scaled"
        if n <= ROWS_PER_CALL:
            LP = self._leaf_lp(Xf, maxmode, scaled)
            return self._mpe_call(Xf, LP, maxmode, weighted, do_counts, fill,
                                  0 if method == "scaled" else 1)
        out = Xf.copy() if fill else None
        leaf_of = np.full((n, max(self.num_vars, 1)), -1, dtype=np.int32) if fill else None
        val = np.empty(n, dtype=np.float64)
        counts = np.zeros(self._weights.size, dtype=np.float64) if do_counts else None
        for s in range(0, n, ROWS_PER_CALL):
            sl = slice(s, min(n, s + ROWS_PER_CALL))
            Xc = Xf[sl]
            LP = self._leaf_lp(Xc, maxmode, scaled)
            o, lo, v, c = self._mpe_call(Xc, LP, maxmode, weighted, do_counts, fill,
                                         0 if method == "scaled" else 1)
            val[sl] = v
            if fill:
                out[sl], leaf_of[sl] = o, lo
            if do_counts:
                counts += c
        return out, leaf_of, val, counts

    def _mpe_call(self, Xc, LP, maxmode, weighted, do_counts, fill, method_code):
        nr = Xc.shape[0]
        T, B = self._threads_and_chunk(nr, SCALED_CHUNK if method_code == 0 else LOG_CHUNK)
        if fill:
            out = Xc.copy()
            leaf_of = np.full((nr, max(self.num_vars, 1)), -1, dtype=np.int32)
        else:
            out, leaf_of = np.zeros((1, 1)), np.zeros((1, 1), dtype=np.int32)
        val = np.empty(nr, dtype=np.float64)
        flag = np.zeros(nr, dtype=np.int32)
        counts = np.zeros((T, max(self._weights.size, 1) if do_counts else 1), dtype=np.float64)
        if method_code == 0:
            ws = self._ws.scaled(T, B)
            V = np.zeros((1, 1, 1))
        else:
            ws = tuple(np.zeros((T,) + (1,) * k, dtype=d) for k, d in
                       [(2, np.float32), (2, np.int64), (2, np.float32), (2, np.float64),
                        (2, np.float32), (2, np.int64), (2, np.int32), (3, np.float32),
                        (2, np.float64), (2, np.int32)])
            V = self._ws.log_values(T, B)
        arg = self._ws.buffer("ARG", (T, max(self.num_sums, 1), B), np.int32)
        reach = self._ws.buffer("REACH", (T, self.num_nodes), np.uint64)
        _threads.run(mpe_kernel, T,
                     Xc, LP, B, method_code, maxmode, weighted, do_counts, fill, self.kind,
                   self.child_ptr, self.child_idx, self.log_weights, self._wlin, self.leaf_var,
                   self.leaf_state, self.leaf_col, self._sum_pos, self._gtab, self._ltab,
                   self._ltab_max, self._sedge, self.group_kind,
                   self.group_ptr, self._gin_ptr, self._gin, self._bend, self._rplan, self._egrp,
                   self._mrow, self._erow, self.node_grp, V, *ws,
                   arg, reach, out, leaf_of, val, flag, counts)
        counts = counts.sum(axis=0)[: self._weights.size] if do_counts else None
        if not fill:
            out = leaf_of = None
        redo = np.flatnonzero(flag)
        if redo.size:
            Xr = np.ascontiguousarray(Xc[redo])
            o2, lo2, v2, c2 = self._mpe_call(Xr, self._leaf_lp(Xr, maxmode), maxmode, weighted,
                                             do_counts, fill, 1)
            val[redo] = v2
            if fill:
                out[redo], leaf_of[redo] = o2, lo2
            if do_counts:
                counts += c2
        return out, leaf_of, val, counts

    def _fill_generic(self, Xf: np.ndarray, out: np.ndarray, leaf_of: np.ndarray,
                      how: str, rng: np.random.Generator | None = None) -> None:
        """Fill missing entries reached at non-indicator leaves (mode or a draw)."""
        if not self._tables:
            return
        col_table = np.empty(self._num_generic, dtype=np.int64)
        col_local = np.empty(self._num_generic, dtype=np.int64)
        for ti, tb in enumerate(self._tables):
            col_table[tb.col0:tb.col0 + tb.size] = ti
            col_local[tb.col0:tb.col0 + tb.size] = np.arange(tb.size)
        lo = leaf_of[:, : self.num_vars]
        miss = np.isnan(Xf) | ((self.var_kinds == VAR_CATEGORICAL)[None, :] & (Xf < 0))
        rows, vars_ = np.nonzero(miss & (lo >= 0))
        if rows.size == 0:
            return
        cols = lo[rows, vars_]
        for ti, tb in enumerate(self._tables):
            sel = col_table[cols] == ti
            if not sel.any():
                continue
            loc = col_local[cols[sel]]
            if how == "mode":
                vals = np.asarray(tb.cls.mode(tb.params), dtype=np.float64)[loc]
            else:
                vals = np.asarray(tb.cls.sample(tb.params, loc, rng), dtype=np.float64)
            out[rows[sel], vars_[sel]] = vals

    def _output_dtype(self, like: Any) -> Any:
        if np.any(self.var_kinds == VAR_REAL):
            return np.float64
        if isinstance(like, CheckedData):
            dt = like.input_dtype
        else:
            dt = np.asarray(like).dtype if like is not None else np.dtype(np.int64)
        return dt if dt.kind in "iu" else np.float64

    # ------------------------------------------------------------------ queries
    def log_likelihood(self, X: Any, method: str = "scaled",
                       dtype: str | None = None) -> np.ndarray:
        """log P(x) per row (float64, shape (n,)); missing values are marginalised.

        ``dtype="float32"`` (the default path, ``method="scaled"``) or ``"float64"``
        (``method="log"``); see "Precision" in the module docstring.
        """
        method = self._check_method(method, dtype)
        Xf = self.check_data(X)
        return self._root_values(Xf, False, method)

    def node_log_values(self, X: Any, nodes: Any, method: str = "scaled",
                        dtype: str | None = None) -> np.ndarray:
        """(n, len(nodes)) log values of the given compiled node indices, one upward pass.

        ``nodes``: compiled node indices (e.g. from :meth:`index_of`, or the root's
        children ``child_idx[child_ptr[root_index]:child_ptr[root_index + 1]]``).
        Missing values are marginalised as in :meth:`log_likelihood`.
        """
        method = self._check_method(method, dtype)
        idx = self._check_nodes(nodes)
        Xf = self.check_data(X)
        n = Xf.shape[0]
        out = np.empty((n, idx.size), dtype=np.float64)
        if idx.size == 0:
            return out
        for s in range(0, n, ROWS_PER_CALL):
            Xc = Xf[s:s + ROWS_PER_CALL]
            LP = self._leaf_lp(Xc, False, scaled=method == "scaled")
            o = np.empty((Xc.shape[0], idx.size), dtype=np.float64)
            if method == "scaled":
                T, B = self._threads_and_chunk(Xc.shape[0], UPWARD_CHUNK)
                flag = np.zeros(Xc.shape[0], dtype=np.int32)
                _threads.run(scaled_nodes_kernel, T,
                             Xc, LP, B, self.group_kind, self.group_ptr, self._gin_ptr, self._gin,
                     self._bend, self._rplan, self.child_ptr, self.child_idx, self._wlin, self._egrp,
                     self._mrow, self._erow, self.leaf_var, self.leaf_state, self.leaf_col, self._sum_pos,
                     self._gtab, self._ltab, self._ltab_max,
                     self.node_grp, idx, *self._ws.scaled(T, B), o, flag)
                redo = np.flatnonzero(flag)
                if redo.size:
                    Xr = Xc[redo]
                    o[redo] = self._log_nodes(Xr, self._leaf_lp(Xr, False), idx)
            else:
                o = self._log_nodes(Xc, LP, idx)
            out[s:s + Xc.shape[0]] = o
        return out

    def _check_nodes(self, nodes: Any) -> np.ndarray:
        """``nodes`` as int64 compiled node indices, or a ValueError naming the problem."""
        idx = np.asarray(nodes)
        if idx.ndim != 1 or (idx.size and idx.dtype.kind not in "iu"):
            raise ValueError(f"nodes: expected a 1-D sequence of node indices, got {nodes!r}")
        idx = idx.astype(np.int64)
        bad = (idx < 0) | (idx >= self.num_nodes)
        if bad.any():
            raise ValueError(f"nodes: index {int(idx[bad][0])} is out of range "
                             f"[0, {self.num_nodes})")
        return idx

    def _log_nodes(self, Xc: np.ndarray, LP: np.ndarray, idx: np.ndarray) -> np.ndarray:
        Xc = np.ascontiguousarray(Xc)
        LP = np.ascontiguousarray(LP)
        out = np.empty((Xc.shape[0], idx.size), dtype=np.float64)
        T, B = self._threads_and_chunk(Xc.shape[0], LOG_CHUNK)
        _threads.run(log_nodes_kernel, T,
                     Xc, LP, B, self.kind, self.child_ptr, self.child_idx, self.log_weights,
             self.leaf_var, self.leaf_state, self.leaf_col, self._sum_pos, idx,
             self._ws.log_values(T, B), out)
        return out

    def log_max_product(self, X: Any, method: str = "scaled",
                        dtype: str | None = None) -> np.ndarray:
        """log value of the max-product network (sums -> weighted maxima) per row."""
        method = self._check_method(method, dtype)
        return self._root_values(self.check_data(X), True, method)

    def mpe(self, X: Any, upward: str = "max", method: str = "scaled",
            dtype: str | None = None):
        """Most probable completion of the missing entries of each row.

        ``upward="max"``: max-product upward pass (the classic MPE approximation;
        exact on selective networks). ``upward="sum"``: sums upward, max downward.
        Downward, each reached sum picks the child with the largest w_c * S_c.
        Returns ``(X_completed, log_value)``: observed entries unchanged;
        ``log_value`` is the max-product network's log value at ``X_completed``.
        Rows whose evidence has probability 0 keep their missing entries and get -inf.
        """
        if upward not in ("max", "sum"):
            raise ValueError(f"upward: expected 'max' or 'sum', got {upward!r}")
        method = self._check_method(method, dtype)
        Xf = self.check_data(X)
        out, leaf_of, val, _ = self._mpe_pass(Xf, upward == "max", True, False, method)
        self._fill_generic(Xf, out, leaf_of, "mode")
        if upward == "sum":
            ok = np.isfinite(val)
            val = np.full(Xf.shape[0], -np.inf)
            if ok.any():
                val[ok] = self._root_values(out[ok], True, method)
        return out.astype(self._output_dtype(X)), val

    def sample(self, n: int, evidence: Any = None, seed: int | None = None) -> np.ndarray:
        """``n`` samples (rows), unconditional or from P(missing | evidence).

        ``evidence``: None, one row (num_vars,) used for all samples, or (n, num_vars).
        Raises ``ValueError`` when a row of evidence has probability zero.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"n: expected a non-negative int, got {n!r}")
        n = int(n)
        if evidence is None:
            E = np.full((n, self.num_vars), np.nan)
            E[:, self.var_kinds == VAR_CATEGORICAL] = -1
            E[:, self.var_kinds == VAR_UNUSED] = 0
        else:
            E = np.asarray(evidence)
            if E.ndim == 1:
                E = np.broadcast_to(E, (n, E.shape[0]))
            if E.ndim == 2 and E.shape[0] != n:
                raise ValueError(f"evidence: expected {n} rows (or one row), got {E.shape[0]}")
        Xf = self.check_data(E, "evidence")
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % (2**63))
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise TypeError(f"seed: expected an int or None, got {seed!r}")
        seed = int(seed) % (2**63)
        out = Xf.copy()
        leaf_of = np.full((n, max(self.num_vars, 1)), -1, dtype=np.int32)
        ll = np.empty(n, dtype=np.float64)
        for s in range(0, n, ROWS_PER_CALL):
            sl = slice(s, min(n, s + ROWS_PER_CALL))
            Xc = np.ascontiguousarray(Xf[sl])
            LP = self._leaf_lp(Xc, False)
            T, B = self._threads_and_chunk(Xc.shape[0], LOG_CHUNK)
            o, lo, lc = Xc.copy(), leaf_of[sl].copy(), np.empty(Xc.shape[0])
            reach = self._ws.buffer("REACH", (T, self.num_nodes), np.uint64)
            # rows are numbered globally so chunking does not change the draws
            _threads.run(sample_kernel, T, Xc, LP, B, self.kind, self.child_ptr, self.child_idx,
                          self.log_weights, self.leaf_var, self.leaf_state, self.leaf_col,
                          self._sum_pos, seed, s,
                          self._ws.log_values(T, B), reach, o, lo, lc)
            out[sl], leaf_of[sl], ll[sl] = o, lo, lc
        bad = np.flatnonzero(~np.isfinite(ll))
        if bad.size:
            raise ValueError(
                f"evidence: row {bad[0]} has probability 0 under the network; cannot sample"
            )
        self._fill_generic(Xf, out, leaf_of, "sample", np.random.default_rng(seed))
        return out.astype(self._output_dtype(evidence if evidence is not None else None))

    def posterior(self, X: Any, var: int) -> np.ndarray:
        """(n, K) P(X_var = k | the other observed entries of each row)."""
        if isinstance(var, bool) or not isinstance(var, (int, np.integer)):
            raise TypeError(f"var: expected an int, got {var!r}")
        if not (0 <= var < self.num_vars) or self.var_kinds[var] != VAR_CATEGORICAL:
            raise ValueError(f"var: expected a categorical variable of the network, got {var}")
        A = np.array(np.asarray(X), dtype=np.float64, copy=True)
        if A.ndim == 2 and A.shape[1] == self.num_vars:
            A[:, var] = -1
        Xf = self.check_data(A)
        n, K = Xf.shape[0], int(self.num_states[var])
        rep = np.repeat(Xf, K, axis=0)
        rep[:, var] = np.tile(np.arange(K), n)
        ll = self._root_values(rep, False, "scaled").reshape(n, K)
        mx = ll.max(axis=1, keepdims=True)
        with np.errstate(invalid="ignore"):
            p = np.exp(ll - mx)
            p /= p.sum(axis=1, keepdims=True)
        return p

    # ------------------------------------------------------------------ derivatives / EM
    def _backward(self, Xf: np.ndarray, sel: np.ndarray | None, want_leaf: bool,
                  method: str = "scaled"):
        """(ll, counts, log derivatives, leaf responsibilities) of the derivative pass;
        ``sel``: the nodes whose log derivatives to return (None: none)."""
        n = Xf.shape[0]
        want_full = sel is not None
        sel = np.asarray(sel if want_full else (), dtype=np.int64)
        counts = np.zeros(self._weights.size, dtype=np.float64)
        ll = np.empty(n, dtype=np.float64)
        full = np.empty((n, sel.size) if want_full else (0, 0), dtype=np.float64)
        resp = np.zeros((n, self._num_generic if want_leaf else 0), dtype=np.float64)
        for s in range(0, n, ROWS_PER_CALL):
            sl = slice(s, min(n, s + ROWS_PER_CALL))
            Xc = np.ascontiguousarray(Xf[sl])
            call = self._flow_call if method == "scaled" else self._log_backward_call
            lc, cnt, fo, ro = call(Xc, want_full, resp.shape[1], sel)
            counts += cnt
            ll[sl] = lc
            if want_full:
                full[sl] = fo
            resp[sl] = ro
        return ll, counts, full, resp

    def _flow_call(self, Xc: np.ndarray, want_full: bool, width: int, sel: np.ndarray):
        """Scaled upward + backward pass; flagged rows are redone on the log path."""
        nr, N = Xc.shape[0], self.num_nodes
        LP = self._leaf_lp(Xc, False, scaled=True)
        T, B = self._threads_and_chunk(nr, FLOW_CHUNK)
        cnt, fo, ro, lc = self._backward_outputs(nr, T, want_full, width, sel.size)
        flag = np.zeros(nr, dtype=np.int32)
        ws = (self._ws.buffer("GD", (T, self._num_rows, B), np.float64),
              self._ws.buffer("GP", (T, N, B) if want_full else (T, 1, 1), np.float64),
              self._ws.buffer("FAC64", (T, self.num_groups, B), np.float64),
              self._ws.buffer("PS", (T, 4, max(self._max_fanin, B)), np.float64),
              self._ws.buffer("Q", (T, self._dense_k, B), np.float64))
        _threads.run(scaled_flow_kernel, T,
                     Xc, LP, B, self.group_kind, self.group_ptr, self._gin_ptr, self._gin, self._bend,
             self._rplan, self.child_ptr, self.child_idx, self._wlin, self._egrp, self._mrow, self._erow,
             self.leaf_var, self.leaf_state, self.leaf_col, self._sum_pos, self._gtab,
             self._ltab, self._ltab_max, self.node_grp, self.kind, self._sedge, want_full,
             sel, *self._ws.scaled(T, B), *ws, fo, cnt, ro, lc, flag)
        counts = cnt.sum(axis=0)[: self._weights.size]
        redo = np.flatnonzero(flag)
        if redo.size:
            l2, c2, f2, r2 = self._log_backward_call(np.ascontiguousarray(Xc[redo]), want_full,
                                                     width, sel)
            lc[redo] = l2
            counts += c2
            if want_full:
                fo[redo] = f2
            ro[redo] = r2
        return lc, counts, fo, ro

    def _backward_outputs(self, nr: int, T: int, want_full: bool, width: int, nsel: int):
        """(per-thread counts, log derivatives, leaf responsibilities, ll) of one call."""
        cnt = np.zeros((T, max(self._weights.size, 1)), dtype=np.float64)
        fo = np.empty((nr, nsel) if want_full else (1, 1), dtype=np.float64)
        return cnt, fo, np.zeros((nr, width), dtype=np.float64), np.empty(nr, dtype=np.float64)

    def _log_backward_call(self, Xc: np.ndarray, want_full: bool, width: int,
                           sel: np.ndarray):
        """Float64 log-space upward + backward pass of one call's rows."""
        nr = Xc.shape[0]
        LP = self._leaf_lp(Xc, False)
        T, B = self._threads_and_chunk(nr, LOG_CHUNK)
        cnt, fo, ro, lc = self._backward_outputs(nr, T, want_full, width, sel.size)
        _threads.run(backward_kernel, T, Xc, LP, B, self.kind, self.child_ptr, self.child_idx,
             self.log_weights, self.leaf_var, self.leaf_state, self.leaf_col,
             self._sum_pos, self._sedge, self._weights.size, want_full, sel,
             self._ws.log_values(T, B), self._ws.log_values(T, B, "D"), fo, cnt, ro, lc)
        return lc, cnt.sum(axis=0)[: self._weights.size], fo, ro

    def log_derivatives(self, X: Any, method: str = "scaled", nodes: Any = None) -> np.ndarray:
        """(n, num_nodes): log(d log S / d S_node) per row, in compiled node order.

        ``exp(out[i, j]) * S_j(x_i)`` summed appropriately gives posterior usage; a
        row with S(x) = 0 gives NaN. ``method``: ``"scaled"`` (the backward pass of
        :mod:`spnkit.kernels.flow`) or ``"log"`` (float64 log space). ``nodes``:
        compiled node indices; only their columns are computed and returned,
        ``(n, len(nodes))`` (e.g. the indicators, for per-variable posteriors: far
        less memory and time than every node's).
        """
        method = self._check_method(method)
        sel = np.arange(self.num_nodes) if nodes is None else self._check_nodes(nodes)
        Xf = self.check_data(X)
        _, _, full, _ = self._backward(Xf, sel, False, method)
        return full

    def expected_counts(self, X: Any, method: str = "scaled") -> tuple[np.ndarray, float]:
        """Soft EM statistics: ``(counts, loglik_sum)``.

        ``counts[k]`` = sum over rows of P(sum edge k is used | x) =
        w_k S_child dS/dS_parent / S (aligned with ``net.weights``); rows with
        probability 0 contribute nothing to the counts (and -inf to loglik_sum).
        """
        counts, ll, _ = self.soft_em_statistics(X, method=method)
        return counts, float(ll.sum())

    def soft_em_statistics(self, X: Any, leaves: bool = False, method: str = "scaled"):
        """One soft E step: ``(counts, log_values, leaf_resp)`` from one backward pass.

        ``counts`` as :meth:`expected_counts`; ``log_values`` per row; ``leaf_resp``
        (``leaves=True``, else None) is (n, layout.num_generic) with P(leaf used | x).
        """
        method = self._check_method(method)
        Xf = self.check_data(X)
        ll, counts, _, resp = self._backward(Xf, None, bool(leaves), method)
        return counts, ll, (resp if leaves else None)

    def mpe_counts(self, X: Any, upward: str = "sum", weighted: bool = True,
                   method: str = "scaled") -> tuple[np.ndarray, float]:
        """Hard EM statistics: ``(counts, log_sum)``.

        For each row, the downward max pass (upward ``"sum"`` or ``"max"``) picks at
        every reached sum node the child with the largest w_c S_c (or S_c when
        ``weighted=False``); ``counts[k]`` is the number of rows whose selection used
        sum edge k (counted per node reached, aligned with ``net.weights``).
        ``log_sum`` is the summed upward root log value: the log-likelihood for
        ``upward="sum"``, the max-product value for ``"max"``.
        """
        if upward not in ("max", "sum"):
            raise ValueError(f"upward: expected 'max' or 'sum', got {upward!r}")
        self._check_method(method)
        Xf = self.check_data(X)
        _, _, val, counts = self._mpe_pass(Xf, upward == "max", bool(weighted), True, method,
                                           fill=False)
        return counts, float(val.sum())

    def hard_em_statistics(self, X: Any, upward: str = "sum", weighted: bool = True,
                           leaves: bool = False):
        """One hard E step: ``(counts, log_values, leaf_reached)`` from one MPE pass.

        ``counts`` and ``log_values`` (per row) are those of :meth:`mpe_counts`
        (same kernel, same tie-breaks); ``leaf_reached`` (``leaves=True``, else
        None) is (n, layout.num_generic) with 1 where the row's selected tree
        reaches that leaf column.
        """
        if upward not in ("max", "sum"):
            raise ValueError(f"upward: expected 'max' or 'sum', got {upward!r}")
        Xf = self.check_data(X)
        _, leaf_of, val, counts = self._mpe_pass(Xf, upward == "max", bool(weighted), True,
                                                 "scaled", fill=bool(leaves))
        resp = None
        if leaves:
            resp = np.zeros((Xf.shape[0], max(self._num_generic, 1)))
            r, v = np.nonzero(leaf_of[:, : self.num_vars] >= 0)
            resp[r, leaf_of[r, v]] = 1.0
        return counts, val, resp

    def leaf_stats(self, X: Any, soft: bool = True, upward: str = "sum",
                   weighted: bool = True) -> tuple[dict[str, dict[str, np.ndarray]], float]:
        """Sufficient statistics of the non-indicator leaves for EM: ``(stats, loglik_sum)``.

        Responsibilities are P(leaf used | x) from the derivative pass (``soft``) or
        0/1 from the hard downward selection. ``stats[kind]`` is the leaf type's
        ``suff_stats(values, resp, params)`` (rows = leaves in the order of
        ``net.leaf_types[kind]["nodes"]``).
        """
        Xf = self.check_data(X)
        if soft:
            ll, _, _, resp = self._backward(Xf, None, True)
            total = float(ll.sum())
        else:
            _, leaf_of, val, _ = self._mpe_pass(Xf, upward == "max", bool(weighted), False,
                                                "scaled")
            resp = np.zeros((Xf.shape[0], self._num_generic))
            r, v = np.nonzero(leaf_of[:, : self.num_vars] >= 0)
            resp[r, leaf_of[r, v]] = 1.0
            total = float(val.sum())
        out = {}
        for tb in self._tables:
            vals = Xf[:, tb.vars]
            out[tb.cls.kind] = tb.cls.suff_stats(vals, resp[:, tb.col0:tb.col0 + tb.size],
                                                 tb.params)
        return out, total

    def fit(self, X: Any, **kw: Any) -> Any:
        """Learn the parameters from data (see :func:`spnkit.learn.fit`).

        ``client=``: a ``distributed.Client`` (the E steps run on its Dask workers,
        see :mod:`spnkit.distributed`) or an E-step source.
        """
        from .learn import fit
        from .learn.estep import is_estep_source

        client = kw.pop("client", None)
        if client is None or is_estep_source(client):
            return fit(self, X, client=client, **kw)
        if kw.get("method") == "gradient":
            raise ValueError("client: distributed training supports method='hard_em' and "
                             "'soft_em', got method='gradient'")
        from .distributed.fit import ClusterStats

        engine = ClusterStats(client, self, X)
        try:
            return fit(self, X, estep=engine, **kw)
        finally:
            engine.close()

    # ------------------------------------------------------------------ files
    def save(self, path: Any, metadata: dict[str, Any] | None = None) -> None:
        """Write the network to ``path`` (see :mod:`spnkit.io` for the format)."""
        from .io import save

        save(self, path, metadata=metadata)
