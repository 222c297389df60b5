"""A plain layered torch implementation of a region-structured SPN (benchmark peer).

Built from any spnkit IR whose sums come in *blocks* (sums sharing one child list)
and whose sum children are products of nodes of other blocks (or nodes of other
blocks directly), the shape of the DGSM / RAT-SPN networks. Einsum style, float32,
log domain with a max shift per block, as the usual torch SPN libraries do:

- a leaf block (sums over the indicators of one variable): one-hot (all ones when
  missing) times the block's weight matrix;
- a product block: gather the factor blocks' log values, add them, ``exp`` after
  a max shift, ``einsum`` with the weight matrices, ``log``;
- blocks of the same depth and the same shape run as one batched op (layers).

Also :func:`to_categorical_leaves`: the same distribution with every
indicator-sum replaced by a ``Categorical`` leaf (the natural way to write it).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import torch

import spnkit as sk


def to_categorical_leaves(root: sk.Node) -> sk.Node:
    """Replace every sum over the indicators of one variable by a ``Categorical``."""
    memo: dict[int, sk.Node] = {}

    def conv(nd):
        got = memo.get(id(nd))
        if got is not None:
            return got
        if isinstance(nd, sk.Sum):
            kids = nd.children
            if all(type(c) is sk.Indicator for c in kids) and len({c.var for c in kids}) == 1:
                k = max(c.num_states or c.state + 1 for c in kids)
                p = np.zeros(k)
                for c, w in zip(kids, nd.weights):
                    p[c.state] += w
                out = sk.Categorical(kids[0].var, p / p.sum(), name=nd.name)
            else:
                out = sk.Sum([conv(c) for c in kids], nd.weights, name=nd.name)
        elif isinstance(nd, sk.Product):
            out = sk.Product([conv(c) for c in nd.children], name=nd.name)
        else:
            out = nd
        memo[id(nd)] = out
        return out

    return conv(root)


class TorchLayeredSPN:
    """Layered einsum-style torch evaluation of ``root`` (see the module docstring)."""

    def __init__(self, root: sk.Node) -> None:
        blocks, order = _blocks(root)
        slot: dict[int, int] = {}
        depth: dict[int, int] = {}
        for key in order:  # children blocks come first
            for s in blocks[key]:
                slot[id(s)] = len(slot)
        self.num_slots = len(slot)
        groups: dict[tuple, list] = defaultdict(list)
        for key in order:
            members = blocks[key]
            kids = members[0].children
            W = np.array([m.weights for m in members], dtype=np.float32)  # (K, P)
            if all(type(c) is sk.Indicator for c in kids):
                d = 0
                groups[(0, "leaf", W.shape)].append(
                    (kids[0].var, [c.state for c in kids], W, members))
            else:
                factors = [c.children if isinstance(c, sk.Product) else [c] for c in kids]
                idx = np.array([[slot[id(f)] for f in fs] for fs in factors], dtype=np.int64)
                d = 1 + max(depth[id(f)] for fs in factors for f in fs)
                groups[(d, "prod", W.shape, idx.shape[1])].append((idx, W, members))
            for m in members:
                depth[id(m)] = d
        self.layers = []
        for gkey in sorted(groups, key=lambda k: k[0]):
            items = groups[gkey]
            outs = torch.tensor(np.array([[slot[id(m)] for m in it[-1]] for it in items]))
            if gkey[1] == "leaf":
                vars_ = torch.tensor([it[0] for it in items])
                states = torch.tensor(np.array([it[1] for it in items]))  # (R, S)
                W = torch.tensor(np.stack([it[2] for it in items]))  # (R, K, S)
                self.layers.append(("leaf", vars_, states, W, outs.reshape(-1)))
            else:
                idx = torch.tensor(np.stack([it[0] for it in items]))  # (R, P, F)
                W = torch.tensor(np.stack([it[1] for it in items]))  # (R, K, P)
                self.layers.append(("prod", idx, W, outs.reshape(-1)))
        self.root_slot = slot[id(root)]

    @torch.no_grad()
    def log_likelihood(self, X: np.ndarray) -> torch.Tensor:
        x = torch.as_tensor(np.asarray(X))
        B = x.shape[0]
        V = torch.empty((B, self.num_slots), dtype=torch.float32)
        for layer in self.layers:
            if layer[0] == "leaf":
                _, vars_, states, W, outs = layer
                xv = x[:, vars_]  # (B, R)
                onehot = ((xv[:, :, None] == states[None]) | (xv[:, :, None] < 0)).float()
                val = torch.einsum("brs,rks->brk", onehot, W).log()
            else:
                _, idx, W, outs = layer
                lp = V[:, idx].sum(dim=-1)  # (B, R, P)
                m = lp.amax(dim=-1, keepdim=True)
                m = torch.where(torch.isfinite(m), m, torch.zeros_like(m))
                val = torch.einsum("brp,rkp->brk", (lp - m).exp(), W).log() + m
            V[:, outs] = val.reshape(B, -1)
        return V[:, self.root_slot].double()


def _blocks(root):
    """Sums grouped by their child list, blocks in topological order."""
    blocks: dict[tuple, list] = {}
    order: list[tuple] = []
    seen: set[int] = set()
    stack = [(root, False)]
    while stack:
        nd, done = stack.pop()
        if done:
            if isinstance(nd, sk.Sum):
                key = tuple(id(c) for c in nd.children)
                if key not in blocks:
                    blocks[key] = []
                    order.append(key)
                blocks[key].append(nd)
            continue
        if id(nd) in seen:
            continue
        seen.add(id(nd))
        stack.append((nd, True))
        stack.extend((c, False) for c in getattr(nd, "children", ()) if id(c) not in seen)
    return blocks, order
