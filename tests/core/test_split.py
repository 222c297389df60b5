"""The split ``CompiledSPN`` (issue 12 item 2): immutable parameters swapped as a whole,
copies sharing them, pickles without work buffers, model files checked on the arrays."""

import ast
import io
import json
import pickle
import re
import threading
import time
import tracemalloc
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import spnkit as sk
from spnkit import Indicator, InvalidStructureError, ModelFileError, Product, Sum
from spnkit.testing import random_evidence, random_spn

from .conftest import QUERIES as BASE_QUERIES

QUERIES = {
    **BASE_QUERIES,
    "sample": lambda net, X: net.sample(len(X), evidence=X, seed=3),
    "expected_counts log": lambda net, X: net.expected_counts(X, method="log")[0],
    "leaf_stats": lambda net, X: net.leaf_stats(X)[1],
}


@pytest.fixture(scope="module")
def net_and_data():
    rng = np.random.default_rng(12)
    root = random_spn(rng, num_vars=8, depth=4, max_children=3)
    return sk.compile(root), random_evidence(root, rng, 300, p_missing=0.3)


def _other_weights(net, seed):
    w = np.random.default_rng(seed).uniform(0.05, 1.0, net.weights.size)
    totals = np.add.reduceat(w, net.sum_edge_ptr[:-1])
    return w / np.repeat(totals, np.diff(net.sum_edge_ptr))


# ---------------------------------------------------------------------- parameters
@pytest.mark.parametrize("name", ["log_likelihood", "log_likelihood log", "mpe sum",
                                  "expected_counts", "mpe_counts", "node_log_values"])
def test_set_weights_while_querying_gives_old_or_new_never_a_mix(net_and_data, name):
    """One thread swaps the weights between A and B while others query: every answer is
    exactly the serial answer for A or for B."""
    base, X = net_and_data
    net = base.copy()
    q = QUERIES[name]
    A = net.weights.copy()
    B = _other_weights(net, 1)
    starts = (0, 7, 14)  # readers query different row ranges (different buffer shapes)
    want = {}
    for tag, w in (("A", A), ("B", B)):
        net.set_weights(w, normalize=False)
        want[tag] = [q(net, X[s:]) for s in starts]
    assert not np.array_equal(want["A"][0], want["B"][0])
    stop = threading.Event()
    swaps = [0]

    def writer():
        while not stop.is_set():
            net.set_weights(B if swaps[0] % 2 == 0 else A, normalize=False)
            swaps[0] += 1
            time.sleep(0)

    def reader(i):
        return [(i, q(net, X[starts[i]:])) for _ in range(12)]

    wt = threading.Thread(target=writer)
    wt.start()
    try:
        with ThreadPoolExecutor(3) as ex:
            answers = [r for f in [ex.submit(reader, k % 3) for k in range(6)]
                       for r in f.result()]
    finally:
        stop.set()
        wt.join()
    assert swaps[0] > 10
    for k, (i, got) in enumerate(answers):
        assert (np.array_equal(got, want["A"][i]) or np.array_equal(got, want["B"][i])), \
            f"{name}: answer {k} is neither the A nor the B answer"


def test_copy_shares_parameters_until_one_changes(net_and_data):
    net, X = net_and_data
    before = net.log_likelihood(X)
    copy = net.copy()
    assert copy.params is net.params and copy.layout is net.layout
    assert copy.workspace is not net.workspace
    copy.set_weights(_other_weights(net, 2))
    assert copy.params is not net.params
    np.testing.assert_array_equal(net.log_likelihood(X), before)
    assert not np.array_equal(copy.log_likelihood(X), before)
    # leaf parameters too
    kind, t = next(iter(net.leaf_types.items()))
    old = {k: np.array(v) for k, v in t["params"].items()}
    new = dict(old)
    if kind == "gaussian":
        new["mean"] = old["mean"] + 1.0
    elif kind == "bernoulli":
        new["p"] = 1.0 - old["p"]
    else:
        new["probs"] = np.where(old["probs"] > 0, 1.0, 0.0)
        new["probs"] /= new["probs"].sum(axis=1, keepdims=True)
    copy2 = net.copy()
    copy2.set_leaf_params(kind, new)
    for k, v in old.items():
        np.testing.assert_array_equal(net.leaf_types[kind]["params"][k], v)
    np.testing.assert_array_equal(net.log_likelihood(X), before)
    assert not np.array_equal(copy2.log_likelihood(X), before)


def test_parameters_are_read_only(net_and_data):
    net, _ = net_and_data
    for a in (net.weights, net.log_weights, net.params.wlin, net.layout.kind):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 0.5
    with pytest.raises(AttributeError, match="immutable"):
        net.params.weights = net.weights
    t = next(iter(net.leaf_types.values()))
    with pytest.raises(TypeError):
        t["params"]["x"] = np.zeros(1)
    arr = next(iter(t["params"].values()))
    with pytest.raises(ValueError, match="read-only"):
        arr[0] = 0
    # set_leaf_params copies its input: changing it later does not reach the network
    kind = next(iter(net.leaf_types))
    mine = {k: np.array(v) for k, v in t["params"].items()}
    c = net.copy()
    c.set_leaf_params(kind, mine)
    for v in mine.values():
        v[...] = 0
    assert not all(np.all(v == 0) for v in c.leaf_types[kind]["params"].values())


# ---------------------------------------------------------------------- pickling
def test_pickle_answers_identically_without_work_buffers(net_and_data):
    net, X = net_and_data
    net = net.copy()
    before = len(pickle.dumps(net))
    big = np.repeat(X, 40, axis=0)  # 12,000 rows: large work buffers
    for q in QUERIES.values():
        q(net, big[:2000])
    net.log_likelihood(big)
    assert abs(len(pickle.dumps(net)) - before) <= 8
    back = pickle.loads(pickle.dumps(net))
    assert back.workspace is not net.workspace
    # read-only as before (the kernels are compiled for read-only arrays)
    assert not back.layout.kind.flags.writeable and not back.params.wlin.flags.writeable
    assert not next(iter(back.leaf_types.values()))["nodes"].flags.writeable
    for name, q in QUERIES.items():
        np.testing.assert_array_equal(q(back, X), q(net, X), err_msg=name)
    # the unpickled network from many threads
    serial = [back.log_likelihood(X[i:]) for i in range(8)]
    with ThreadPoolExecutor(4) as ex:
        got = list(ex.map(lambda i: back.log_likelihood(X[i % 8:]), range(32)))
    for i, g in enumerate(got):
        np.testing.assert_array_equal(g, serial[i % 8])


# ---------------------------------------------------------------------- model files
def test_load_equals_original_on_every_query(tmp_path, net_and_data):
    net, X = net_and_data
    net = net.copy()
    net.set_weights(_other_weights(net, 4))
    p = tmp_path / "m.spn"
    net.save(p)
    back = sk.load(p)
    np.testing.assert_array_equal(back.child_idx, net.child_idx)
    assert back.report == net.report
    for name, q in QUERIES.items():
        np.testing.assert_allclose(q(back, X), q(net, X), rtol=1e-13, atol=1e-13,
                                   err_msg=name)


def test_load_builds_no_ir_nodes(tmp_path, net_and_data, monkeypatch):
    net, X = net_and_data
    p = tmp_path / "m.spn"
    net.save(p)

    def refuse(*a, **k):
        raise AssertionError("an IR node was built")

    for cls in (Sum, Product, Indicator):
        monkeypatch.setattr(cls, "__init__", refuse)
    monkeypatch.setattr(sk.CompiledSPN, "to_ir", refuse)
    back = sk.load(p)
    np.testing.assert_array_equal(back.log_likelihood(X), net.log_likelihood(X))


def test_compiled_does_not_import_io():
    src = Path(sk.__file__).parent
    for f in ("compiled.py", "build.py", "arrays.py", "params.py", "queries.py", "checked.py",
              "modelfile.py", "structure/flat_validity.py"):
        tree = ast.parse((src / f).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                mods = [node.module or ""] + [a.name for a in node.names]
                assert "io" not in mods and not (node.module or "").endswith(".io"), f
            elif isinstance(node, ast.Import):
                assert all(not a.name.endswith("spnkit.io") for a in node.names), f


def _named_net():
    """root = [mix = [p, q], q]; p = q = a(x0) * b(x1): every node named."""
    i = [[Indicator(v, s, 2, name=f"i{v}{s}") for s in range(2)] for v in range(2)]
    a = Sum(i[0], [0.3, 0.7], name="a")
    b = Sum(i[1], [0.6, 0.4], name="b")
    p = Product([a, b], name="p")
    q = Product([a, b], name="q")
    mix = Sum([p, q], [0.5, 0.5], name="mix")
    return Sum([mix, q], [0.5, 0.5], name="root")


def _rewired(tmp_path, node, child, new_child):
    """A model file of ``_named_net`` whose ``node``'s child number ``child`` is
    ``new_child`` (by name)."""
    net = sk.compile(_named_net())
    path = tmp_path / "m.spn"
    net.save(path)
    with zipfile.ZipFile(path) as zf:
        doc = json.loads(zf.read("model.json"))
        with np.load(io.BytesIO(zf.read("arrays.npz"))) as z:
            arrays = {k: z[k].copy() for k in z.files}
    arrays["child_idx"][net.child_ptr[net.index_of(node)] + child] = net.index_of(new_child)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    bad = tmp_path / "bad.spn"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("model.json", json.dumps(doc))
        zf.writestr("arrays.npz", buf.getvalue())
    return bad, net


def _ir_message(build):
    with pytest.raises(InvalidStructureError) as err:
        sk.validate(build())
    return str(err.value)


def test_file_with_incomplete_sum_is_refused_naming_the_node(tmp_path):
    bad, net = _rewired(tmp_path, "mix", 1, "a")
    with pytest.raises(ModelFileError, match=r"bad\.spn: model file holds an invalid network: "
                       rf"sum 'mix' \(node {net.index_of('mix')}\): children have different "
                       r"scopes \(not complete/smooth\)") as err:
        sk.load(bad)

    def ir():  # the same network as IR: validate says the same, the node labels aside
        r = _named_net()
        mix, q = r.children
        p, _ = mix.children
        a = p.children[0]
        return Sum([Sum([p, a], [0.5, 0.5], name="mix"), q], [0.5, 0.5], name="root")

    got = re.sub(r" \(node \d+\)", "", str(err.value).split("invalid network: ")[1])
    assert got == _ir_message(ir)


def test_file_with_overlapping_product_is_refused_naming_the_node(tmp_path):
    bad, net = _rewired(tmp_path, "p", 1, "a")
    with pytest.raises(ModelFileError, match=rf"product 'p' \(node {net.index_of('p')}\): "
                       r"children scopes overlap \(not decomposable\): child 0 \(sum 'a' "
                       rf"\(node {net.index_of('a')}\)\) and child 1 .* share variables "
                       r"\{0\}") as err:
        sk.load(bad)

    def ir():
        q = _named_net().children[1]
        a = q.children[0]
        p = Product([a, a], name="p")
        return Sum([Sum([p, q], [0.5, 0.5], name="mix"), q], [0.5, 0.5], name="root")

    got = re.sub(r" \(node \d+\)", "", str(err.value).split("invalid network: ")[1])
    assert got == _ir_message(ir)


@pytest.mark.parametrize(("edit", "match"), [
    (lambda a, net: a["sum_weights"].__setitem__(0, 0.9),  # sum 'a': 0.3 0.7 -> 0.9 0.7
     r"sum 'a' \(node {a}\): weights sum to 1\.6, expected 1"),
    (lambda a, net: a["leaf_state"].__setitem__(net.index_of("i01"), 5),
     r"indicator 'i01' \(node {i01}\) \(var 0\): state must be in \[0, 2\), got 5"),
    (lambda a, net: a["indicator_states"].__setitem__(net.index_of("i01"), 3),
     (r"variable 0 has inconsistent numbers of states: 2 \(indicator 'i00' \(node {i00}\) "
      r"\(var 0\)\) and 3 \(indicator 'i01' \(node {i01}\) \(var 0\)\)")),
])
def test_other_invalid_files_name_the_node(tmp_path, edit, match):
    bad, net = _rewired(tmp_path, "mix", 1, "q")  # (the structure unchanged)
    with zipfile.ZipFile(bad) as zf:
        doc = json.loads(zf.read("model.json"))
        with np.load(io.BytesIO(zf.read("arrays.npz"))) as z:
            arrays = {k: z[k].copy() for k in z.files}
    edit(arrays, net)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("model.json", json.dumps(doc))
        zf.writestr("arrays.npz", buf.getvalue())
    match = match.format(a=net.index_of("a"), i00=net.index_of("i00"), i01=net.index_of("i01"))
    with pytest.raises(ModelFileError, match="invalid network: " + match):
        sk.load(bad)


def test_report_of_loaded_network_equals_validate():
    for seed in range(12):
        rng = np.random.default_rng(seed)
        root = random_spn(rng, num_vars=5, depth=3, selective=seed % 3 == 0)
        net = sk.compile(root)
        back = sk.CompiledSPN.from_arrays(*net.to_arrays())
        assert back.report == sk.validate(root)


def _wide_arrays(V):
    """Arrays of root = 0.5 prod_v [x_v = 0] + 0.5 prod_v s_v, s_v = sum of x_v's two
    indicators: 3V + 3 nodes over V variables."""
    ind = 2 * V
    kind = np.concatenate([np.zeros(ind), np.full(V, 2), [3, 3, 2]]).astype(np.int8)
    deg = np.concatenate([np.zeros(ind), np.full(V, 2), [V, V, 2]]).astype(np.int64)
    ptr = np.concatenate([[0], np.cumsum(deg)])
    sums = np.arange(ind, ind + V)
    child = np.concatenate([np.arange(ind), np.arange(0, ind, 2), sums,
                            [3 * V, 3 * V + 1]])
    var = np.concatenate([np.repeat(np.arange(V), 2), np.full(V + 3, -1)])
    state = np.concatenate([np.tile([0, 1], V), np.full(V + 3, -1)])
    arrays = {"kind": kind, "child_ptr": ptr, "child_idx": child,
              "sum_weights": np.concatenate([np.tile([0.25, 0.75], V), [0.5, 0.5]]),
              "leaf_var": var, "leaf_state": state,
              "indicator_states": np.where(kind == 0, 2, -1)}
    info = {"num_nodes": 3 * V + 3, "num_edges": int(ptr[-1]), "num_vars": V,
            "node_names": [None] * (3 * V + 3), "leaf_types": []}
    return arrays, info


def test_hundred_thousand_variables_validate_in_bounded_memory():
    from spnkit.arrays import flat_from_arrays

    V = 100_000
    arrays, info = _wide_arrays(V)
    tracemalloc.start()
    try:
        _, report = flat_from_arrays(arrays, info)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert report.num_vars == V and report.num_sums == V + 1
    # nodes x variables bits alone would be 3.75 GB
    assert peak < 150e6, peak
    # and it is the network it claims to be (a small one, against the IR)
    small, sinfo = _wide_arrays(3)
    net = sk.CompiledSPN.from_arrays(small, sinfo)
    x = np.array([[0, 0, 0], [1, 0, -1], [-1, -1, -1]])
    want = np.log([0.5 + 0.5 * 0.25**3, 0.5 * 0.75 * 0.25, 1.0])
    np.testing.assert_allclose(net.log_likelihood(x, method="log"), want, rtol=1e-12, atol=1e-15)


def test_arrays_in_any_topological_order_are_laid_out_like_compile():
    """Arrays not in compiled order (plain topological order, leaf tables by first use)
    are permuted by the builder into the layout ``compile`` gives."""
    from spnkit.build import flat_from_order
    from spnkit.structure.nodes import topological_order

    for seed in range(6):
        rng = np.random.default_rng(seed)
        root = random_spn(rng, num_vars=5, depth=3)
        flat = flat_from_order(topological_order(root))
        arrays = {"kind": flat.kind, "child_ptr": flat.child_ptr, "child_idx": flat.child_idx,
                  "sum_weights": flat.sum_weights, "leaf_var": flat.leaf_var,
                  "leaf_state": flat.leaf_state, "indicator_states": flat.indicator_states}
        leaf_types = []
        for cls, nodes, params in flat.tables:
            arrays[f"leaf.{cls.kind}.nodes"] = nodes
            arrays.update({f"leaf.{cls.kind}.{k}": v for k, v in params.items()})
            leaf_types.append({"kind": cls.kind, "params": sorted(params)})
        info = {"num_nodes": flat.kind.size, "num_edges": flat.child_idx.size,
                "num_vars": 5, "node_names": flat.names, "leaf_types": leaf_types}
        net = sk.CompiledSPN.from_arrays(arrays, info)
        ref = sk.compile(root)
        np.testing.assert_array_equal(net.child_idx, ref.child_idx)
        # (loading normalises the weights once more: equal to the last bits)
        np.testing.assert_allclose(net.weights, ref.weights, rtol=1e-15)
        assert net.node_names == ref.node_names
        X = random_evidence(root, rng, 40, p_missing=0.3)
        np.testing.assert_allclose(net.log_likelihood(X), ref.log_likelihood(X), rtol=1e-13)


@pytest.mark.parametrize("name", sorted(QUERIES))
def test_queries_read_float64_rows_in_place_and_never_write_them(net_and_data, name):
    """A writeable C-contiguous float64 input is checked in place, not copied: every
    query leaves it bit for bit as it was and answers as for the same rows in int32
    (which are converted into a copy)."""
    net, X = net_and_data
    Xi = np.where(np.isnan(X), -1, X).astype(np.int32)
    Xf = Xi.astype(np.float64)
    before = Xf.copy()
    got = QUERIES[name](net, Xf)
    assert np.array_equal(Xf, before)
    np.testing.assert_array_equal(got, QUERIES[name](net, Xi))


def test_bad_float64_rows_in_place_are_refused_naming_the_entry(net_and_data):
    net, X = net_and_data
    from spnkit.build import VAR_CATEGORICAL

    var = int(np.flatnonzero(net.var_kinds == VAR_CATEGORICAL)[0])
    bad = np.where(np.isnan(X), -1, X).astype(np.float64)
    bad[5, var] = 2.5
    with pytest.raises(ValueError, match=r"row 5") as err:
        net.log_likelihood(bad)
    assert "2.5" in str(err.value) and str(var) in str(err.value)
