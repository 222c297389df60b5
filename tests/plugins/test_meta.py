"""Meta-tests: every hook is documented and tested; every built-in option is documented."""

import ast
import inspect
import re
from pathlib import Path

import pytest
import tomllib

import spnkit.builtins
from spnkit import hookspecs
from spnkit.dsl import build
from spnkit.plugins import make_registry

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def _specs(module):
    return sorted(name for name, fn in inspect.getmembers(module, inspect.isfunction)
                  if name.startswith("spnkit_") and hasattr(fn, "spnkit_spec"))


def hook_names():
    return _specs(hookspecs)


def plugin_hook_names():
    """Hooks first-party plugins define for others (DGSM's completion baselines)."""
    import spnkit_dgsm.hookspecs

    return _specs(spnkit_dgsm.hookspecs)


def _test_functions():
    names = set()
    for p in (ROOT / "tests" / "plugins").glob("test_*.py"):
        names |= {n.name for n in ast.walk(ast.parse(p.read_text()))
                  if isinstance(n, ast.FunctionDef)}
    return names


def _doc_headings():
    return set(re.findall(r"^### `(\w+)\(register\)`$", (DOCS / "plugins.md").read_text(),
                          re.MULTILINE))


def test_there_are_hooks_for_the_required_extension_points():
    assert hook_names() == [
        "spnkit_register_cli_commands", "spnkit_register_generators",
        "spnkit_register_leaf_kinds", "spnkit_register_partitions", "spnkit_register_tasks"]


def test_the_plugin_defined_hooks_are_exactly():
    assert plugin_hook_names() == ["spnkit_dgsm_register_completion_baselines"]


def test_every_hook_has_a_docstring_and_a_section_in_the_plugin_docs():
    import spnkit_dgsm.hookspecs

    for module, hooks in ((hookspecs, hook_names()), (spnkit_dgsm.hookspecs, plugin_hook_names())):
        for hook in hooks:
            assert getattr(module, hook).__doc__.strip(), hook
    assert _doc_headings() == set(hook_names()) | set(plugin_hook_names())


def test_every_hook_has_a_test():
    hooks = set(hook_names()) | set(plugin_hook_names())
    assert {f"test_{h}" for h in hooks} <= _test_functions()


def builtin_registry():
    import spnkit_dgsm.plugin

    return make_registry([("builtins", spnkit.builtins), ("dgsm", spnkit_dgsm.plugin)],
                         load_entry_points=False)


def test_every_builtin_kind_and_option_is_in_the_dsl_reference():
    text = (DOCS / "dsl.md").read_text()
    reg = builtin_registry()
    for table in (reg.leaf_kinds, reg.generators, reg.partitions):
        for name, entry in table.items():
            assert f"`{name}`" in text, name
            for key in entry.options:
                assert f"`{key}`" in text, f"{name}.{key}"


def test_toml_examples_in_the_docs_build():
    reg = builtin_registry()
    n = 0
    for doc in ("dsl.md", "config_tutorial.md"):
        for block in re.findall(r"```toml\n(.*?)```", (DOCS / doc).read_text(), re.DOTALL):
            cfg = tomllib.loads(block)
            if "variables" in cfg and "blocks" in cfg:
                spnkit.validate(build(cfg, seed=0, registry=reg).root)
                n += 1
    assert n >= 1
