"""Hostile plugins: clashes raise only when used, import-time exits are named, no shadowing."""

import subprocess
import sys
import textwrap
import warnings
from importlib import metadata

import pytest

import spnkit.builtins
from spnkit import ConfigError, hookimpl
from spnkit.cli_plugins import main as cli_main
from spnkit.plugins import PluginConflictError, make_registry

import spnkit.dsl as dsl


def _module(tmp_path, monkeypatch, name, body):
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(body))
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop(name, None)


def _eps(monkeypatch, *pairs):
    real = [ep for ep in metadata.entry_points(group="spnkit")]
    fake = [metadata.EntryPoint(n, v, "spnkit") for n, v in pairs]
    monkeypatch.setattr(metadata, "entry_points", lambda group: fake + real)


GEN = """
from spnkit import hookimpl
from spnkit.generators import generate_naive_bayes

@hookimpl
def spnkit_register_generators(register):
    for name in NAMES:
        register(name, generate_naive_bayes)
"""

CFG = {"variables": {"x": {"count": 3, "leaf": "indicator", "states": 2}},
       "blocks": [{"name": "b", "over": "x", "generator": "naive_bayes"}]}


def test_clash_between_third_parties_only_fails_configs_using_the_name(tmp_path, monkeypatch):
    _module(tmp_path, monkeypatch, "tp_one", "NAMES = ['chain']\n" + GEN)
    _module(tmp_path, monkeypatch, "tp_two", "NAMES = ['chain', 'dense']\n" + GEN)
    _eps(monkeypatch, ("tp_one", "tp_one"), ("tp_two", "tp_two"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing fails: the registry builds without warnings
        reg = make_registry()
    assert dsl.build(CFG, registry=reg).counts()["nodes"] > 0  # does not use "chain"
    bad = {**CFG, "blocks": [{"name": "b", "over": "x", "generator": "chain"}]}
    with pytest.raises(PluginConflictError, match="generator 'chain' is registered by both "
                                                  "plugins 'tp_one' and 'tp_two'"):
        dsl.build(bad, registry=reg)
    assert reg.generators["dense"].plugin == "builtins"  # not shadowed by tp_two
    assert reg.problems == [
        "generator 'chain' is registered by both plugins 'tp_one' and 'tp_two' (using it "
        "raises an error); uninstall one of them to use the name",
        "generator 'dense' of plugin 'tp_two' is ignored: the name belongs to 'builtins' "
        "(built-in and first-party names cannot be shadowed)"]


@pytest.mark.parametrize("body", ["import sys\nsys.exit(3)\n", "raise SystemExit('bye')\n",
                                  "raise RuntimeError('broken at import')\n"])
def test_base_exception_at_import_is_caught_and_named(tmp_path, monkeypatch, capsys, body):
    _module(tmp_path, monkeypatch, "tp_exit", body)
    _eps(monkeypatch, ("tp_exit", "tp_exit"))
    with pytest.warns(UserWarning, match="'tp_exit' failed"):
        reg = make_registry()
    err = reg.failed["tp_exit"]
    assert err.startswith("could not import tp_exit: ")
    assert err.split(": ")[1] in ("SystemExit", "RuntimeError")
    assert "dense" in reg.generators  # everything else loaded


def test_third_party_entry_point_named_dgsm_cannot_shadow_the_real_one(tmp_path, monkeypatch):
    _module(tmp_path, monkeypatch, "aaa_fake_dgsm", "NAMES = ['fake']\n" + GEN)
    fake = [metadata.EntryPoint("dgsm", "aaa_fake_dgsm", "spnkit")]
    real = list(metadata.entry_points(group="spnkit"))
    monkeypatch.setattr(metadata, "entry_points", lambda group: fake + real)  # listed first
    with pytest.warns(UserWarning, match="entry point name 'dgsm' is reserved"):
        reg = make_registry()
    assert reg.plugins["dgsm"].module == "spnkit_dgsm.plugin"
    assert "polar_views" in reg.partitions and "fake" not in reg.generators
    assert reg.plugins["dgsm (aaa_fake_dgsm)"].status == "failed"


def test_plugins_check_lists_problems_and_exit_status(tmp_path, monkeypatch, capsys):
    _module(tmp_path, monkeypatch, "tp_exit2", "import sys\nsys.exit(0)\n")
    _module(tmp_path, monkeypatch, "tp_dense", "NAMES = ['dense']\n" + GEN)
    _eps(monkeypatch, ("tp_exit2", "tp_exit2"), ("tp_dense", "tp_dense"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = cli_main(["plugins", "--check"])
    out = capsys.readouterr().out.splitlines()
    assert rc == 1
    assert out[:2] == ["problem: plugin 'tp_exit2' failed: could not import tp_exit2: "
                       "SystemExit: 0",
                       "problem: generator 'dense' of plugin 'tp_dense' is ignored: the name "
                       "belongs to 'builtins' (built-in and first-party names cannot be "
                       "shadowed)"]
    assert out[2].startswith("2 problem(s) with ")


def test_plugins_command_survives_sys_exit_at_import(tmp_path):
    (tmp_path / "tp_exit3.py").write_text("import sys\nsys.exit(5)\n")
    code = textwrap.dedent("""
        from importlib import metadata
        real = list(metadata.entry_points(group="spnkit"))
        fake = [metadata.EntryPoint("tp_exit3", "tp_exit3", "spnkit")]
        metadata.entry_points = lambda group: fake + real
        from spnkit.cli import main
        raise SystemExit(main(["plugins"]))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, env={**__import__("os").environ,
                                            "PYTHONPATH": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    assert "tp_exit3 (tp_exit3): failed" in proc.stdout
    assert "could not import tp_exit3: SystemExit: 5" in proc.stdout
    assert "builtins (spnkit.builtins): ok" in proc.stdout


def test_no_silent_fallback_without_entry_points(monkeypatch):
    monkeypatch.setattr(metadata, "entry_points", lambda group: [])
    reg = make_registry()
    assert reg.plugins == {}
    with pytest.raises(ConfigError, match=r"unknown generator \"dense\"; registered: \(none\)"):
        reg.lookup("generators", "dense", "blocks[0].generator.kind")


def test_unknown_config_hook_is_named():
    class Bad:
        @hookimpl
        def spnkit_register_generators(self, register):
            raise SystemExit("plugin tried to exit")

    with pytest.warns(UserWarning, match="'bad'.*SystemExit: plugin tried to exit"):
        reg = make_registry([("builtins", spnkit.builtins), ("bad", Bad())],
                            load_entry_points=False)
    assert reg.plugins["bad"].status == "failed"
