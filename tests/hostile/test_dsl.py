"""Hostile structure configs: sizes that would exhaust memory are refused before building."""

import numpy as np
import pytest

import spnkit.dsl as dsl
from spnkit import ConfigError
from spnkit.generators import InputGroup, generate_dense
from spnkit.generators.dense import DENSE_OPTIONS, dense_size
from spnkit.generators.naive_bayes import generate_naive_bayes, naive_bayes_size
from spnkit.structure.nodes import Indicator

from ._cap import run_capped


def _cfg(count=8, **gen):
    return {"variables": {"x": {"count": count, "leaf": "indicator", "states": 2}},
            "blocks": [{"name": "b", "over": "x", "generator": {"kind": "dense", **gen}}]}


@pytest.mark.parametrize(("count", "gen", "number", "limit"), [
    (8, {"mixtures": 10**9}, "7,000,000,014,000,000,017 nodes", "max_nodes = 5,000,000"),
    (8, {"top_sums": 10**9}, "1,000,000,184 nodes", "max_nodes = 5,000,000"),
    (10**9, {}, "1,000,000,000 variables", "max_variables = 1,048,576"),
])
def test_oversized_config_refused_under_memory_cap(count, gen, number, limit):
    code = f"""
    import spnkit, spnkit.dsl as d
    try:
        d.build({_cfg(count, **gen)!r})
    except spnkit.ConfigError as e:
        print("REFUSED", e)
    """
    proc = run_capped(code, cap_mb=1200)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = proc.stdout
    assert out.startswith("REFUSED"), out
    assert number in out and limit in out
    assert "limits = {" in out  # says how to raise it


def _dense_counts(n, sizes, opts):
    full = {k: o.default for k, o in DENSE_OPTIONS.items()}
    full.update(opts)
    ins = [InputGroup([Indicator(v, s, sizes[v]) for s in range(sizes[v])], var=v)
           for v in range(n)]
    return full, generate_dense(ins, full, np.random.default_rng(0))


def _inner_counts(outputs):
    seen, stack = {}, list(outputs)
    while stack:
        x = stack.pop()
        if id(x) not in seen:
            seen[id(x)] = x
            stack.extend(getattr(x, "children", ()))
    inner = [x for x in seen.values() if x.kind in ("sum", "product")]
    return {"nodes": len(inner), "edges": sum(len(x.children) for x in inner),
            "weights": sum(len(x.children) for x in inner if x.kind == "sum")}


@pytest.mark.parametrize(("n", "opts"), [
    (8, {}), (9, {"decompositions": 3, "subsets": 3}), (5, {"input_dist": "raw", "top_sums": 3}),
    (1, {}), (2, {"decompositions": 4}),
    (12, {"decompositions": 2, "mixtures": 3, "input_mixtures": 2}),
])
def test_dense_estimate_equals_built_counts(n, opts):
    sizes = [2 + (v % 3) for v in range(n)] if opts.get("input_dist") != "raw" else [3] * n
    full, outs = _dense_counts(n, sizes, opts)
    assert dense_size(sizes, full) == _inner_counts(outs)


def test_naive_bayes_estimate_equals_built_counts():
    ins = [InputGroup([Indicator(v, s, 3) for s in range(3)], var=v) for v in range(4)]
    ins.append(InputGroup([Indicator(4, 0, 1)], var=4))
    opts = {"components": 3, "top_sums": 2, "weights": "random"}
    outs = generate_naive_bayes(ins, opts, np.random.default_rng(0))
    assert naive_bayes_size([len(g) for g in ins], opts) == _inner_counts(outs)


def test_limit_raised_by_config_key_and_keyword():
    cfg = _cfg(8, mixtures=4)  # 169 inner nodes + 16 leaves
    with pytest.raises(ConfigError, match=r"185 nodes, over the limit max_nodes = 100\b"):
        dsl.build({**cfg, "limits": {"max_nodes": 100}})
    assert dsl.build({**cfg, "limits": {"max_nodes": 185}}).counts()["nodes"] == 185
    with pytest.raises(ConfigError, match="max_nodes = 100"):
        dsl.build(cfg, limits={"max_nodes": 100})
    with pytest.raises(ConfigError, match=r"limits\.max_nodez: unknown limit"):
        dsl.build({**cfg, "limits": {"max_nodez": 1}})


def test_huge_decompositions_terminate():
    # 8 inputs have 35 balanced 2-way partitions: asking for 10**9 must not draw 5e10 times
    net = dsl.build(_cfg(4, decompositions=10**9, mixtures=1))
    assert net.counts()["nodes"] > 0
