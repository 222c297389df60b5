"""The public, immutable layout of a compiled network (``CompiledSPN.layout``).

Every array is built once at compile time and is read-only; the kernels of
:mod:`spnkit.kernels` and of :mod:`spnkit.learn` take their arguments from here
(never from private attributes of ``CompiledSPN``). Parameters (weights, leaf
tables) are not part of the layout: they live on the network and are replaced,
never written in place (copy-on-write).

Nodes are in compiled order (children before parents, root last), grouped into
scale groups (see :mod:`spnkit.kernels.scaled`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

__all__ = ["Layout"]


@dataclass(frozen=True)
class Layout:
    #: node kind codes: 0 indicator, 1 other leaf, 2 sum, 3 product
    kind: np.ndarray
    #: CSR children: node n's children are child_idx[child_ptr[n]:child_ptr[n + 1]]
    child_ptr: np.ndarray
    child_idx: np.ndarray
    #: variable / state of leaves (-1 elsewhere); states of indicators (-1 unknown)
    leaf_var: np.ndarray
    leaf_state: np.ndarray
    indicator_states: np.ndarray
    #: column of a non-indicator leaf in the leaf tables (-1 elsewhere)
    leaf_col: np.ndarray
    num_generic: int
    #: scale group of every node; group kinds (0 unit, 1 leaf-variable, 2 sum, 3 product,
    #: 4 product of more than kernels.scaled.LONG_PRODUCT factors, alone in its group)
    node_grp: np.ndarray
    group_kind: np.ndarray
    group_ptr: np.ndarray
    #: input groups of every group: group_in[group_in_ptr[g]:group_in_ptr[g + 1]]
    group_in_ptr: np.ndarray
    group_in: np.ndarray
    #: scale group of every edge's child
    edge_group: np.ndarray
    #: sum nodes, their position (-1 for other nodes), their edges
    sum_nodes: np.ndarray
    sum_pos: np.ndarray
    sum_edge_pos: np.ndarray
    sum_edge_ptr: np.ndarray
    #: index of every edge among the sum edges (-1 for product edges)
    sum_edge_of: np.ndarray
    #: dense sum groups (members share one child list) and the largest one
    dense_groups: np.ndarray
    max_dense: int
    #: blocks of consecutive sums sharing a child list: block_end[first member]
    block_end: np.ndarray
    max_block: int
    max_fanin: int
    #: buffer row of every node in the scaled kernels (-1: a product computed on the fly)
    buffer_row: np.ndarray
    edge_row: np.ndarray
    num_rows: int

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v.setflags(write=False)

    @property
    def num_nodes(self) -> int:
        return int(self.kind.shape[0])

    @property
    def num_groups(self) -> int:
        return int(self.group_kind.shape[0])

    @property
    def root(self) -> int:
        return self.num_nodes - 1
