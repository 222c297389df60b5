"""One test per hook in spnkit/hookspecs.py: a plugin object implements it and it is used."""

import argparse
from typing import ClassVar

import numpy as np
import pytest

import spnkit
from spnkit import Indicator, Task, hookimpl
from spnkit.cli_plugins import add_plugin_commands
from spnkit.dsl import build
from spnkit.options import Int
from spnkit.testing import naive_joint

from .helpers import registry


class LeafPlugin:
    @hookimpl
    def spnkit_register_leaf_kinds(self, register):
        def inputs(var, options, rng):
            return [Indicator(var, s, options["levels"]) for s in range(options["levels"])]

        register("levels", Indicator, inputs=inputs, options={"levels": Int(min=2)},
                 num_states=lambda o: o["levels"], description="indicators with levels")


def test_spnkit_register_leaf_kinds():
    reg = registry(("lp", LeafPlugin()))
    assert reg.leaf_kinds["levels"].plugin == "lp"
    cfg = {"variables": {"v": {"count": 2, "leaf": "levels", "levels": 4}},
           "blocks": [{"name": "b", "over": "v", "generator": "dense"}]}
    net = build(cfg, registry=reg)
    assert net.num_states == [4, 4]
    states, probs = naive_joint(net.root)
    assert len(states) == 16 and probs.sum() == pytest.approx(1.0)


class GenPlugin:
    @hookimpl
    def spnkit_register_generators(self, register):
        def chain(inputs, options, rng):
            """Product of the first node of every input, repeated ``copies`` times."""
            from spnkit import Product, Sum

            prods = [Product([g[0] for g in inputs]) for _ in range(options["copies"])]
            return (Sum(prods),)

        register("first_nodes", chain, options={"copies": Int(default=2, min=1)})


def test_spnkit_register_generators():
    reg = registry(("gp", GenPlugin()))
    cfg = {"variables": {"v": {"count": 3, "leaf": "indicator", "states": 2}},
           "blocks": [{"name": "b", "over": "v",
                       "generator": {"kind": "first_nodes", "copies": 3}}]}
    net = build(cfg, registry=reg)
    assert len(net.root.children) == 3
    # every product is [x0=0][x1=0][x2=0]: all mass on the all-zero state
    states, probs = naive_joint(net.root)
    zero = np.all(states == 0, axis=1)
    assert probs[zero].sum() == pytest.approx(1.0) and probs[~zero].sum() == 0.0
    cfg["blocks"][0]["generator"]["copies"] = "x"
    with pytest.raises(spnkit.ConfigError, match=r'^blocks\[0\]\.generator\.copies: expected '
                       r'an integer >= 1, got "x"$'):
        build(cfg, registry=reg)


class PartPlugin:
    @hookimpl
    def spnkit_register_partitions(self, register):
        register("pairs", lambda n, options, rng: [list(range(i, min(i + 2, n)))
                                                   for i in range(0, n, 2)])


def test_spnkit_register_partitions():
    reg = registry(("pp", PartPlugin()))
    cfg = {"variables": {"v": {"count": 5, "states": 2}},
           "blocks": [{"name": "b", "over": "v", "partition": "pairs",
                       "generator": "naive_bayes"}],
           "root": {"kind": "product"}}
    net = build(cfg, registry=reg)
    assert [sorted(c.scope) for c in net.root.children] == [[0, 1], [2, 3], [4]]


class CountRows(Task):
    name = "count_rows"
    description = "number of rows"
    options: ClassVar = {"times": Int(default=1, min=1)}

    def run(self, model, data, times=1):
        return {"rows": len(data) * times}


class TaskPlugin:
    @hookimpl
    def spnkit_register_tasks(self, register):
        register(CountRows())


def test_spnkit_register_tasks():
    reg = registry(("tp", TaskPlugin()))
    task = reg.tasks["count_rows"]
    assert reg.task_plugins["count_rows"] == "tp"
    assert task(None, [1, 2, 3], times=2) == {"rows": 6}
    with pytest.raises(spnkit.ConfigError, match="task count_rows.times: expected an integer"):
        task(None, [1], times="two")
    with pytest.raises(spnkit.ConfigError, match="unknown key"):
        task(None, [1], bogus=1)


def test_builtin_log_likelihood_task_on_a_compiled_network():
    reg = registry()
    cfg = {"variables": {"v": {"count": 3, "states": 2}},
           "blocks": [{"name": "b", "over": "v", "generator": "dense"}]}
    net = spnkit.compile(build(cfg).root)
    states = np.array([[a, b, c] for a in range(2) for b in range(2) for c in range(2)])
    out = reg.tasks["log_likelihood"](net, states)
    assert np.exp(out["log_likelihood"]).sum() == pytest.approx(1.0, abs=1e-5)


class CliPlugin:
    @hookimpl
    def spnkit_register_cli_commands(self, register):
        def configure(parser):
            parser.add_argument("--name", default="world")

        def run(args):
            print(f"hello {args.name}")
            return 0

        register("hello", configure, run, help="say hello")


def test_spnkit_register_cli_commands(capsys):
    reg = registry(("cp", CliPlugin()))
    parser = argparse.ArgumentParser(prog="spnkit")
    add_plugin_commands(parser.add_subparsers(dest="command"), reg)
    args = parser.parse_args(["hello", "--name", "plugin"])
    assert args.func(args) == 0
    assert capsys.readouterr().out == "hello plugin\n"


def test_builtin_complete_and_sample_tasks():
    reg = registry()
    cfg = {"variables": {"v": {"count": 3, "states": 2}},
           "blocks": [{"name": "b", "over": "v", "generator": "dense"}]}
    net = spnkit.compile(build(cfg).root)
    X = np.array([[0, -1, 1], [-1, -1, -1]])
    done = reg.tasks["complete"](net, X)["completed"]
    assert done.shape == (2, 3) and (done >= 0).all() and done[0, 0] == 0 and done[0, 2] == 1
    a = reg.tasks["sample"](net, None, n=4, seed=1)["samples"]
    b = reg.tasks["sample"](net, None, n=4, seed=1)["samples"]
    assert np.array_equal(a, b) and a.shape == (4, 3)


def test_spnkit_dgsm_register_completion_baselines():
    """The DGSM category: registered with the others, first-party names protected."""
    import spnkit.builtins
    import spnkit_dgsm.baselines.plugin
    import spnkit_dgsm.plugin
    from spnkit.plugins import PluginConflictError, make_registry
    from spnkit_dgsm.baselines.registry import CompletionBaseline, completion_baselines

    def plugin(*names):
        class P:
            @hookimpl
            def spnkit_dgsm_register_completion_baselines(self, register):
                for n in names:
                    register(n, CompletionBaseline(dict))
        return P()

    reg = make_registry([("builtins", spnkit.builtins), ("dgsm", spnkit_dgsm.plugin),
                         ("dgsm_baselines", spnkit_dgsm.baselines.plugin),
                         ("one", plugin("mode", "gan")), ("two", plugin("gan"))],
                        load_entry_points=False)
    got = completion_baselines(reg)
    assert sorted(got) == ["knn", "mode"]
    assert got["mode"].plugin == "dgsm_baselines"
    assert reg.plugins["one"].registered == {"completion_baselines": ["gan"]}  # "mode" refused
    with pytest.raises(PluginConflictError, match="completion baseline 'gan' is registered by "
                                                  "both plugins 'one' and 'two'"):
        got["gan"]
    assert reg.problems == [
        "completion baseline 'mode' of plugin 'one' is ignored: the name belongs to "
        "'dgsm_baselines' (built-in and first-party names cannot be shadowed)",
        "completion baseline 'gan' is registered by both plugins 'one' and 'two' (using it "
        "raises an error); uninstall one of them to use the name"]
