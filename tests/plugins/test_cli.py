"""`spnkit plugins`, `spnkit tasks` and `spnkit build` (via spnkit.cli_plugins)."""

import json

from spnkit.cli_plugins import main

from .helpers import BrokenPlugin, registry
from .test_hooks import TaskPlugin


def test_plugins_lists_what_each_registers_and_failures(capsys, recwarn):
    reg = registry(("broken", BrokenPlugin()), ("tp", TaskPlugin()))
    assert main(["plugins"], registry=reg) == 0
    out = capsys.readouterr().out
    assert "builtins (spnkit.builtins): ok" in out
    assert "generators: dense, explicit, naive_bayes, ratspn" in out
    assert "broken" in out and "failed" in out and "RuntimeError: boom" in out
    assert "tasks: count_rows" in out


def test_tasks_lists_tasks_with_plugin_and_options(capsys):
    reg = registry(("tp", TaskPlugin()))
    assert main(["tasks", "--json"], registry=reg) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["count_rows"]["plugin"] == "tp"
    assert rows["count_rows"]["options"]["times"]["default"] == 1
    assert rows["log_likelihood"]["plugin"] == "builtins"


def test_build_prints_counts_and_reports_config_errors(tmp_path, capsys):
    cfg = tmp_path / "n.toml"
    cfg.write_text('[variables.x]\ncount = 2\nstates = 2\n[[blocks]]\nname = "b"\n'
                   'over = "x"\ngenerator = { kind = "dense", input_dist = "raw" }\n')
    dot = tmp_path / "n.dot"
    assert main(["build", str(cfg), "--json", "--dot", str(dot)], registry=registry()) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["products"] == 4 and info["indicators"] == 4 and info["sums"] == 1
    assert dot.read_text().startswith("digraph spn {")
    assert main(["build", str(cfg), "--set", "blocks[0].generator.mixtures=0"],
                registry=registry()) == 2
    assert "blocks[0].generator.mixtures: expected an integer >= 1, got 0" in (
        capsys.readouterr().err)


def test_plugins_lists_registrations_through_plugin_defined_hooks(capsys):
    import types

    from spnkit import hookimpl
    from spnkit.hookspecs import hookspec

    class Specs:
        @hookspec
        def myhost_register_things(register):
            """Register things."""

    class User:
        @hookimpl
        def myhost_register_things(self, register):
            register("thing_b", 2)
            register("thing_a", 1)

    reg = registry(("user", User()), ("host", types.SimpleNamespace(spnkit_hookspecs=Specs)))
    assert reg.plugin_hooks() == ["myhost_register_things"]
    assert main(["plugins"], registry=reg) == 0
    assert "    myhost_register_things: thing_a, thing_b" in capsys.readouterr().out
