"""Building configs: determinism, formats, Python API, class root semantics."""

import json

import numpy as np
import pytest
import yaml

import spnkit
from spnkit.dsl import NetworkBuilder, build, load_config
from spnkit.testing import naive_joint, naive_value

TOML = """
name = "toy"
seed = 3
[variables.x]
count = 4
leaf = "indicator"
states = 2
[[blocks]]
name = "parts"
over = "x"
partition = { kind = "contiguous", parts = 2 }
generator = { kind = "dense", mixtures = 2, top_sums = 1 }
[[blocks]]
name = "top"
over = "parts"
per_class = true
generator = { kind = "dense", mixtures = 2, input_dist = "raw" }
[root]
kind = "class_sum"
var = "y"
classes = ["a", "b", "c"]
prior = [1, 2, 1]
"""


def weights_signature(root):
    return [(n.kind, tuple(np.round(n.weights, 12)) if n.kind == "sum" else len(n.children))
            for n in spnkit.topological_order(root)]


def test_same_seed_same_network_and_other_seed_differs():
    a = build(loads(TOML), seed=5)
    b = build(loads(TOML), seed=5)
    c = build(loads(TOML), seed=6)
    assert weights_signature(a.root) == weights_signature(b.root)
    assert weights_signature(a.root) != weights_signature(c.root)


def loads(text):
    from spnkit.dsl import loads_config

    return loads_config(text, "toml")


def test_toml_yaml_json_and_dict_give_the_same_network(tmp_path):
    cfg = loads(TOML)
    (tmp_path / "n.toml").write_text(TOML)
    (tmp_path / "n.yaml").write_text(yaml.safe_dump(cfg))
    (tmp_path / "n.json").write_text(json.dumps(cfg))
    sigs = [weights_signature(build(src, seed=1).root)
            for src in (cfg, tmp_path / "n.toml", tmp_path / "n.yaml", str(tmp_path / "n.json"))]
    assert all(s == sigs[0] for s in sigs)


def test_seed_none_uses_config_seed():
    assert weights_signature(build(loads(TOML), seed=None).root) == weights_signature(
        build(loads(TOML), seed=3).root)


def test_class_root_structure_and_metadata():
    net = build(loads(TOML), seed=0)
    assert net.class_var == 4 and net.num_variables == 5
    assert net.class_names == ("a", "b", "c")
    assert net.variables[4].name == "y" and net.variables[0].name == "x[0]"
    assert net.groups == {"x": (0, 1, 2, 3), "y": (4,)}
    np.testing.assert_allclose(net.class_prior, [0.25, 0.5, 0.25])
    spnkit.validate(net.root)
    # P(Y = c) = prior_c and P(x | Y = c) = class_blocks[c](x): by enumeration.
    states, probs = naive_joint(net.root)
    assert probs.sum() == pytest.approx(1.0)
    for c in range(3):
        sel = states[:, 4] == c
        assert probs[sel].sum() == pytest.approx(net.class_prior[c])
        for row in states[sel][:5]:
            joint = naive_value(net.root, row)
            assert joint == pytest.approx(net.class_prior[c] * naive_value(net.class_blocks[c],
                                                                           row))


def test_shared_block_is_shared_by_all_classes():
    net = build(loads(TOML), seed=0)
    parts = net.blocks["parts"].outputs()
    shared = {id(n) for p in parts for n in p}
    for c in range(3):
        grand = {id(g) for p in net.class_blocks[c].children for g in p.children}
        assert grand <= shared
    # per-class blocks differ between classes
    assert net.class_blocks[0] is not net.class_blocks[1]


def test_overrides_change_values_by_key_path():
    spec = load_config(loads(TOML), overrides={"blocks[parts].partition.parts": 4,
                                               "root.classes": 2, "root.prior": [1, 1]})
    assert spec.blocks[0].partition.options["parts"] == 4
    net = spec.build(seed=0)
    assert net.class_names == ("0", "1") and len(net.blocks["parts"].outputs()) == 4
    again = spec.with_overrides({"blocks[0].generator.mixtures": 3})
    assert again.blocks[0].generator.options["mixtures"] == 3


def test_python_builder_equals_config():
    nb = NetworkBuilder("toy", seed=3)
    nb.variables("x", count=4, leaf="indicator", states=2)
    nb.block("parts", over="x", partition={"kind": "contiguous", "parts": 2},
             generator={"kind": "dense", "mixtures": 2, "top_sums": 1})
    nb.block("top", over="parts", per_class=True,
             generator={"kind": "dense", "mixtures": 2, "input_dist": "raw"})
    nb.class_root(["a", "b", "c"], var="y", prior=[1, 2, 1])
    assert weights_signature(nb.build(seed=2).root) == weights_signature(
        build(loads(TOML), seed=2).root)


@pytest.mark.parametrize("leaf,opts", [("categorical", {"states": 3, "components": 2}),
                                       ("bernoulli", {"components": 2}),
                                       ("gaussian", {"components": 2})])
def test_other_leaf_kinds_build_valid_normalised_networks(leaf, opts):
    cfg = {"variables": {"v": {"count": 3, "leaf": leaf, **opts}},
           "blocks": [{"name": "b", "over": "v", "generator": {"kind": "dense", "mixtures": 2}}]}
    net = build(cfg, seed=0)
    spnkit.validate(net.root)
    if leaf != "gaussian":
        _, probs = naive_joint(net.root)
        assert probs.sum() == pytest.approx(1.0)


def test_sum_and_product_roots():
    cfg = {"variables": {"v": {"count": 4, "states": 2}},
           "blocks": [{"name": "b", "over": "v", "partition": {"kind": "strided", "parts": 2},
                       "generator": {"kind": "naive_bayes", "components": 2}}],
           "root": {"kind": "product"}}
    net = build(cfg, seed=0)
    assert net.root.kind == "product" and len(net.root.children) == 2
    assert net.root.children[0].scope == frozenset({0, 2})
    _, probs = naive_joint(net.root)
    assert probs.sum() == pytest.approx(1.0)
    cfg["blocks"][0].pop("partition")
    cfg["blocks"][0]["generator"]["top_sums"] = 3
    cfg["root"] = {"kind": "sum", "weights": "uniform"}
    net = build(cfg, seed=0)
    np.testing.assert_allclose(net.root.weights, [1 / 3] * 3)


def test_explicit_block_over_variables_by_name():
    cfg = {
        "variables": {"rain": {"states": 2}, "wet": {"states": 2}},
        "blocks": [{"name": "hand", "over": ["rain", "wet"], "generator": {
            "kind": "explicit",
            "nodes": [
                {"name": "r1", "kind": "indicator", "var": "rain", "state": 1},
                {"name": "r0", "kind": "indicator", "var": "rain", "state": 0},
                {"name": "w", "kind": "categorical", "var": "wet", "probs": [0.1, 0.9]},
                {"name": "d", "kind": "categorical", "var": 1, "probs": [0.8, 0.2]},
                {"name": "p1", "kind": "product", "children": ["r1", "w"]},
                {"name": "p0", "kind": "product", "children": ["r0", "d"]},
                {"name": "s", "kind": "sum", "children": ["p1", "p0"], "weights": [3, 7]},
            ]}}],
    }
    net = build(cfg)
    states, probs = naive_joint(net.root)
    table = {tuple(int(v) for v in s): p for s, p in zip(states, probs)}
    expected = {(1, 1): 0.3 * 0.9, (1, 0): 0.3 * 0.1, (0, 1): 0.7 * 0.2, (0, 0): 0.7 * 0.8}
    for k, v in expected.items():
        assert table[k] == pytest.approx(v)
    assert len(table) == 4


def test_list_form_variables_and_over_lists():
    cfg = {"variables": [{"name": "a", "count": 2, "states": 2},
                         {"name": "b", "count": 1, "leaf": "categorical", "states": 3}],
           "blocks": [{"name": "nb", "over": ["b", "a"],
                       "generator": {"kind": "naive_bayes", "components": 2}}]}
    net = build(cfg, seed=0)
    assert [v.name for v in net.variables] == ["a[0]", "a[1]", "b"]
    assert net.num_states == [2, 2, 3]
    _, probs = naive_joint(net.root)
    assert len(probs) == 12 and probs.sum() == pytest.approx(1.0)


def test_explicit_block_over_block_outputs():
    cfg = {
        "variables": {"x": {"count": 2, "states": 2}},
        "blocks": [
            {"name": "leaves", "over": "x", "partition": {"kind": "contiguous", "size": 1},
             "generator": {"kind": "dense", "top_sums": 2, "input_dist": "raw"}},
            {"name": "hand", "over": "leaves", "generator": {"kind": "explicit", "nodes": [
                {"name": "p", "kind": "product", "children": ["inputs[0][0]", "inputs[1][1]"]},
                {"name": "q", "kind": "product", "children": ["inputs[0][1]", "inputs[1][0]"]},
                {"name": "s", "kind": "sum", "children": ["p", "q"], "weights": [1, 3]},
            ]}},
        ],
    }
    net = build(cfg, seed=0)
    assert net.root.name == "s" and np.allclose(net.root.weights, [0.25, 0.75])
    _, probs = naive_joint(net.root)
    assert probs.sum() == pytest.approx(1.0)
    cfg["blocks"][1]["generator"]["nodes"][0]["children"][1] = "inputs[5][0]"
    with pytest.raises(spnkit.ConfigError, match=r"^blocks\[1\]\.generator\.nodes\[0\]\."
                       r'children\[1\]: "inputs\[5\]\[0\]" is out of range'):
        build(cfg)
