"""Export to networkx and Graphviz DOT: kinds, scopes, weights, leaf parameters."""

import pytest

from spnkit import Categorical, Indicator, Product, Sum
from spnkit.export import to_dot, to_networkx, write_dot


def small():
    a = Product([Indicator(0, 0, 2), Categorical(1, [0.25, 0.75])], name="a")
    b = Product([Indicator(0, 1, 2), Categorical(1, [0.5, 0.5])], name="b")
    return Sum([a, b], [0.3, 0.7], name="root")


def test_networkx_graph_has_kinds_scopes_weights_and_params():
    g = to_networkx(small())
    assert g.number_of_nodes() == 7 and g.number_of_edges() == 6
    root = g.graph["root"]
    assert g.nodes[root]["kind"] == "sum" and g.nodes[root]["scope"] == (0, 1)
    # each edge carries its own child's weight, each leaf its own parameters
    by_name = {d["name"]: i for i, d in g.nodes(data=True)}
    weight_of = {g.nodes[q]["name"]: d["weight"] for _, q, d in g.out_edges(root, data=True)}
    assert weight_of == {"a": 0.3, "b": 0.7}
    for prod, state, probs in (("a", 0, (0.25, 0.75)), ("b", 1, (0.5, 0.5))):
        kids = {g.nodes[q]["kind"]: g.nodes[q] for q in g.successors(by_name[prod])}
        assert tuple(kids["categorical"]["probs"]) == probs and kids["categorical"]["var"] == 1
        assert kids["indicator"]["state"] == state and kids["indicator"]["var"] == 0
    import networkx as nx

    assert nx.is_directed_acyclic_graph(g)


def test_dot_text_and_atomic_write(tmp_path):
    text = to_dot(small())
    assert text.startswith("digraph spn {") and text.rstrip().endswith("}")
    assert text.count("->") == 6 and 'label="0.3"' in text and 'label="0.7"' in text
    assert "root" in text and "{0,1}" in text
    p = tmp_path / "g.dot"
    write_dot(small(), p)
    assert p.read_text() == text
    assert list(tmp_path.iterdir()) == [p]


def test_dot_refuses_huge_graphs_unless_asked():
    with pytest.raises(ValueError, match="max_nodes=3"):
        to_dot(small(), max_nodes=3)
    assert to_dot(small(), max_nodes=None)
