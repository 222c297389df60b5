"""The DGSM network shipped as spnkit_dgsm/configs/dgsm.toml builds through the DSL."""

import time

import numpy as np
import pytest

import spnkit
from spnkit.dsl import build, load_config, structure_counts
from spnkit_dgsm.plugin import dgsm_config_path


@pytest.fixture(scope="module")
def dgsm():
    t = time.perf_counter()
    net = build(dgsm_config_path(), seed=0)
    return net, time.perf_counter() - t


def test_dgsm_counts_match_the_paper_structure(dgsm):
    net, _ = dgsm
    # Without the class indicators: the numbers of the reference DGSM network.
    from spnkit import Sum

    body = structure_counts(Sum(list(net.class_blocks)))
    assert (body["indicators"], body["sums"], body["products"], body["weights"]) == (
        3528, 9781, 41232, 162868)
    # With the class root's [Y = c] indicators and per-class products.
    full = net.counts()
    assert (full["indicators"], full["sums"], full["products"], full["weights"]) == (
        3532, 9781, 41236, 162868)


def test_dgsm_variables_and_class(dgsm):
    net, _ = dgsm
    assert net.num_variables == 1177 and net.class_var == 1176
    assert net.class_names == ("corridor", "doorway", "small_office", "large_office")
    assert net.num_states == [3] * 1176 + [4]
    assert net.root.scope_mask == (1 << 1177) - 1


def test_dgsm_views_are_45_degree_sectors_over_all_rings(dgsm):
    net, _ = dgsm
    views = net.blocks["views"].outputs()
    assert len(views) == 8 and all(len(v) == 14 for v in views)
    for k, v in enumerate(views):
        cells = sorted(v[0].scope)
        expected = sorted(r * 56 + a for r in range(21) for a in range(7 * k, 7 * k + 7))
        assert cells == expected


def test_dgsm_is_valid_and_builds_fast(dgsm):
    net, seconds = dgsm
    spnkit.validate(net.root)
    assert seconds < 30  # typically ~1 s; generous for a loaded 2-core CI machine


def test_dgsm_parameters_can_be_overridden_from_python():
    spec = load_config(dgsm_config_path(), overrides={
        "blocks[views].partition.views": 4, "blocks[views].generator.top_sums": 3,
        "root.classes": ["a", "b"], "blocks[place].generator.decompositions": 1})
    net = spec.build(seed=1)
    assert len(net.blocks["views"].outputs()) == 4 and net.class_names == ("a", "b")
    assert net.counts()["indicators"] == 3528 + 2


def test_dgsm_same_seed_same_weights(dgsm):
    a, _ = dgsm
    b = build(dgsm_config_path(), seed=0)
    wa = [n.weights for n in spnkit.topological_order(a.root) if n.kind == "sum"]
    wb = [n.weights for n in spnkit.topological_order(b.root) if n.kind == "sum"]
    assert len(wa) == len(wb) and all(np.array_equal(x, y) for x, y in zip(wa, wb))
