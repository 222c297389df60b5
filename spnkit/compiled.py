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

The object is a thin facade (issue 12 item 2): ``net.layout`` (the immutable
:class:`~spnkit.layout.Layout`, built by :mod:`spnkit.build`), ``net.params`` (the
immutable :class:`~spnkit.params.Parameters`, replaced as a whole by ``set_weights``
/ ``set_leaf_params``), ``net.workspace`` (per-thread work buffers, never pickled or
copied) and the query code of :mod:`spnkit.queries`. Every query reads
``net.params`` once, so an answer never mixes two parameter sets.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import queries as Q
from .arrays import flat_from_arrays
from .build import (
    KIND_LEAF,
    KIND_PRODUCT,
    VAR_CATEGORICAL,
    VAR_REAL,
    VAR_UNUSED,
    build,
    flat_from_order,
    ir_from,
)
from .checked import CheckedData, check_rows
from .errors import ModelFileError
from .layout import Layout
from .modelfile import write_model
from .params import Parameters, checked_weights
from .queries import FLOW_CHUNK, LOG_CHUNK, ROWS_PER_CALL, SCALED_CHUNK, UPWARD_CHUNK  # noqa: F401
from .structure.nodes import Node, topological_order
from .structure.validity import ValidityReport, validate
from .workspace import WorkSizes, Workspace

__all__ = ["CheckedData", "CompiledSPN", "compile"]

_METHODS = ("scaled", "log")
#: value dtype of each path: ``dtype="float32"`` is the scaled path, ``"float64"`` the log path
_DTYPES = {"float32": "scaled", "float64": "log"}


def compile(root: Node, normalize: bool = False) -> CompiledSPN:
    """Validate ``root`` and compile it into a :class:`CompiledSPN`.

    ``normalize=True`` accepts sum weights that do not sum to one and normalises them.
    """
    report = validate(root, normalize=normalize)
    return CompiledSPN.from_order(topological_order(root), report)


def _check_upward(upward: str) -> None:
    if upward not in ("max", "sum"):
        raise ValueError(f"upward: expected 'max' or 'sum', got {upward!r}")


class CompiledSPN:
    """A compiled, queryable SPN (flat arrays + cached numba kernels).

    Build with :func:`spnkit.compile` or :func:`spnkit.load`. Data ``X`` has shape
    ``(n, num_vars)``; missing values are -1 for categorical and NaN for real
    variables; columns of variables the network does not use are ignored.
    """

    layout: Layout
    params: Parameters
    #: free-form JSON-able metadata saved with the model (e.g. class names)
    metadata: dict[str, Any]

    # ------------------------------------------------------------------ building
    def __init__(self, layout: Layout, params: Parameters, names: list[str | None],
                 report: ValidityReport | None = None) -> None:
        """A network from its parts (see :func:`spnkit.compile`, :meth:`from_arrays`)."""
        self.layout = layout
        self.params = params
        self.node_names = names
        self.report = report
        self.metadata = {}
        self.num_vars = layout.num_vars
        self.var_kinds = layout.var_kinds
        self.num_states = layout.num_states
        self.root_index = layout.num_nodes - 1
        self.depth = layout.depth
        #: what CheckedData rows must match to skip the checks
        self._data_sig = (layout.num_vars, layout.var_kinds.tobytes(),
                          layout.num_states.tobytes())
        #: per variable: its number of states if categorical (checked), else -2
        self._state_limit = np.where(layout.var_kinds == VAR_CATEGORICAL, layout.num_states,
                                     -2).astype(np.int64)
        self._ws = self._new_workspace()

    def _new_workspace(self) -> Workspace:
        L = self.layout
        return Workspace(WorkSizes(num_nodes=L.num_nodes, num_vars=L.num_vars,
                                   max_fanin=L.max_fanin, max_block=L.max_block))

    @classmethod
    def from_order(cls, order: list[Node], report: ValidityReport | None = None) -> CompiledSPN:
        """Compile nodes already in topological order (children first, root last)."""
        return cls(*build(flat_from_order(order)), report)

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], info: dict[str, Any],
                    leaf_types: dict[str, type] | None = None,
                    source: Any = "arrays") -> CompiledSPN:
        """Rebuild a network from :meth:`to_arrays` output, checked as a model file
        (:mod:`spnkit.arrays`; a :class:`~spnkit.errors.ModelFileError` naming
        ``source`` for anything inconsistent or invalid). No IR nodes are built."""
        flat, report = flat_from_arrays(arrays, info, leaf_types, source)
        try:
            net = cls(*build(flat), report)
            net.metadata = dict(info.get("metadata") or {})
        except Exception as exc:  # noqa: BLE001 - a leaf type's unpack on odd params, ...
            raise ModelFileError(f"{source}: corrupt model file ({type(exc).__name__}: "
                                 f"{exc})") from None
        return net

    # ------------------------------------------------------------------ pickling, copies
    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        del state["_ws"]  # work buffers are never pickled
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._ws = self._new_workspace()

    def copy(self) -> CompiledSPN:
        """An independent copy (weights and leaf parameters can then change separately):
        the layout and the (immutable) parameters are shared, the workspace is new."""
        new = CompiledSPN.__new__(CompiledSPN)
        new.__dict__.update(self.__dict__)
        new.metadata = dict(self.metadata)
        new._ws = self._new_workspace()
        return new

    # ------------------------------------------------------------------ properties
    # (layout and parameter arrays under their historic names)
    kind = property(lambda self: self.layout.kind)
    child_ptr = property(lambda self: self.layout.child_ptr)
    child_idx = property(lambda self: self.layout.child_idx)
    leaf_var = property(lambda self: self.layout.leaf_var)
    leaf_state = property(lambda self: self.layout.leaf_state)
    leaf_col = property(lambda self: self.layout.leaf_col)
    node_grp = property(lambda self: self.layout.node_grp)
    group_kind = property(lambda self: self.layout.group_kind)
    group_ptr = property(lambda self: self.layout.group_ptr)
    sum_nodes = property(lambda self: self.layout.sum_nodes)
    sum_edge_pos = property(lambda self: self.layout.sum_edge_pos)
    sum_edge_ptr = property(lambda self: self.layout.sum_edge_ptr)

    @property
    def weights(self) -> np.ndarray:
        """Linear sum weights, one per sum edge (read-only; see ``set_weights``)."""
        return self.params.weights

    @property
    def log_weights(self) -> np.ndarray:
        """Log weight per edge, aligned with ``child_idx`` (0 for product edges; read-only)."""
        return self.params.log_weights

    @property
    def workspace(self) -> Workspace:
        """The queries' work buffers (per thread, reused between calls; see
        :mod:`spnkit.workspace`)."""
        return self._ws

    @property
    def num_nodes(self) -> int:
        return self.layout.num_nodes

    @property
    def num_edges(self) -> int:
        return int(self.layout.child_idx.shape[0])

    @property
    def num_sums(self) -> int:
        return int(self.layout.sum_nodes.size)

    @property
    def num_products(self) -> int:
        return int((self.layout.kind == KIND_PRODUCT).sum())

    @property
    def num_leaves(self) -> int:
        return int((self.layout.kind <= KIND_LEAF).sum())

    @property
    def num_groups(self) -> int:
        return self.layout.num_groups

    @property
    def num_params(self) -> int:
        """Number of sum weights plus leaf parameters (indicators have none)."""
        p = self.params
        return int(p.weights.size) + p.num_leaf_params

    @property
    def leaf_types(self) -> dict[str, dict[str, Any]]:
        """Per non-indicator leaf type: node indices, variables and packed parameters
        (read-only; see ``set_leaf_params``)."""
        return {tb.cls.kind: {"nodes": tb.nodes, "vars": tb.vars, "params": tb.params,
                              "cls": tb.cls} for tb in self.params.tables}

    def __repr__(self) -> str:
        return (f"CompiledSPN(num_vars={self.num_vars}, num_nodes={self.num_nodes}, "
                f"num_edges={self.num_edges}, num_params={self.num_params}, depth={self.depth})")

    # ------------------------------------------------------------------ parameters
    def set_weights(self, w: np.ndarray, normalize: bool = True) -> None:
        """Replace all sum weights (one per sum edge); renormalised per sum node.

        ``normalize=False`` sets them exactly as given (e.g. to copy the parameters
        of another network bit for bit); they must then already sum to one. The new
        weights take effect as one new :class:`~spnkit.params.Parameters`: a query
        running meanwhile answers with the old or the new weights, never a mix.
        """
        p = self.params
        w = checked_weights(self.layout, w, normalize)
        self.params = p.with_weights(self.layout, w)

    def set_leaf_params(self, kind: str, params: dict[str, np.ndarray]) -> None:
        """Replace the packed parameters of all leaves of type ``kind`` (validated;
        copied, so later changes to ``params`` do not reach the network)."""
        p = self.params
        for i, tb in enumerate(p.tables):
            if tb.cls.kind == kind:
                new = {k: np.array(v, order="C", copy=True) for k, v in params.items()}
                missing = set(tb.params) - set(new)
                if missing:
                    raise ValueError(f"set_leaf_params({kind!r}): missing arrays {sorted(missing)}")
                for j in range(tb.size):
                    tb.cls.unpack(new, j, int(tb.vars[j]), tb.names[j]).check_params()
                self.params = p.with_table(self.layout, i, tb.with_params(new))
                return
        raise ValueError(
            f"set_leaf_params: network has no leaves of type {kind!r} "
            f"(has {[tb.cls.kind for tb in p.tables]})"
        )

    # ------------------------------------------------------------------ conversions
    def to_ir(self) -> Node:
        """Rebuild the structure IR with the current weights and leaf parameters."""
        return ir_from(self.layout, self.params, self.node_names)

    def to_arrays(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The network as numeric arrays and a JSON-able description (no pickle).

        ``arrays``: ``kind``, ``child_ptr``, ``child_idx``, ``sum_weights``,
        ``leaf_var``, ``leaf_state``, ``indicator_states`` and per leaf type
        ``leaf.<kind>.nodes`` and ``leaf.<kind>.<param>``; ``info``: ``num_nodes``,
        ``num_edges``, ``num_vars``, ``node_names``, ``leaf_types``. The inverse is
        :meth:`from_arrays` (what :func:`spnkit.save` / :func:`spnkit.load` store).
        """
        L, p = self.layout, self.params
        arrays: dict[str, np.ndarray] = {
            "kind": L.kind, "child_ptr": L.child_ptr, "child_idx": L.child_idx,
            "sum_weights": p.weights, "leaf_var": L.leaf_var, "leaf_state": L.leaf_state,
            "indicator_states": L.indicator_states,
        }
        leaf_types = []
        for tb in p.tables:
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
        return check_rows(self.layout, self._state_limit, self._data_sig, X, what)

    def _rows(self, X: Any, what: str = "X") -> np.ndarray:
        """:meth:`check_data` for a query, which never writes into its input: float64
        rows are checked in place, not copied."""
        return check_rows(self.layout, self._state_limit, self._data_sig, X, what, copy=False)

    def leaf_log_values(self, X: np.ndarray, maxmode: bool = False) -> np.ndarray:
        """(n, layout.num_generic) log values of the non-indicator leaves for checked
        data ``X`` (from :meth:`check_data`); column = ``layout.leaf_col[node]``.
        ``maxmode``: a missing value gives the leaf's maximum (max-product) instead of 0.
        """
        return Q.leaf_lp(self.layout, self.params, np.ascontiguousarray(X, dtype=np.float64),
                         maxmode)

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
        Xf = self._rows(X)
        return Q.root_values(self.layout, self.params, self._ws, Xf, False, method)

    def node_log_values(self, X: Any, nodes: Any, method: str = "scaled",
                        dtype: str | None = None) -> np.ndarray:
        """(n, len(nodes)) log values of the given compiled node indices, one upward pass.

        ``nodes``: compiled node indices (e.g. from :meth:`index_of`, or the root's
        children ``child_idx[child_ptr[root_index]:child_ptr[root_index + 1]]``).
        Missing values are marginalised as in :meth:`log_likelihood`.
        """
        method = self._check_method(method, dtype)
        idx = self._check_nodes(nodes)
        Xf = self._rows(X)
        return Q.node_values(self.layout, self.params, self._ws, Xf, idx, method)

    def log_max_product(self, X: Any, method: str = "scaled",
                        dtype: str | None = None) -> np.ndarray:
        """log value of the max-product network (sums -> weighted maxima) per row."""
        method = self._check_method(method, dtype)
        Xf = self._rows(X)
        return Q.root_values(self.layout, self.params, self._ws, Xf, True, method)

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
        _check_upward(upward)
        method = self._check_method(method, dtype)
        Xf = self._rows(X)
        L, p, ws = self.layout, self.params, self._ws
        out, leaf_of, val, _ = Q.mpe_pass(L, p, ws, Xf, upward == "max", True, False, method)
        Q.fill_generic(L, p, Xf, out, leaf_of, "mode")
        if upward == "sum":
            ok = np.isfinite(val)
            val = np.full(Xf.shape[0], -np.inf)
            if ok.any():
                val[ok] = Q.root_values(L, p, ws, out[ok], True, method)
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
        L, p = self.layout, self.params
        out, leaf_of, ll = Q.sample_rows(L, p, self._ws, Xf, seed)
        bad = np.flatnonzero(~np.isfinite(ll))
        if bad.size:
            raise ValueError(
                f"evidence: row {bad[0]} has probability 0 under the network; cannot sample"
            )
        Q.fill_generic(L, p, Xf, out, leaf_of, "sample", np.random.default_rng(seed))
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
        Xf = self._rows(A)
        n, K = Xf.shape[0], int(self.num_states[var])
        rep = np.repeat(Xf, K, axis=0)
        rep[:, var] = np.tile(np.arange(K), n)
        ll = Q.root_values(self.layout, self.params, self._ws, rep, False,
                           "scaled").reshape(n, K)
        mx = ll.max(axis=1, keepdims=True)
        with np.errstate(invalid="ignore"):
            p = np.exp(ll - mx)
            p /= p.sum(axis=1, keepdims=True)
        return p

    # ------------------------------------------------------------------ derivatives / EM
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
        Xf = self._rows(X)
        _, _, full, _ = Q.backward(self.layout, self.params, self._ws, Xf, sel, False, method)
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
        Xf = self._rows(X)
        ll, counts, _, resp = Q.backward(self.layout, self.params, self._ws, Xf, None,
                                         bool(leaves), method)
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
        _check_upward(upward)
        self._check_method(method)
        Xf = self._rows(X)
        _, _, val, counts = Q.mpe_pass(self.layout, self.params, self._ws, Xf, upward == "max",
                                       bool(weighted), True, method, fill=False)
        return counts, float(val.sum())

    def hard_em_statistics(self, X: Any, upward: str = "sum", weighted: bool = True,
                           leaves: bool = False):
        """One hard E step: ``(counts, log_values, leaf_reached)`` from one MPE pass.

        ``counts`` and ``log_values`` (per row) are those of :meth:`mpe_counts`
        (same kernel, same tie-breaks); ``leaf_reached`` (``leaves=True``, else
        None) is (n, layout.num_generic) with 1 where the row's selected tree
        reaches that leaf column.
        """
        _check_upward(upward)
        Xf = self._rows(X)
        _, leaf_of, val, counts = Q.mpe_pass(self.layout, self.params, self._ws, Xf,
                                             upward == "max", bool(weighted), True, "scaled",
                                             fill=bool(leaves))
        resp = Q.reached_leaves(self.layout, leaf_of) if leaves else None
        return counts, val, resp

    def leaf_stats(self, X: Any, soft: bool = True, upward: str = "sum",
                   weighted: bool = True) -> tuple[dict[str, dict[str, np.ndarray]], float]:
        """Sufficient statistics of the non-indicator leaves for EM: ``(stats, loglik_sum)``.

        Responsibilities are P(leaf used | x) from the derivative pass (``soft``) or
        0/1 from the hard downward selection. ``stats[kind]`` is the leaf type's
        ``suff_stats(values, resp, params)`` (rows = leaves in the order of
        ``net.leaf_types[kind]["nodes"]``).
        """
        Xf = self._rows(X)
        L, p = self.layout, self.params
        if soft:
            ll, _, _, resp = Q.backward(L, p, self._ws, Xf, None, True)
            total = float(ll.sum())
        else:
            _, leaf_of, val, _ = Q.mpe_pass(L, p, self._ws, Xf, upward == "max",
                                            bool(weighted), False, "scaled")
            resp = Q.reached_leaves(L, leaf_of)
            total = float(val.sum())
        out = {}
        for tb in p.tables:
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
        """Write the network to ``path`` (atomic; the format: :mod:`spnkit.modelfile`).

        ``metadata`` (JSON-serialisable) is merged over ``net.metadata`` and stored.
        """
        meta = dict(self.metadata)
        if metadata:
            meta.update(metadata)
        arrays, info = self.to_arrays()
        write_model(path, arrays, info, self.num_params, meta)
