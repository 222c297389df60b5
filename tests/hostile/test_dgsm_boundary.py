"""Silently-wrong inputs validated at the boundary: explicit states, DGSM metadata, parameters."""

import pytest

import spnkit
import spnkit.dsl as dsl
from spnkit import Categorical, ConfigError, Indicator, ModelFileError, Product, Sum
from spnkit_dgsm.model import DGSM


def test_explicit_state_outside_declared_states():
    cfg = {"variables": {"x": {"states": 2}},
           "blocks": [{"name": "b", "over": "x", "generator": {"kind": "explicit", "nodes": [
               {"name": "a", "kind": "indicator", "var": "x", "state": 9},
               {"name": "c", "kind": "indicator", "var": "x", "state": 0},
               {"name": "s", "kind": "sum", "children": ["a", "c"]}]}}]}
    with pytest.raises(ConfigError, match=r"blocks\[0\]\.generator\.nodes\[0\]\.state: variable "
                                          r"\"x\" has 2 states \(0\.\.1\), got 9"):
        dsl.build(cfg)


def _dgsm_file(tmp_path, classes, class_var=1, prior=None, params=None):
    k = 2  # the network's class variable (1) has 2 states, variable 0 has 3
    net = spnkit.compile(Sum([Product([Indicator(1, c, k), Categorical(0, [0.2, 0.3, 0.5])])
                              for c in range(k)], [0.5, 0.5]))
    meta = {"dgsm": {"version": 1, "classes": classes, "class_var": class_var,
                     "class_prior": prior or [1 / len(classes)] * len(classes),
                     "params": params or {}}}
    path = tmp_path / "d.spn"
    net.save(path, metadata=meta)
    return path


@pytest.mark.parametrize(("kw", "match"), [
    ({"classes": ["a", "b", "c"]}, r"d\.spn: DGSM metadata lists 3 classes .* class variable 1 "
                                   "has 2 states"),
    ({"classes": ["a", "b"], "class_var": 0}, r"class variable 0 has 3 states"),
    ({"classes": ["a", "b"], "class_var": 7}, r"class_var = 7, but the network has 2 variables"),
    ({"classes": ["a", "a"]}, r"'classes' must be distinct"),
    ({"classes": ["a", "b"], "prior": [0.5, float("nan")]}, r"class_prior must be 2 finite"),
])
def test_dgsm_load_checks_metadata_against_the_network(tmp_path, kw, match):
    path = _dgsm_file(tmp_path, **kw)
    with pytest.raises(ModelFileError, match=match):
        DGSM.load(path)


def test_consistent_metadata_loads(tmp_path):
    m = DGSM.load(_dgsm_file(tmp_path, ["a", "b"]))
    assert m.classes_ == ["a", "b"] and m.class_var_ == 1


def test_completion_mode_rejected_at_construction():
    with pytest.raises(ValueError, match=r"completion: expected one of 'max', 'mpe', 'sum', 'marginal_map', 'marginals', got 'avg'"):
        DGSM(completion="avg")


@pytest.mark.parametrize(("dgsm_meta", "match"), [
    ({"version": 1, "classes": ["a", "b"], "class_var": 1, "params": {}},
     r"KeyError: 'class_prior'"),
    ({"version": 1, "classes": ["a", "b"], "class_var": 1, "class_prior": [0.5, 0.5],
      "params": "not a dict"}, r"AttributeError"),
    ({"version": 1, "classes": ["a", "b"], "class_var": "one", "class_prior": [0.5, 0.5],
      "params": {}}, r"ValueError: invalid literal"),
    ({"version": 1, "classes": ["a", "b"], "class_var": 1, "class_prior": [0.5, 0.5],
      "params": {"completion": "avg"}}, r"completion: expected one of"),
])
def test_dgsm_load_malformed_metadata_is_a_model_file_error(tmp_path, dgsm_meta, match):
    net = spnkit.compile(Sum([Product([Indicator(1, c, 2), Categorical(0, [0.2, 0.3, 0.5])])
                              for c in range(2)], [0.5, 0.5]))
    path = tmp_path / "bad.spn"
    net.save(path, metadata={"dgsm": dgsm_meta})
    with pytest.raises(ModelFileError, match=r"bad\.spn: DGSM metadata is malformed .*" + match):
        DGSM.load(path)
