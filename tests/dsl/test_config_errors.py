"""Config errors name the key path and what was expected."""

import pytest

from spnkit import ConfigError
from spnkit.dsl import build, load_config, loads_config


def base():
    return {
        "variables": {"x": {"count": 4, "leaf": "indicator", "states": 2}},
        "blocks": [
            {"name": "a", "over": "x", "generator": {"kind": "dense", "mixtures": 2}},
            {"name": "b", "over": "x", "generator": {"kind": "dense", "subsets": 2}},
        ],
        "root": {"kind": "output", "over": "b"},
    }


def test_wrong_type_names_key_path_and_expectation():
    cfg = base()
    cfg["blocks"][1]["generator"]["subsets"] = "four"
    with pytest.raises(ConfigError) as e:
        load_config(cfg)
    assert str(e.value) == 'blocks[1].generator.subsets: expected an integer >= 2, got "four"'


def test_out_of_range_value():
    cfg = base()
    cfg["blocks"][0]["generator"]["mixtures"] = 0
    with pytest.raises(ConfigError, match=r"^blocks\[0\]\.generator\.mixtures: expected an "
                       r"integer >= 1, got 0$"):
        load_config(cfg)


def test_unknown_generator_lists_registered_with_plugins():
    cfg = base()
    cfg["blocks"][0]["generator"] = {"kind": "dnse"}
    with pytest.raises(ConfigError) as e:
        load_config(cfg)
    msg = str(e.value)
    assert msg.startswith('blocks[0].generator.kind: unknown generator "dnse"; registered: ')
    assert "dense (builtins)" in msg and "ratspn (builtins)" in msg


def test_unknown_leaf_kind_lists_registered():
    cfg = base()
    cfg["variables"]["x"]["leaf"] = "poisson"
    with pytest.raises(ConfigError) as e:
        load_config(cfg)
    assert str(e.value).startswith('variables.x.leaf: unknown leaf kind "poisson"; registered:')
    assert "indicator (builtins)" in str(e.value)


def test_unknown_partition_lists_registered():
    cfg = base()
    cfg["blocks"][0]["partition"] = {"kind": "halves"}
    with pytest.raises(ConfigError, match=r"^blocks\[0\]\.partition\.kind: unknown partition "
                       r'"halves"; registered: .*contiguous \(builtins\)'):
        load_config(cfg)


def test_unknown_key_lists_known_keys():
    cfg = base()
    cfg["blocks"][1]["generator"]["subset"] = 3
    with pytest.raises(ConfigError, match=r"^blocks\[1\]\.generator\.subset: unknown key; "
                       r"expected one of .*subsets"):
        load_config(cfg)


def test_missing_required_option():
    cfg = base()
    del cfg["variables"]["x"]["states"]
    with pytest.raises(ConfigError, match=r"^variables\.x\.states: missing; expected an integer"):
        load_config(cfg)


def test_over_unknown_name():
    cfg = base()
    cfg["blocks"][1]["over"] = "y"
    with pytest.raises(ConfigError, match=r'^blocks\[1\]\.over: unknown name "y"'):
        load_config(cfg)


def test_per_class_needs_class_root():
    cfg = base()
    cfg["blocks"][1]["per_class"] = True
    with pytest.raises(ConfigError, match=r"^blocks\[1\]\.per_class: needs a class_sum root"):
        load_config(cfg)


def test_bad_class_prior_length():
    cfg = base()
    cfg["blocks"][1]["per_class"] = True
    cfg["root"] = {"kind": "class_sum", "over": "b", "classes": ["p", "q"], "prior": [1.0]}
    with pytest.raises(ConfigError, match=r"^root\.prior: expected 2 positive numbers"):
        load_config(cfg)


def test_uncovered_variables_are_an_error():
    cfg = base()
    cfg["variables"]["z"] = {"count": 2, "states": 2}
    with pytest.raises(ConfigError, match=r"^root: the network does not cover 2 declared "
                       r"variable\(s\): z\[0\], z\[1\]"):
        build(cfg)


def test_partition_error_is_reported_at_the_partition():
    cfg = base()
    cfg["blocks"][0]["partition"] = {"kind": "contiguous", "parts": 9}
    with pytest.raises(ConfigError, match=r"^blocks\[0\]\.partition: cannot split 4 inputs"):
        build(cfg)


def test_invalid_toml_is_a_config_error():
    with pytest.raises(ConfigError, match="invalid TOML"):
        loads_config("variables = [", "toml")


def test_file_suffix_is_checked(tmp_path):
    p = tmp_path / "net.ini"
    p.write_text("x")
    with pytest.raises(ConfigError, match=r"expected a \.toml, \.yaml"):
        load_config(p)


def test_bad_override_path():
    with pytest.raises(ConfigError, match="no element named 'nope'"):
        load_config(base(), overrides={"blocks[nope].generator.mixtures": 2})
