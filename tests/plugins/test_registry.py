"""The plugin manager factory and the registry: conflicts, failures, caching, extra hooks."""

import subprocess
import sys
import types
import warnings

import pytest

import spnkit
from spnkit import ConfigError, PluginError, hookimpl
from spnkit.dsl import build
from spnkit.hookspecs import hookspec
from spnkit.plugins import (
    PluginConflictError,
    PluginFailureWarning,
    get_plugin_manager,
    get_registry,
    make_registry,
    reset_registry,
)

from .helpers import BrokenPlugin, GeneratorPlugin, registry


def test_duplicate_name_raises_only_when_used_naming_both_plugins():
    reg = registry(("first", GeneratorPlugin("chain")), ("second", GeneratorPlugin("chain")),
                   ("other", GeneratorPlugin("links")))
    assert sorted(reg.generators) == ["dense", "explicit", "links", "naive_bayes", "ratspn"]
    with pytest.raises(PluginConflictError) as e:
        reg.lookup("generators", "chain", "blocks[0].generator.kind")
    assert str(e.value) == ("generator 'chain' is registered by both plugins 'first' and "
                            "'second'; uninstall one of them to use the name")
    assert isinstance(e.value, PluginError)
    with pytest.raises(PluginConflictError):
        reg.generators["chain"]
    assert reg.problems == ["generator 'chain' is registered by both plugins 'first' and "
                            "'second' (using it raises an error); uninstall one of them to "
                            "use the name"]
    assert reg.lookup("generators", "links", "x").plugin == "other"  # others unaffected


def test_a_builtin_name_cannot_be_shadowed():
    reg = registry(("mine", GeneratorPlugin("dense")))
    assert reg.generators["dense"].plugin == "builtins"
    assert reg.problems == ["generator 'dense' of plugin 'mine' is ignored: the name belongs "
                            "to 'builtins' (built-in and first-party names cannot be shadowed)"]


def test_conflict_can_be_reported_keeping_the_first():
    reg = registry(("first", GeneratorPlugin("chain")), ("second", GeneratorPlugin("chain")),
                   on_conflict="report")
    assert reg.generators["chain"].plugin == "first"
    assert reg.problems == ["generator 'chain' is registered by both plugins 'first' and "
                            "'second'; 'first' is used"]


def test_failing_plugin_is_reported_by_name_and_others_still_load():
    with pytest.warns(PluginFailureWarning, match="'broken'.*RuntimeError: boom"):
        reg = registry(("broken", BrokenPlugin()), ("good", GeneratorPlugin("chain")))
    assert reg.failed == {"broken": "RuntimeError: boom"}
    assert "half_registered" not in reg.leaf_kinds  # all-or-nothing per plugin
    assert reg.generators["chain"].plugin == "good"
    assert "dense" in reg.generators


def test_plugin_with_unknown_hook_fails_check_pending_by_name():
    class Misspelt:
        @hookimpl
        def spnkit_register_generatorz(self, register):
            pass

    with pytest.warns(PluginFailureWarning, match="'typo'.*unknown hook"):
        pm = get_plugin_manager([("typo", Misspelt())], load_entry_points=False)
    assert "typo" in pm.load_failures and pm.get_plugin("typo") is None


def test_entry_point_plugin_failing_on_import_is_isolated(monkeypatch):
    from importlib import metadata

    bad = metadata.EntryPoint("bad", "no_such_module_xyz.plugin", "spnkit")
    good = metadata.EntryPoint("builtins", "spnkit.builtins", "spnkit")
    monkeypatch.setattr(metadata, "entry_points", lambda group: [bad, good])
    with pytest.warns(PluginFailureWarning, match="'bad'"):
        reg = make_registry()
    assert reg.plugins["bad"].status == "failed"
    assert reg.plugins["bad"].module == "no_such_module_xyz.plugin"
    assert "dense" in reg.generators


def test_plugin_defined_hookspecs_are_added_and_collected():
    specs = types.SimpleNamespace()

    @hookspec
    def spnkit_test_register_widgets(register):
        """Register widgets."""

    specs.spnkit_test_register_widgets = spnkit_test_register_widgets

    class Host:
        spnkit_hookspecs = specs

    class User:
        @hookimpl
        def spnkit_test_register_widgets(self, register):
            register("w1", 42)

    class Clash:
        @hookimpl
        def spnkit_test_register_widgets(self, register):
            register("w1", 43)

    # User is registered before the host adds the hook: check_pending must still pass.
    reg = registry(("user", User()), ("host", Host()))
    got = reg.collect("spnkit_test_register_widgets")
    assert got["w1"].obj == 42 and got["w1"].plugin == "user"
    reg2 = registry(("user", User()), ("clash", Clash()), ("host", Host()))
    got2 = reg2.collect("spnkit_test_register_widgets")  # the clash raises only when used
    assert list(got2) == []
    with pytest.raises(PluginConflictError, match="'user' and 'clash'"):
        got2["w1"]
    with pytest.raises(PluginError, match="no hook named"):
        reg.collect("spnkit_nope")


def test_default_registry_is_cached_and_resettable():
    reset_registry()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = get_registry()
        assert get_registry() is a
        reset_registry()
        b = get_registry()
    assert b is not a and "dense" in b.generators and b.plugins["builtins"].status == "ok"


def test_importing_spnkit_loads_no_plugin():
    code = ("import sys, spnkit, spnkit.plugins, spnkit.dsl; "
            "import spnkit.plugins.registry as r; assert r._default_registry is None; "
            "assert 'spnkit_dgsm.plugin' not in sys.modules; print('ok')")
    out = subprocess.run(check=False, args=[sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.stdout.strip() == "ok", out.stderr


def test_config_can_use_a_registry_given_explicitly():
    reg = registry(("mine", GeneratorPlugin("chain")))
    cfg = {"variables": {"x": {"count": 3, "states": 2}},
           "blocks": [{"name": "b", "over": "x", "generator": {"kind": "chain"}}]}
    net = build(cfg, registry=reg)
    spnkit.validate(net.root)
    with pytest.raises(ConfigError, match=r"unknown generator \"chain\"; registered: .*"
                       r"dense \(builtins\)"):
        build(cfg, registry=registry())


def test_hookimpl_is_exported_from_package_root():
    from spnkit import hookspecs

    assert spnkit.hookimpl is hookspecs.hookimpl


def test_two_packages_with_the_same_plugin_name_are_reported(monkeypatch):
    from importlib import metadata

    eps = [metadata.EntryPoint("builtins", "spnkit.builtins", "spnkit"),
           metadata.EntryPoint("dup", "spnkit_dgsm.plugin", "spnkit"),
           metadata.EntryPoint("dup", "other_pkg.plugin", "spnkit")]
    monkeypatch.setattr(metadata, "entry_points", lambda group: eps)
    with pytest.warns(PluginFailureWarning, match="entry point name 'dup' is reserved by "
                      "spnkit's own plugin 'spnkit_dgsm.plugin'; 'other_pkg.plugin' is not "
                      "loaded"):
        reg = make_registry()
    assert reg.plugins["dup"].status == "ok" and "polar_views" in reg.partitions
    assert reg.plugins["dup (other_pkg.plugin)"].status == "failed"
