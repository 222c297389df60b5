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
    weights = sorted(d["weight"] for _, _, d in g.out_edges(root, data=True))
    assert weights == [0.3, 0.7]
    cats = [d for _, d in g.nodes(data=True) if d["kind"] == "categorical"]
    assert sorted(tuple(d["probs"]) for d in cats) == [(0.25, 0.75), (0.5, 0.5)]
    inds = [d for _, d in g.nodes(data=True) if d["kind"] == "indicator"]
    assert sorted(d["state"] for d in inds) == [0, 1] and all(d["var"] == 0 for d in inds)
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
